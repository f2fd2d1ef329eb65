"""Execution: the robot interface protocol and the phase-chain executor.

:class:`Executor` runs T(a, o, g) = approach -> reach -> manipulation on any
:class:`Robot`, reading its skills from the skill memory through a
:class:`MemoryProbe`; every run fills a :class:`RunLog` (NPZ + JSON).
"""
from ._blend import RegimeDMP, influences
from ._executor import Executor, ExecutorConfig, RunResult, SafetyAbort
from ._frames import PICK_DOFS, canonical_pick_demo, euler_to_matrix, tool_roll
from ._log import RunLog
from ._probe import MANIFEST_NAME, MemoryProbe, ProbeAnswer, TrainingManifest
from .robot import Observation, Robot

__all__ = [
    "Executor",
    "ExecutorConfig",
    "MANIFEST_NAME",
    "MemoryProbe",
    "Observation",
    "PICK_DOFS",
    "ProbeAnswer",
    "RegimeDMP",
    "Robot",
    "RunLog",
    "RunResult",
    "SafetyAbort",
    "TrainingManifest",
    "canonical_pick_demo",
    "euler_to_matrix",
    "influences",
    "tool_roll",
]
