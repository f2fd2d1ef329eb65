"""Execution: the robot interface protocol and (later) the phase-chain executor."""
from .robot import Observation, Robot

__all__ = ["Observation", "Robot"]
