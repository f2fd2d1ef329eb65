"""Demonstrations as LeRobot datasets (format v3.0), the format LeRobot's policies train on.

The demonstrations of a skill memory or an NPZ file become one LeRobot
dataset per task layout (:func:`export_lerobot`), one episode per
demonstration; :func:`read_lerobot` reads one back (ours, or any LeRobot
v3.0 dataset with an ``observation.state``).  The format's files are
described in :mod:`._export_lerobot_format`.
"""

from __future__ import annotations

import importlib
import json
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from . import _export_lerobot_format as F
from ._export_lerobot_read import read_lerobot
from ._export_writers import check_out_folder as _check_out_folder

if TYPE_CHECKING:
    from ..data import Demonstration

__all__ = ["LEROBOT_VERSION", "LeRobotExport", "export_lerobot", "read_lerobot", "task_text"]

#: the LeRobot dataset format written (``meta/info.json``'s ``codebase_version``)
LEROBOT_VERSION = F.CODEBASE_VERSION
#: LeRobot's tolerance on a frame's time against the frame rate (``tolerance_s``), s
_TOLERANCE_S = 1e-4


@dataclass(frozen=True)
class LeRobotExport:
    """One LeRobot dataset written by :func:`export_lerobot`.

    Attributes
    ----------
    path : Path
        The dataset's folder.
    episodes : int
        Its episodes (one per demonstration).
    frames : int
        Its frames (the demonstrations' samples).
    fps : int
        Its frame rate, frames per second.
    tasks : tuple of str
        Its task texts, in ``task_index`` order.
    """

    path: Path
    episodes: int
    frames: int
    fps: int
    tasks: tuple[str, ...]


def task_text(demo: Demonstration) -> str:
    """The task text of a demonstration's labels, e.g. ``"pick-up the box, top grasp"``."""
    return f"{demo.action} the {demo.object}, {demo.grasp} grasp"


def _layout(demo: Demonstration) -> tuple[Any, ...]:
    """What one dataset's demonstrations share: the action, the DoFs, the features' widths, the regime's."""
    feats = tuple((k, int(v.shape[1])) for k, v in sorted(demo.features.items()))
    return (demo.action, demo.dof_names, tuple(bool(a) for a in demo.angular), feats, _regime_size(demo))


def _regime_size(demo: Demonstration) -> int:
    return 0 if demo.regime is None else int(demo.regime.size)


def _check_grid(demo: Demonstration, fps: int | None) -> int:
    """The frame rate of ``demo`` (``fps`` when given); refuses samples off its grid by more than LeRobot's tolerance."""
    what = f"the demonstration {demo.source or demo.content_hash()[:12]} ({demo.action})"
    if fps is None:
        fps = int(round(1.0 / float(np.median(np.diff(demo.t)))))
        if fps < 1:
            raise ValidationError(f"--demos: {what} is sampled below one frame per second; LeRobot needs at least one")
    rel = demo.t - demo.t[0]
    off = np.abs(rel - np.arange(len(rel)) / fps)
    if off.max() > _TOLERANCE_S:
        i = int(np.argmax(off > _TOLERANCE_S))  # the first sample off the grid
        raise ValidationError(
            f"--demos: {what} is not sampled at {fps} frames per second (its dataset's rate): its sample {i} is "
            f"at {rel[i]:.6f} s, {off[i]:.2g} s off the grid (LeRobot's tolerance is {_TOLERANCE_S:g} s); "
            f"resample it evenly before exporting"
        )
    return fps


def _features(demo: Demonstration, p: int) -> dict[str, dict[str, Any]]:
    """The LeRobot features of a dataset of ``demo``'s layout (``p``: the regime's width)."""
    d = demo.n_dofs
    names = list(demo.dof_names)
    feats: dict[str, dict[str, Any]] = {
        "observation.state": {"dtype": "float64", "shape": [d], "names": names},
        "action": {"dtype": "float64", "shape": [d], "names": names},
    }
    for key, arr in sorted(demo.features.items()):
        k = int(arr.shape[1])
        feats[f"observation.{key}"] = {"dtype": "float64", "shape": [k], "names": [f"{key}[{j}]" for j in range(k)]}
    feats["time"] = {"dtype": "float64", "shape": [1], "names": None}
    if p:
        feats["regime"] = {"dtype": "float64", "shape": [p], "names": None}
    feats["phase"] = {"dtype": "string", "shape": [1], "names": None}
    feats["labels"] = {"dtype": "string", "shape": [1], "names": None}
    return {**feats, **F.INDEX_FEATURES}


