"""Trainers: from the demonstrations in the skill memory to every stored model.

:func:`train` fits the interpretation networks, one GMM skill per memory
leaf, and the valve skill (the regime-blended p-DMP and the single-strategy
baseline per DMP phase), stores them with their fit metrics and, last, a
manifest of the run (the executor reads through it).
"""
from ._fit import (
    NETWORK_OPTIONS,
    PDMP_KIND,
    SINGLE_KIND,
    FittedModel,
    TrainReport,
    fit_leaf_skill,
    fit_networks,
    fit_valve_skills,
    group_by_regime,
    train,
)

__all__ = [
    "FittedModel",
    "NETWORK_OPTIONS",
    "PDMP_KIND",
    "SINGLE_KIND",
    "TrainReport",
    "fit_leaf_skill",
    "fit_networks",
    "fit_valve_skills",
    "group_by_regime",
    "train",
]
