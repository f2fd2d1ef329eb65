"""Autonomous campaigns and the main job: the application layer above the worlds and the trainers.

- ``_specs``: the valve protocol and the pick cells as JSON-able episode specs;
- ``_episodes`` and ``_dispatch``: one episode, and many on processes or Ray;
- ``_scene_episode`` and ``_scene_metrics``: one open-scene episode (task ``"scene"``)
  and the figures of many;
- ``_demos``: expert demonstrations for the loop, the networks' held-out precision;
- ``_pipeline``: the main job as one list of stages (``cogskills pipeline``): its
  state (``_state``), the LASA job's stages (``_lasa_stages``) and the autonomy
  loop's (``_loop_stages``), its open scenes and the episodes on the other engine (``_scene_stages``) and the
  scene runs' top-down pictures (``_scene_figure``);
- ``_index``: the report folder's ``index.md`` / ``index.html``.

Tables and figures of a campaign are library code in :mod:`cogskills.reports`.
"""

from __future__ import annotations

from ._demos import interpretation_precision, record_demonstrations
from ._dispatch import run_episodes
from ._episodes import ROBOT_KNOWS, episode_executor, episode_stem, robot_meta, run_episode, strip_traces
from ._index import md_text, write_index
from ._pipeline import PipelineState, Stage, check_output_dir, pipeline_stages, run_autonomy, run_pipeline
from ._scene_episode import build_scene_memory, record_scene_outcomes, scene_models_path, scene_specs
from ._scene_metrics import SCENE_SUBCELLS, SCENE_TARGETS, scene_metrics, scene_targets
from ._specs import (
    CONTEXT_MODES,
    DEVELOPMENT_SEEDS,
    EVALUATION_SEED0,
    MAX_SEEDS,
    PICK_DEMONSTRATED,
    PICK_EMPTY,
    PICK_SWAPPED,
    SCALES,
    STRATEGY_KIND,
    VALVE_LEVELS,
    parse_seeds,
    pick_specs,
    resolve_scale,
    valve_specs,
    valve_switching_specs,
)
from ._state import JOB_WORLDS, check_job_engine, other_engine

__all__ = [
    "CONTEXT_MODES",
    "DEVELOPMENT_SEEDS",
    "EVALUATION_SEED0",
    "JOB_WORLDS",
    "MAX_SEEDS",
    "PICK_DEMONSTRATED",
    "PICK_EMPTY",
    "PICK_SWAPPED",
    "PipelineState",
    "ROBOT_KNOWS",
    "SCALES",
    "SCENE_SUBCELLS",
    "SCENE_TARGETS",
    "STRATEGY_KIND",
    "Stage",
    "VALVE_LEVELS",
    "build_scene_memory",
    "check_job_engine",
    "check_output_dir",
    "episode_executor",
    "episode_stem",
    "interpretation_precision",
    "md_text",
    "other_engine",
    "parse_seeds",
    "pick_specs",
    "pipeline_stages",
    "record_demonstrations",
    "record_scene_outcomes",
    "resolve_scale",
    "robot_meta",
    "run_autonomy",
    "run_episode",
    "run_episodes",
    "run_pipeline",
    "scene_metrics",
    "scene_models_path",
    "scene_specs",
    "scene_targets",
    "strip_traces",
    "valve_specs",
    "valve_switching_specs",
    "write_index",
]