def _labels(demo: Demonstration) -> str:
    """The labels column: what a demonstration is besides its arrays, as JSON text."""
    return json.dumps(
        {
            "action": demo.action,
            "object": demo.object,
            "grasp": demo.grasp,
            "dof_names": list(demo.dof_names),
            "angular": [bool(a) for a in demo.angular],
            "source": demo.source,
            "meta": dict(demo.meta),
            "content_hash": demo.content_hash(),
        },
        sort_keys=True,
        default=str,
    )


def _columns(demo: Demonstration, episode: int, start: int, task: int) -> dict[str, NDArray[Any]]:
    """One episode's frames, column by column (``start``: the dataset index of its first frame)."""
    n = demo.n_samples
    x = np.asarray(demo.x, np.float64)
    cols: dict[str, Any] = {"observation.state": x, "action": np.vstack([x[1:], x[-1:]])}
    for key, arr in sorted(demo.features.items()):
        cols[f"observation.{key}"] = np.asarray(arr, np.float64)
    cols["time"] = np.asarray(demo.t, np.float64)
    if demo.regime is not None:
        cols["regime"] = np.tile(np.asarray(demo.regime, np.float64), (n, 1))
    cols["phase"] = np.array([""] * n if demo.phase is None else [str(s) for s in demo.phase], dtype=object)
    cols["labels"] = np.array([_labels(demo)] * n, dtype=object)
    cols["timestamp"] = (np.asarray(demo.t) - demo.t[0]).astype(np.float32)
    cols["frame_index"] = np.arange(n, dtype=np.int64)
    cols["episode_index"] = np.full(n, episode, np.int64)
    cols["index"] = np.arange(start, start + n, dtype=np.int64)
    cols["task_index"] = np.full(n, task, np.int64)
    return cols


def _table(pa: Any, cols: dict[str, NDArray[Any]], features: dict[str, dict[str, Any]]) -> Any:
    """The Arrow table of ``cols`` with the frames' schema."""
    sch = F.schema(pa, features)
    arrays = []
    for fld in sch:
        a = cols[fld.name]
        if pa.types.is_fixed_size_list(fld.type):
            flat = pa.array(np.ascontiguousarray(a).reshape(-1), type=fld.type.value_type)
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, fld.type.list_size))
        else:
            arrays.append(pa.array(a.tolist() if a.dtype == object else a.reshape(-1), type=fld.type))
    return pa.Table.from_arrays(arrays, schema=sch)


