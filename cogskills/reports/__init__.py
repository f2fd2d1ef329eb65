"""Reports of the interpretation: confusion matrices (Santos et al. Table I),
precision per variable (Table II), per-class precision / recall / F1, per
frame and filtered; as terminal tables, JSON, Markdown and PNG heatmaps.
"""
from __future__ import annotations

from ._confusion import MODES, ConfusionReport, VariableReport, confusion_report
from ._plots import heatmap_figure, save_heatmaps

__all__ = [
    "MODES",
    "ConfusionReport",
    "VariableReport",
    "confusion_report",
    "heatmap_figure",
    "save_heatmaps",
]
