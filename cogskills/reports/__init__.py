"""Reports of the interpretation: confusion matrices (Santos et al. Table I),
precision per variable (Table II), per-class precision / recall / F1, per
frame and filtered; as terminal tables, JSON, Markdown and PNG heatmaps;
the replay of a saved executor run (:func:`run_summary`, :func:`plot_run`);
the export of run logs to the field's formats (MCAP for Foxglove and
PlotJuggler, rosbag2 for ROS 2: :func:`export_run`); and the tables and
figures of autonomous campaigns (:func:`valve_table`,
:func:`pick_table`, :func:`plot_trajectories`, :func:`plot_success_bars`);
and the papers' figures drawn from our models (:func:`plot_dmp_attractors`,
:func:`plot_phase_gaussians`, :func:`plot_encoding`) with the spread of
reproductions per DoF (:func:`trajectory_spread`).
"""

from __future__ import annotations

from ._campaign import context_table, count_errors, pick_table, plot_success_bars, plot_trajectories, valve_table
from ._confusion import MODES, ConfusionReport, VariableReport, confusion_report
from ._export import EXPORT_FORMATS, EXPORT_TOPICS, RunExport, export_run, read_run_log
from ._papers import (
    SANTOS_FUNCTIONS,
    encode_functions,
    phase_gaussians,
    plot_dmp_attractors,
    plot_encoding,
    plot_phase_gaussians,
    trajectory_spread,
)
from ._plots import heatmap_figure, save_heatmaps
from ._run import learned_share_table, plot_run, run_markdown, run_summary

__all__ = [
    "EXPORT_FORMATS",
    "EXPORT_TOPICS",
    "MODES",
    "SANTOS_FUNCTIONS",
    "ConfusionReport",
    "RunExport",
    "VariableReport",
    "confusion_report",
    "context_table",
    "count_errors",
    "encode_functions",
    "export_run",
    "heatmap_figure",
    "phase_gaussians",
    "pick_table",
    "plot_dmp_attractors",
    "plot_encoding",
    "plot_phase_gaussians",
    "plot_success_bars",
    "plot_trajectories",
    "learned_share_table",
    "plot_run",
    "read_run_log",
    "run_markdown",
    "run_summary",
    "save_heatmaps",
    "trajectory_spread",
    "valve_table",
]
