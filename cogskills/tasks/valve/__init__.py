"""The valve-turning task: its state, settings, skill, training recipe and fit records.

Carrera et al. (2015) turn the valve with a learned approach and reach (the
regime-blended p-DMP of Santos et al.) and a torque-limited turning controller.
"""

from .._registry import Task
from .config import TURN_ANGLE, VALVE_KINDS, ValveConfig
from .fit import (
    PDMP_KIND,
    SINGLE_KIND,
    fit_valve_frame,
    fit_valve_skills,
    group_by_regime,
    training_jobs,
    valve_segment,
)
from .metrics import VALVE_FRAME_KEY, DMPFit, ValveFrameFit, ValveMetrics, ValveSwitches
from .skill import Recovery, Turn, ValveSkill
from .state import DOF_NAMES, ValveState
from .switches import fit_contact_force, fit_reach_distance, fit_switches, fit_turn_rate, fit_turn_ratio

__all__ = [
    "DMPFit",
    "DOF_NAMES",
    "PDMP_KIND",
    "Recovery",
    "SINGLE_KIND",
    "TASK",
    "TURN_ANGLE",
    "VALVE_FRAME_KEY",
    "Turn",
    "VALVE_KINDS",
    "ValveConfig",
    "ValveFrameFit",
    "ValveMetrics",
    "ValveSkill",
    "ValveState",
    "ValveSwitches",
    "fit_contact_force",
    "fit_reach_distance",
    "fit_switches",
    "fit_turn_rate",
    "fit_turn_ratio",
    "fit_valve_frame",
    "fit_valve_skills",
    "group_by_regime",
    "valve_segment",
]

#: the valve task, registered for action "valve-turn"
TASK = Task(
    name="valve-turn",
    actions=("valve-turn",),
    skill=ValveSkill,
    config=ValveConfig,
    state=ValveState,
    fit=training_jobs,
    metrics=ValveMetrics,
)
