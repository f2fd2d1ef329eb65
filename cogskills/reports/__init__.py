"""Reports of the interpretation: confusion matrices (Santos et al. Table I),
precision per variable (Table II), per-class precision / recall / F1, per
frame and filtered; as terminal tables, JSON, Markdown and PNG heatmaps;
and the replay of a saved executor run (:func:`run_summary`, :func:`plot_run`).
"""
from __future__ import annotations

from ._confusion import MODES, ConfusionReport, VariableReport, confusion_report
from ._plots import heatmap_figure, save_heatmaps
from ._run import plot_run, run_markdown, run_summary

__all__ = [
    "MODES",
    "ConfusionReport",
    "VariableReport",
    "confusion_report",
    "heatmap_figure",
    "plot_run",
    "run_markdown",
    "run_summary",
    "save_heatmaps",
]
