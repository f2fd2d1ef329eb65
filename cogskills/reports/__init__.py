"""Reports of the interpretation: confusion matrices (Santos et al. Table I),
precision per variable (Table II), per-class precision / recall / F1, per
frame and filtered; the precision per task family with the given action and
single-state variables left out (:func:`family_precision`) and on the robot's own
streams (:func:`robot_stream_precision`); as terminal tables, JSON, Markdown and PNG heatmaps;
the replay of a saved executor run (:func:`run_summary`, :func:`plot_run`,
:func:`run_html`, :func:`write_replay`);
the export of run logs to the field's formats (MCAP for Foxglove and
PlotJuggler, rosbag2 for ROS 2: :func:`export_run`, a folder of them:
:func:`export_runs`; the demonstrations of a memory or an NPZ file, one MCAP
file each: :func:`export_demos`, or LeRobot datasets: :func:`export_lerobot`,
read back by :func:`read_lerobot`); and the tables and
figures of autonomous campaigns (:func:`valve_table`,
:func:`pick_table`, :func:`plot_trajectories`, :func:`plot_success_bars`);
and the papers' figures drawn from our models (:func:`plot_dmp_attractors`,
:func:`plot_phase_gaussians`, :func:`plot_encoding`) with the spread of
reproductions per DoF (:func:`trajectory_spread`); success rates with their
counts and 95 % Wilson interval (:func:`success_rate`, :func:`valve_counts`,
:func:`pick_counts`), where results came from (:func:`provenance`) and two
results folders side by side (:func:`compare_results`).
"""

from __future__ import annotations

from ._campaign import (
    CONFIDENCE,
    context_table,
    count_errors,
    pick_counts,
    pick_table,
    plot_success_bars,
    plot_trajectories,
    rate_text,
    success_rate,
    valve_counts,
    valve_table,
    wilson_interval,
)
from ._compare import RESULT_FILES, compare_html, compare_markdown, compare_results, compare_text, load_results
from ._confusion import MODES, ConfusionReport, VariableReport, confusion_report
from ._export import EXPORT_FORMATS, EXPORT_TOPICS, RunExport, export_run, export_runs, read_run_log
from ._export_demos import DEMO_TOPICS, export_demos
from ._export_lerobot import LEROBOT_VERSION, LeRobotExport, export_lerobot, read_lerobot, task_text
from ._html import page_stylesheet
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
from ._precision import (
    GIVEN_VARIABLES,
    ROBOT_STREAM_EVENTS,
    family_confusions,
    family_precision,
    robot_stream_counts,
    robot_stream_precision,
)
from ._provenance import dependency_versions, provenance, source_revision
from ._run import command_split_table, learned_share_table, plot_run, run_html, run_markdown, run_summary, write_replay

__all__ = [
    "CONFIDENCE",
    "DEMO_TOPICS",
    "EXPORT_FORMATS",
    "EXPORT_TOPICS",
    "GIVEN_VARIABLES",
    "LEROBOT_VERSION",
    "MODES",
    "RESULT_FILES",
    "ROBOT_STREAM_EVENTS",
    "SANTOS_FUNCTIONS",
    "ConfusionReport",
    "LeRobotExport",
    "RunExport",
    "VariableReport",
    "compare_html",
    "compare_markdown",
    "compare_results",
    "compare_text",
    "confusion_report",
    "context_table",
    "count_errors",
    "dependency_versions",
    "encode_functions",
    "export_demos",
    "export_lerobot",
    "export_run",
    "export_runs",
    "family_confusions",
    "family_precision",
    "heatmap_figure",
    "load_results",
    "page_stylesheet",
    "phase_gaussians",
    "pick_counts",
    "pick_table",
    "plot_dmp_attractors",
    "plot_encoding",
    "plot_phase_gaussians",
    "plot_success_bars",
    "plot_trajectories",
    "learned_share_table",
    "command_split_table",
    "plot_run",
    "provenance",
    "rate_text",
    "read_lerobot",
    "read_run_log",
    "robot_stream_counts",
    "robot_stream_precision",
    "run_html",
    "run_markdown",
    "run_summary",
    "save_heatmaps",
    "source_revision",
    "success_rate",
    "task_text",
    "trajectory_spread",
    "valve_counts",
    "valve_table",
    "wilson_interval",
    "write_replay",
]
