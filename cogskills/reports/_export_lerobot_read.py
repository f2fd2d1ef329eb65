"""Reading a LeRobot dataset (format v3.0) as demonstrations: ours, or any with an ``observation.state``.

The input is untrusted: ``meta/info.json`` is size-limited and checked
field by field, the frames' sizes the Parquet footers declare are checked
against the import limit before a table is read, and every demonstration
goes through :class:`~cogskills.Demonstration`'s validation.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from . import _export_lerobot_format as F

if TYPE_CHECKING:
    from ..data import Demonstration

__all__ = ["read_lerobot"]

_INFO_MAX_BYTES = 4 * 1024**2
#: the frames' columns that are not sensed features
_OWN = {"observation.state", "action", "time", "regime", "phase", "labels", *F.INDEX_FEATURES}


def _info(root: Path) -> dict[str, Any]:
    """``meta/info.json``, checked: version 3.0, features with a dtype and a shape, an ``observation.state``."""
    path = root / F.INFO_PATH
    if not path.is_file():
        raise ValidationError(
            f"{root}: not a LeRobot dataset (no {F.INFO_PATH}); give the folder of one dataset "
            f"(cogskills export --format lerobot writes OUT/ACTION)"
        )
    if path.stat().st_size > _INFO_MAX_BYTES:
        raise ValidationError(f"{path}: over {_INFO_MAX_BYTES // 1024**2} MiB; not the info of a LeRobot dataset")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValidationError(f"{path}: not JSON ({exc}); check that the dataset is complete") from None
    if not isinstance(info, dict):
        raise ValidationError(f"{path}: not a JSON object; not the info of a LeRobot dataset")
    version = info.get("codebase_version")
    if version != F.CODEBASE_VERSION:
        raise ValidationError(
            f"{path}: LeRobot format {version!r}; this reads {F.CODEBASE_VERSION} (convert older datasets "
            f"with LeRobot's convert_dataset_v21_to_v30)"
        )
    feats = info.get("features")
    if not isinstance(feats, dict) or "observation.state" not in feats:
        raise ValidationError(f"{path}: no observation.state feature; a demonstration needs the state")
    for key, ft in feats.items():
        if not isinstance(ft, dict) or "dtype" not in ft or not isinstance(ft.get("shape"), list):
            raise ValidationError(f"{path}: feature {key!r} has no dtype and shape list; the dataset is damaged")
    return info


def _names(ft: dict[str, Any], d: int) -> list[str] | None:
    """The DoF names of the state feature (a list, or a mapping holding one), when it has ``d`` of them."""
    names = ft.get("names")
    if isinstance(names, dict) and len(names) == 1:
        names = next(iter(names.values()))
    if isinstance(names, list) and len(names) == d and all(isinstance(n, str) for n in names):
        return names
    return None


def _table(root: Path, info: dict[str, Any], max_bytes: int | None) -> Any:
    """All frames, their declared sizes checked against the import limit before any is read."""
    from ..io._common import Budget, resolve_max_bytes

    pa, pq = F.arrow()
    paths = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not paths:
        raise ValidationError(f"{root}: no data/chunk-*/file-*.parquet; the dataset has no frames")
    feats = info["features"]
    width = sum(int(np.prod(ft["shape"])) for k, ft in feats.items() if ft["dtype"] not in ("image", "video", "string"))
    budget = Budget(resolve_max_bytes(max_bytes))
    tables = []
    for path in paths:
        try:
            rows = pq.read_metadata(path).num_rows
            budget.take(rows * width * 8, f"{path.relative_to(root)} ({rows} frames)")
            tables.append(pq.read_table(path))
        except (OSError, pa.ArrowException) as exc:
            raise ValidationError(f"{path}: cannot read it ({exc}); check that the dataset is complete") from None
    try:
        return pa.concat_tables(tables)
    except pa.ArrowException as exc:
        raise ValidationError(
            f"{root}: its data files differ in their columns ({exc}); the dataset is damaged"
        ) from None


def _column(table: Any, name: str, rows: NDArray[np.int64]) -> NDArray[Any]:
    """Column ``name`` at ``rows``: (n, k) for a list column, (n,) for a scalar one."""
    col = table.column(name).take(rows).combine_chunks()
    if hasattr(col, "flatten") and hasattr(col.type, "list_size"):
        return np.asarray(col.flatten().to_numpy(zero_copy_only=False)).reshape(len(rows), col.type.list_size)
    if hasattr(col.type, "value_type"):  # a variable-length list
        return np.array(col.to_pylist(), dtype=np.float64)
    return np.asarray(col.to_numpy(zero_copy_only=False))


def _episode(table: Any, rows: NDArray[np.int64], info: dict[str, Any], labels: Any, source: str) -> Demonstration:
    """One episode as a demonstration; the labels the caller gives win over the dataset's."""
    from ..io._common import build

    names = table.column_names
    x = np.asarray(_column(table, "observation.state", rows), np.float64)
    x = x.reshape(len(rows), -1)
    own: dict[str, Any] = {}
    if "labels" in names:
        text = str(_column(table, "labels", rows[:1])[0])
        try:
            own = json.loads(text)
        except json.JSONDecodeError:
            raise ValidationError(f"{source}: its labels column is not JSON; the dataset is damaged") from None
        if not isinstance(own, dict):
            raise ValidationError(f"{source}: its labels column is not a JSON object; the dataset is damaged")
    if "time" in names:
        t = np.asarray(_column(table, "time", rows), np.float64)
    else:
        t = np.asarray(_column(table, "timestamp", rows), np.float64)
    phase = None
    if "phase" in names:
        ph = [str(p) for p in _column(table, "phase", rows)]
        phase = ph if all(ph) else None
    regime = np.asarray(_column(table, "regime", rows[:1]), np.float64)[0] if "regime" in names else None
    features = {
        k[len("observation.") :]: np.asarray(_column(table, k, rows), np.float64).reshape(len(rows), -1)
        for k, ft in info["features"].items()
        if k.startswith("observation.") and k not in _OWN and ft["dtype"] not in ("image", "video", "string")
    }
    dof_names = own.get("dof_names") or _names(info["features"]["observation.state"], x.shape[1])
    return build(
        t,
        x,
        source=str(own.get("source") or source),
        labels=labels,
        dof_names=dof_names or [f"q{i}" for i in range(x.shape[1])],
        angular=own.get("angular"),
        phase=phase,
        regime=regime,
        features=features,
        file_labels=own,
        meta=own.get("meta") if isinstance(own.get("meta"), dict) else None,
    )


