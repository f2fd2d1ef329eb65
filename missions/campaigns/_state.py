"""What flows between the pipeline's stages: the state, a stage, and what several stages share.

:class:`PipelineState` is the one object every stage reads and extends;
the loop's settings (``_cfg``), its memory (``_url``), its world seeds
(``_seeds``) and the run's provenance are derived from it once and kept there.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.reports import provenance
from cogskills.validation import ValidationError

from ._specs import resolve_scale

__all__ = ["JOB_WORLDS", "PipelineState", "Stage", "check_job_engine", "check_output_dir", "other_engine"]


@dataclass
class PipelineState:
    """What flows between stages.

    Attributes
    ----------
    out : Path
        Output directory.
    shape : str
        LASA shape name.
    quick : bool
        Smaller models and sub-sampled demonstrations (for tests and smoke runs).
    seed : int
        Seed of every random choice (EM initialisation, worlds of the loop).
    demos : list of Demonstration
        The LASA demonstrations the models are fitted on.
    models : dict of str to model
        Fitted models by name (``"gmr"``, ``"dmp"``).
    reproductions : dict of str to list of ndarray, each (n_i, D)
        Per model, one reproduction per demonstration on its time stamps.
    bands : list of tuple of ndarray
        GMR ``(mean (n_i, D), cov (n_i, D, D))`` per demonstration.
    metrics : dict
        Per model scores written to ``summary.json``.
    settings : dict
        Model settings written to ``summary.json``.
    artifacts : list of Path
        Files written.
    timings : dict of str to float
        Seconds per stage.
    autonomy : bool
        Whether :func:`pipeline_stages` includes the whole loop.
    workers : int
        Local processes of the campaigns.
    ray : str or None
        Ray address of the campaigns instead of local processes.
    engine : {"pybullet", "mujoco"}
        Physics engine of the loop's worlds: the teachers record their demonstrations in it
        and the campaigns run in it; the ``engines`` stage runs its episodes on the other
        one (:func:`other_engine`).
    db_url : str or None
        Skill memory of the loop (default: a SQLite file inside ``out``).
    scale : str or mapping
        Size of the loop (:data:`SCALES` name, or a complete mapping).
    progress : bool or None
        Progress bars (see :func:`cogskills.progress.bar`).
    loop : dict
        What the autonomy stages hand each other (demonstrations, results,
        tables); its ``"summary"`` is the loop's ``summary.json``.
    provenance : dict
        Where the results came from (:func:`cogskills.reports.provenance`:
        commit or version, date, seeds, versions), made once per run and
        written into ``summary.json`` and ``autonomy.json``.
    """

    out: Path
    shape: str = "Angle"
    quick: bool = False
    seed: int = 0
    demos: list[Any] = field(default_factory=list)
    models: dict[str, Any] = field(default_factory=dict)
    reproductions: dict[str, list[NDArray[np.float64]]] = field(default_factory=dict)
    bands: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    artifacts: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    autonomy: bool = False
    workers: int = 2
    ray: str | None = None
    engine: str = "pybullet"
    db_url: str | None = None
    scale: str | Mapping[str, Any] | None = None
    progress: bool | None = None
    loop: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Stage:
    """One named step of the pipeline: ``run(state)`` mutates the state."""

    name: str
    run: Callable[[PipelineState], None]
    description: str = ""


def check_output_dir(path: Path, flag: str = "--out") -> None:
    """Create ``path`` and prove it writable before any work starts (raises ValidationError)."""
    if path.exists() and not path.is_dir():
        raise ValidationError(f"{flag} {path} is a file; give a directory path")
    if path.is_symlink():
        raise ValidationError(
            f"{flag} {path} is a symbolic link; not writing through it: remove it or choose another path"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):  # created O_EXCL and unlinked: nothing planted there is touched
            pass
    except OSError as exc:
        raise ValidationError(
            f"{flag} {path} is not writable ({exc.strerror or exc}); choose a folder you can write to"
        ) from None


#: how pages and rows name each physics engine
_ENGINE_NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}


def _engine_name(engine: object) -> str:
    """How pages and rows name ``engine`` (``"MuJoCo"``); an engine without a name as it is."""
    return _ENGINE_NAMES.get(str(engine), str(engine))


#: the scenarios the main job's autonomy loop builds its worlds from
JOB_WORLDS = ("valve_turning", "pick", "pick_scene", "push_scene")


def check_job_engine(engine: Any, name: str = "engine") -> str:
    """``engine`` when every world of the loop (:data:`JOB_WORLDS`) is registered for it and its
    package imports; else a ValidationError naming ``name``, the engines and the fix."""
    import importlib.util

    import scenarios

    common = [e for e in scenarios.ENGINES if all(e in scenarios.engines(w) for w in JOB_WORLDS)]
    if engine not in common:
        raise ValidationError(
            f"{name}: the main job's worlds have no {engine!r} engine; expected {' or '.join(common)}"
        )
    if engine == "mujoco" and importlib.util.find_spec("mujoco") is None:
        raise ValidationError(
            f"{name} mujoco: the mujoco package is not installed; pip install 'cogskills[mujoco]' or use pybullet"
        )
    return str(engine)


def other_engine(engine: str) -> str:
    """The engine the ``engines`` stage transfers the loop's skills to: MuJoCo from PyBullet and back."""
    return "mujoco" if engine == "pybullet" else "pybullet"


def _on_engine(state: PipelineState, specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``specs`` with the loop's engine in each (a setting of the world, never told to the robot);
    PyBullet's specs are left as they are, the default of every episode."""
    if state.engine == "pybullet":
        return specs
    return [{**s, "engine": state.engine} for s in specs]


def _cfg(state: PipelineState) -> dict[str, Any]:
    if "cfg" not in state.loop:
        scale = state.scale if state.scale is not None else ("quick" if state.quick else "full")
        state.loop["cfg"] = resolve_scale(scale)
        state.loop["scale"] = scale if isinstance(scale, str) else "custom"
    return state.loop["cfg"]  # type: ignore[no-any-return]


def _url(state: PipelineState) -> str:
    return state.db_url or f"sqlite:///{(state.out / 'cogskills.db').resolve()}"


#: the held-out streams of the interpretation are recorded from ``seed + this``
_HELD_OUT_SEED_OFFSET = 77


def _seeds(state: PipelineState) -> list[int]:
    return [state.seed + k for k in range(_cfg(state)["seeds"])]


def _seed_blocks(state: PipelineState) -> dict[str, Any]:
    """The seeds of every random choice of this run, by what they drive."""
    seeds: dict[str, Any] = {"base": state.seed}
    if "cfg" in state.loop:
        seeds.update(
            demonstrations=state.seed,
            training=state.seed,
            held_out_streams=state.seed + _HELD_OUT_SEED_OFFSET,
            campaign_worlds=_seeds(state),
        )
    return seeds


def _provenance(state: PipelineState) -> dict[str, Any]:
    if not state.provenance:
        state.provenance = {**provenance(_seed_blocks(state)), "engine": state.engine}
    return state.provenance
