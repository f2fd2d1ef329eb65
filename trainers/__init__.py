"""Trainers: from the demonstrations in the skill memory to every stored model.

:func:`train` fits the interpretation networks, one GMM skill per memory
leaf, and the valve skill (the regime-blended p-DMP and the single-strategy
baseline per DMP phase), stores them with their fit metrics and, last, a
manifest of the run (the executor reads through it).

The names below are loaded on first use (PEP 562), so the ``cogskills train``
command's module can be found without importing scikit-learn and pgmpy.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ._fit import (
        NETWORK_OPTIONS,
        PDMP_KIND,
        SINGLE_KIND,
        FittedModel,
        TrainReport,
        campaign_network_options,
        fit_leaf_skill,
        fit_networks,
        fit_valve_skills,
        group_by_regime,
        mean_grasp_offset,
        train,
    )

__all__ = [
    "FittedModel",
    "NETWORK_OPTIONS",
    "PDMP_KIND",
    "SINGLE_KIND",
    "TrainReport",
    "campaign_network_options",
    "fit_leaf_skill",
    "fit_networks",
    "fit_valve_skills",
    "group_by_regime",
    "mean_grasp_offset",
    "train",
]


def __getattr__(name: str) -> Any:
    if name == "grasp_in_object":
        warnings.warn(
            "trainers.grasp_in_object is deprecated; use trainers.mean_grasp_offset "
            "(cogskills.execution.grasp_in_object is the one tip's offset)",
            DeprecationWarning,
            stacklevel=2,
        )
        name = "mean_grasp_offset"
    if name in __all__:
        return getattr(importlib.import_module("._fit", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