def read_lerobot(
    path: str | os.PathLike[str],
    *,
    action: str | None = None,
    object: str | None = None,
    grasp: str | None = None,
    regime: Any = None,
    regime_level: str | None = None,
    angular: Sequence[str] = (),
    max_bytes: int | None = None,
) -> list[Demonstration]:
    """The episodes of a LeRobot dataset (format v3.0) as demonstrations, one each, in episode order.

    Parameters
    ----------
    path : str or path-like
        The dataset's folder (the one holding ``meta/info.json``).
    action, object, grasp : str, optional
        Task labels; given ones replace the dataset's (its ``labels``
        column, which :func:`export_lerobot` writes); required for a
        dataset without one.
    regime : array-like, shape (P,), optional
        Regime vector of every demonstration (replaces the ``regime`` column).
    regime_level : str, optional
        ``none`` / ``moderate`` / ``high``, kept in ``meta``.
    angular : sequence of str
        DoF names that are angles (rad), added to the dataset's flags.
    max_bytes : int, optional
        Most bytes the decoded frames may take (as :func:`cogskills.io.load`).

    Returns
    -------
    list of Demonstration
        ``t`` from the ``time`` column (else ``timestamp``), ``x`` from
        ``observation.state``, the features from the other numeric
        ``observation.*`` columns, the phase from ``phase`` (when every
        frame has one), the DoF names from the labels, else the state
        feature's ``names``, else ``q0`` ...

    Raises
    ------
    ValidationError
        Naming the file: not a dataset of format v3.0, damaged tables, no
        label for a demonstration, frames over the import limit, or
        pyarrow missing (the ``lerobot`` extra).
    """
    from ..io._common import Labels

    root = Path(path)
    info = _info(root)
    table = _table(root, info, max_bytes)
    if "episode_index" not in table.column_names or "observation.state" not in table.column_names:
        raise ValidationError(f"{root}: the frames have no episode_index or observation.state column")
    ep = np.asarray(table.column("episode_index").to_numpy(), np.int64)
    order = np.argsort(ep, kind="stable")
    labels = Labels(action, object, grasp, regime, angular, regime_level)
    demos = []
    for e in np.unique(ep):
        rows = order[ep[order] == e]
        if "frame_index" in table.column_names:
            rows = rows[np.argsort(np.asarray(table.column("frame_index").take(rows).to_numpy()), kind="stable")]
        demos.append(_episode(table, rows, info, labels, f"{root}#episode {int(e)}"))
    return demos
