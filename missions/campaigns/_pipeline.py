"""The main job as one list of stages: the LASA models, then (optionally) the whole autonomy loop.

The pipeline is a list of :class:`Stage` objects run in order over one
:class:`PipelineState`; each stage reads what earlier stages left in the
state and adds its own results.  :func:`pipeline_stages` is the one place
that lists them::

    load-lasa -> fit-gmm -> fit-dmp -> reproduce -> plot
      [-> record -> train -> interpretation -> valve-campaign -> pick-campaign
          -> scene-campaign -> engines -> figures -> replays -> scene-figures
          -> index]                                                (--autonomy)
      -> summary

:func:`run_autonomy` runs the autonomy stages alone through the same
:func:`run_pipeline`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cogskills.progress import bar
from cogskills.validation import ValidationError

from ._lasa_stages import _stage_fit_dmp, _stage_fit_gmm, _stage_load, _stage_plot, _stage_reproduce, _stage_summary
from ._loop_stages import _LOOP_STAGES
from ._state import PipelineState, Stage, _cfg, check_job_engine, check_output_dir

__all__ = ["PipelineState", "Stage", "check_output_dir", "pipeline_stages", "run_autonomy", "run_pipeline"]

#: the stages that build worlds (the engine is checked before any of them runs)
_WORLD_STAGES = frozenset(s.name for s in _LOOP_STAGES)

logger = logging.getLogger(__name__)


def pipeline_stages(autonomy: bool = False) -> list[Stage]:
    """The stages of ``cogskills pipeline``, in order (``autonomy``: with the whole loop)."""
    stages = [
        Stage("load-lasa", _stage_load, "load the LASA shape's 7 demonstrations"),
        Stage("fit-gmm", _stage_fit_gmm, "fit a GMMSkill s -> (x, y), K by BIC"),
        Stage("fit-dmp", _stage_fit_dmp, "fit an AttractorDMP"),
        Stage("reproduce", _stage_reproduce, "reproduce every demonstration, score it"),
        Stage("plot", _stage_plot, "write lasa_<shape>.png"),
    ]
    if autonomy:
        stages += list(_LOOP_STAGES)
    return stages + [Stage("summary", _stage_summary, "write summary.json")]


def run_pipeline(
    state: PipelineState, stages: Sequence[Stage] | None = None, progress: bool | None = None
) -> PipelineState:
    """Run ``stages`` (default :func:`pipeline_stages`) over ``state``.

    Parameters
    ----------
    state : PipelineState
        Its ``out`` directory is created (and checked writable) first; with a stage of the
        autonomy loop, its ``engine`` is checked first (:func:`check_job_engine`).
    stages : sequence of Stage, optional
    progress : bool or None, default=None
        Progress bars; ``None`` shows them only on a terminal (see
        :func:`cogskills.progress.bar`). Also sets ``state.progress``.
    """
    stages = pipeline_stages(state.autonomy) if stages is None else list(stages)
    if any(s.name in _WORLD_STAGES for s in stages):
        check_job_engine(state.engine)
    check_output_dir(state.out)
    state.progress = progress
    for stage in bar(stages, desc="pipeline", unit="stage", enabled=progress):
        start = time.perf_counter()
        stage.run(state)
        state.timings[stage.name] = time.perf_counter() - start
        logger.info("stage %s done in %.3f s", stage.name, state.timings[stage.name])
    return state


def run_autonomy(
    out: str | Path,
    *,
    db_url: str | None = None,
    quick: bool = False,
    workers: int = 2,
    ray: str | None = None,
    seed: int = 0,
    progress: bool | None = None,
    scale: str | Mapping[str, Any] | None = None,
    engine: str = "pybullet",
) -> dict[str, Any]:
    """Record expert demonstrations, register, train, run both campaigns, report, write an index.

    Parameters
    ----------
    out : path
        Output folder (created): ``index.md``, ``index.html``, ``autonomy.json``,
        ``episodes.json``, PNG figures, the confusion reports, the run logs, the open
        scenes' memory (``scene.db``) and their pictures (``scenes/``).
    db_url : str, optional
        Skill memory URL; default ``sqlite:///<out>/cogskills.db``.
    quick : bool, default=False
        A few-minute version (fewer demonstrations, one seed, one turn per valve,
        one attempt per pick cell).
    workers : int, default=2
        Local processes for the campaigns.
    ray : str, optional
        Ray address (or ``"auto"`` / ``"local"``) instead of local processes.
    seed : int, default=0
        Seed of the demonstrations, the training and the worlds.
    progress : bool or None, default=None
        Progress bars.
    scale : str or mapping, optional
        A name in :data:`SCALES` or a complete custom mapping; overrides ``quick``.
    engine : {"pybullet", "mujoco"}, default="pybullet"
        Physics engine of the loop's worlds (the demonstrations and the campaigns); the
        ``engines`` stage runs its episodes on the other one.

    Returns
    -------
    dict
        The loop's summary (also written to ``autonomy.json``).
    """
    state = PipelineState(
        out=Path(out),
        quick=quick,
        seed=seed,
        workers=workers,
        ray=ray,
        db_url=db_url,
        scale=scale,
        autonomy=True,
        engine=engine,
    )
    if workers < 1:
        raise ValidationError(f"Expected workers >= 1, got {workers}")
    _cfg(state)  # a bad scale fails before any work (run_pipeline checks the engine first)
    run_pipeline(state, _LOOP_STAGES, progress=progress)
    return state.loop["summary"]  # type: ignore[no-any-return]