def _stats(cols: dict[str, NDArray[Any]], features: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The statistics of every numeric feature (strings have none, as in LeRobot)."""
    return {k: F.feature_stats(cols[k]) for k, ft in features.items() if ft["dtype"] != "string"}


def _aggregate(stats: list[dict[str, Any]]) -> dict[str, Any]:
    """The dataset's statistics from its episodes', as LeRobot aggregates them.

    ``min`` and ``max`` over the episodes, the count-weighted ``mean``, the
    pooled ``std`` (each episode's variance plus its squared offset from the
    mean, count-weighted) and the count-weighted mean of each quantile.
    """
    out: dict[str, Any] = {}
    for key in stats[0]:
        per = [s[key] for s in stats]
        counts = np.array([s["count"][0] for s in per], np.float64)[:, None]
        n = counts.sum()
        means = np.array([s["mean"] for s in per])
        mean = (means * counts).sum(axis=0) / n
        var = ((np.array([s["std"] for s in per]) ** 2 + (means - mean) ** 2) * counts).sum(axis=0) / n
        agg: dict[str, Any] = {
            "min": np.min([s["min"] for s in per], axis=0).tolist(),
            "max": np.max([s["max"] for s in per], axis=0).tolist(),
            "mean": mean.tolist(),
            "std": np.sqrt(var).tolist(),
            "count": [int(n)],
        }
        for q in (k for k in per[0] if k.startswith("q")):
            agg[q] = ((np.array([s[q] for s in per]) * counts).sum(axis=0) / n).tolist()
        out[key] = agg
    return out


class _Dataset:
    """One dataset being written: its frames streamed to Parquet files, its episodes and tasks kept."""

    def __init__(self, folder: Path, demo: Demonstration) -> None:
        self.pa, self.pq = F.arrow()
        self.folder = folder
        self.features = _features(demo, _regime_size(demo))
        self.fps = _check_grid(demo, None)
        self.tasks: dict[str, int] = {}
        self.episodes: list[dict[str, Any]] = []
        self.stats: list[dict[str, Any]] = []
        self.frames = 0
        self.file = (0, 0)  # chunk, file
        self.writer: Any = None
        self.written = 0  # bytes in the current data file

    def add(self, demo: Demonstration) -> None:
        """Write ``demo`` as the next episode."""
        _check_grid(demo, self.fps)
        task = self.tasks.setdefault(task_text(demo), len(self.tasks))
        episode = len(self.episodes)
        cols = _columns(demo, episode, self.frames, task)
        table = _table(self.pa, cols, self.features)
        self._write(table)
        stats = _stats(cols, self.features)
        row: dict[str, Any] = {
            "episode_index": episode,
            "tasks": [task_text(demo)],
            "length": demo.n_samples,
            "data/chunk_index": self.file[0],
            "data/file_index": self.file[1],
            "dataset_from_index": self.frames,
            "dataset_to_index": self.frames + demo.n_samples,
        }
        for key, st in stats.items():
            row.update({f"stats/{key}/{name}": value for name, value in st.items()})
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        self.episodes.append(row)
        self.stats.append(stats)
        self.frames += demo.n_samples

    def _write(self, table: Any) -> None:
        """Append ``table`` to the current data file, starting the next one past the format's file size."""
        if self.writer is not None and self.written + table.nbytes > F.DATA_FILES_SIZE_IN_MB * 1024**2:
            self.writer.close()
            self.writer = None
            chunk, file = self.file
            self.file = (chunk + 1, 0) if file == F.CHUNKS_SIZE - 1 else (chunk, file + 1)
        if self.writer is None:
            path = self.folder / F.DATA_PATH.format(chunk_index=self.file[0], file_index=self.file[1])
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = self.pq.ParquetWriter(path, schema=table.schema, compression="snappy", use_dictionary=True)
            self.written = 0
        self.writer.write_table(table)
        self.written += table.nbytes

    def close(self) -> LeRobotExport:
        """Write the meta data (info, stats, tasks, episodes, the card); the dataset is complete."""
        pd = importlib.import_module("pandas")  # a dependency of pgmpy; LeRobot writes its tasks' table with it
        if self.writer is not None:
            self.writer.close()
        meta = self.folder / "meta"
        episodes = self.folder / F.EPISODES_PATH.format(chunk_index=0, file_index=0)
        episodes.parent.mkdir(parents=True, exist_ok=True)
        self.pq.write_table(self.pa.Table.from_pylist(self.episodes), episodes, compression="snappy")
        tasks = pd.DataFrame({"task_index": list(self.tasks.values())}, index=list(self.tasks))
        tasks.to_parquet(self.folder / F.TASKS_PATH)
        info = {
            "codebase_version": F.CODEBASE_VERSION,
            "robot_type": "iauv",
            "total_episodes": len(self.episodes),
            "total_frames": self.frames,
            "total_tasks": len(self.tasks),
            "chunks_size": F.CHUNKS_SIZE,
            "data_files_size_in_mb": F.DATA_FILES_SIZE_IN_MB,
            "video_files_size_in_mb": F.VIDEO_FILES_SIZE_IN_MB,
            "fps": self.fps,
            "splits": {"train": f"0:{len(self.episodes)}"},
            "data_path": F.DATA_PATH,
            "video_path": None,
            "features": self.features,
        }
        (meta / "info.json").write_text(json.dumps(info, indent=4) + "\n", encoding="utf-8")
        (meta / "stats.json").write_text(json.dumps(_aggregate(self.stats), indent=4) + "\n", encoding="utf-8")
        (self.folder / "README.md").write_text(
            f"{F.README}\n\n{len(self.episodes)} episodes, {self.frames} frames at {self.fps} fps; tasks: "
            + "; ".join(self.tasks)
            + ".\n",
            encoding="utf-8",
        )
        return LeRobotExport(self.folder, len(self.episodes), self.frames, self.fps, tuple(self.tasks))


def _write_groups(demos: Iterable[Demonstration], work: Path) -> list[LeRobotExport]:
    """One dataset per layout in ``work``: ``ACTION``, then ``ACTION-2``... for an action's other layouts."""
    groups: dict[tuple[Any, ...], _Dataset] = {}
    names: set[str] = set()
    for demo in demos:
        key = _layout(demo)
        if key not in groups:
            name, k = demo.action, 1
            while name in names:
                k += 1
                name = f"{demo.action}-{k}"
            names.add(name)
            groups[key] = _Dataset(work / name, demo)
        groups[key].add(demo)
    return [g.close() for g in groups.values()]


# long only by its docstring: the columns and the conventions
def export_lerobot(
    source: str | os.PathLike[str], out: str | os.PathLike[str], *, overwrite: bool = False
) -> list[LeRobotExport]:
    """Write the demonstrations of a skill memory or an NPZ file as LeRobot datasets (format v3.0).

    Parameters
    ----------
    source : str or path-like
        A skill memory (a database URL such as ``sqlite:///memory.db``, or
        the path of a SQLite memory file), opened read-only; or an ``.npz``
        file of demonstrations (:func:`cogskills.io.save_npz`'s layout).
    out : str or path-like
        The folder to create: ``OUT/ACTION`` is one LeRobot dataset per
        layout of the demonstrations (the action, the DoFs, the features'
        and the regime's widths), ``OUT/ACTION-2`` ... when an action has
        several.
    overwrite : bool
        Replace ``out`` when it is a folder of datasets cogskills wrote.

    Returns
    -------
    list of LeRobotExport
        One per dataset, in the order of their first demonstration.

    Raises
    ------
    ValidationError
        Naming ``--demos`` or ``OUT`` and the fix: a source that is neither,
        a memory without demonstrations, a demonstration not sampled evenly
        (LeRobot's frames are at one rate: every sample within 0.1 ms of
        ``k / fps``), an ``out`` that exists (and, with ``overwrite``, is not
        ours), or pyarrow missing (the ``lerobot`` extra).  The datasets are
        built in a private folder beside ``out`` and moved in together, so
        nothing is left on error.

    Notes
    -----
    Each dataset follows LeRobot's format v3.0: ``meta/info.json``,
    ``meta/stats.json``, ``meta/tasks.parquet``,
    ``meta/episodes/chunk-000/file-000.parquet`` and
    ``data/chunk-CCC/file-FFF.parquet`` (a new file past 100 MB, a new
    chunk past 1000 files), one episode per demonstration in the source's
    order.  The frames' columns:

    | column | type | from the demonstration |
    | --- | --- | --- |
    | `observation.state` | float64 (D,) | the state row `x`; `names` the DoF names |
    | `action` | float64 (D,) | the next state row (the last row repeats): where it moves to |
    | `observation.NAME` | float64 (k,) | each sensed feature (`laser`, `theta`, ...) |
    | `time` | float64 | the sample's own time `t`, s |
    | `regime` | float64 (P,) | the regime vector, on every frame (only when the demonstrations have one) |
    | `phase` | string | the phase label (empty when it has none) |
    | `labels` | string | JSON: action, object, grasp, DoF names, angular flags, source, meta, content hash |
    | `timestamp` | float32 | `t - t[0]`, s |
    | `frame_index`, `episode_index`, `index`, `task_index` | int64 | LeRobot's bookkeeping |

    The task of an episode is the text of its labels (:func:`task_text`,
    e.g. ``pick-up the box, top grasp``).  The numbers are float64 so that
    :func:`read_lerobot` gives the same demonstrations back (equal content
    hashes).  ``stats.json`` holds each numeric feature's ``min``, ``max``,
    ``mean``, ``std``, ``count`` and quantiles ``q01`` ... ``q99``: per
    episode over its frames, then aggregated as LeRobot does.  The frame
    rate is the first demonstration's median sample rate, rounded.
    """
    from .._atomic import staged_dir
    from ._export_demos import demos_of

    dest = _check_out_folder(out, "a LeRobot export writes")
    names, demos, mem = demos_of(os.fspath(source))
    try:
        with staged_dir(
            dest,
            overwrite=overwrite,
            is_ours=F.is_our_dataset,
            flag="OUT",
            what="a folder of LeRobot datasets cogskills wrote",
        ) as work:
            try:
                done = _write_groups(demos, work)
            except OSError as exc:
                reason = getattr(exc, "strerror", None) or type(exc).__name__
                raise OSError(f"OUT {out}: writing failed ({reason}); nothing was left at OUT") from exc
    finally:
        if mem is not None:
            mem.close()
    return [LeRobotExport(dest / d.path.name, d.episodes, d.frames, d.fps, d.tasks) for d in done]
