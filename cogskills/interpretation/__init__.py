"""Bayesian interpretation of sensed features (Santos et al. §III).

A discrete network over action, grasp, phase, object and current regime
(pgmpy structure and CPDs) with continuous evidence — joint angles, laser
vector, end-effector distance, current force — entering as Gaussian
likelihoods; exact posteriors and MAP on compiled numpy tables; a forward
filter of the phase over a stream; synthetic labelled streams from a known
model.
"""
from __future__ import annotations

from ._compiled import MAX_JOINT_STATES, CompiledNetwork, CompiledResult
from ._filter import PhaseFilter
from ._levels import REGIME_PROTOTYPES, REGIME_THRESHOLDS, regime_level
from ._likelihood import GaussianLikelihood
from ._pgmpy import pgmpy_evidence
from ._network import (
    DEFAULT_EVIDENCE,
    DEFAULT_STRUCTURE,
    Interpretation,
    InterpretationBatch,
    InterpretationNetwork,
    StreamInterpretation,
    frame_labels,
)
from ._synthetic import SYNTHETIC_STATES, frames_to_demos, synthetic_model, synthetic_streams

__all__ = [
    "CompiledNetwork",
    "CompiledResult",
    "DEFAULT_EVIDENCE",
    "DEFAULT_STRUCTURE",
    "GaussianLikelihood",
    "Interpretation",
    "InterpretationBatch",
    "InterpretationNetwork",
    "MAX_JOINT_STATES",
    "PhaseFilter",
    "REGIME_PROTOTYPES",
    "REGIME_THRESHOLDS",
    "SYNTHETIC_STATES",
    "StreamInterpretation",
    "frame_labels",
    "frames_to_demos",
    "pgmpy_evidence",
    "regime_level",
    "synthetic_model",
    "synthetic_streams",
]
