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
from ._likelihood import LIKELIHOOD_KINDS, GaussianLikelihood, HistogramLikelihood, MixtureLikelihood
from ._pgmpy import pgmpy_evidence
from ._network import (
    DEFAULT_EVIDENCE,
    DEFAULT_LIKELIHOODS,
    DEFAULT_STRUCTURE,
    PAPER_EVIDENCE,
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
    "DEFAULT_LIKELIHOODS",
    "DEFAULT_STRUCTURE",
    "GaussianLikelihood",
    "HistogramLikelihood",
    "LIKELIHOOD_KINDS",
    "MixtureLikelihood",
    "Interpretation",
    "InterpretationBatch",
    "InterpretationNetwork",
    "MAX_JOINT_STATES",
    "PAPER_EVIDENCE",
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
