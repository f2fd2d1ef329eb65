"""The parts of LeRobot's dataset format (codebase version 3.0) the writer and the reader share.

A LeRobot v3.0 dataset is a folder of Parquet tables and JSON files:
``meta/info.json`` (the frame rate, the features and their shapes, the
paths), ``meta/stats.json`` (each numeric feature's statistics),
``meta/tasks.parquet`` (the task texts and their ``task_index``),
``meta/episodes/chunk-CCC/file-FFF.parquet`` (one row per episode) and
``data/chunk-CCC/file-FFF.parquet`` (one row per frame).  The frames'
Parquet schema carries the Hugging Face ``datasets`` features as its
``huggingface`` metadata, which is how ``datasets`` (and LeRobot through
it) loads the columns with their shapes.

Only :mod:`pyarrow` is needed, imported when a dataset is written or read
(the ``lerobot`` extra).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError

__all__ = [
    "CHUNKS_SIZE",
    "CODEBASE_VERSION",
    "DATA_FILES_SIZE_IN_MB",
    "DATA_PATH",
    "EPISODES_PATH",
    "INDEX_FEATURES",
    "INFO_PATH",
    "QUANTILES",
    "README",
    "STATS_PATH",
    "TASKS_PATH",
    "arrow",
    "feature_stats",
    "hf_features",
    "is_our_dataset",
]

#: the LeRobot dataset format written and read (``info.json``'s ``codebase_version``)
CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
#: the format's path patterns (``info.json``'s ``data_path``; the episodes' table alike)
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
#: the format's defaults: files per chunk folder, most megabytes of one data file
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
#: the quantiles ``stats.json`` holds (``q01`` ... ``q99``)
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
#: the per-frame bookkeeping every LeRobot dataset has, as the format declares them
INDEX_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
#: the dataset card's first line: how a folder cogskills wrote is recognised
README = "# cogskills demonstrations (LeRobot dataset format v3.0)"
_ARROW_TYPES = {"float64": "float64", "float32": "float32", "int64": "int64", "bool": "bool_", "string": "string"}


def arrow() -> tuple[Any, Any]:
    """``pyarrow`` and ``pyarrow.parquet``, or a ValidationError naming the extra to install."""
    try:
        return importlib.import_module("pyarrow"), importlib.import_module("pyarrow.parquet")
    except ImportError:
        raise ValidationError(
            "the LeRobot dataset format needs pyarrow; install it with pip install 'cogskills[lerobot]'"
        ) from None


def arrow_type(pa: Any, feature: Mapping[str, Any]) -> Any:
    """The Arrow type of a LeRobot feature: a scalar for shape ``(1,)``, a fixed-size list for ``(k,)``."""
    scalar = getattr(pa, _ARROW_TYPES[feature["dtype"]])()
    shape = list(feature["shape"])
    return scalar if shape == [1] else pa.list_(scalar, int(shape[0]))


def hf_features(features: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The Hugging Face ``datasets`` features of LeRobot ``features`` (the Parquet ``huggingface`` metadata).

    A feature of shape ``(1,)`` is a ``Value``, one of shape ``(k,)`` a
    ``List`` of ``k`` values, as LeRobot's own conversion maps them.
    """
    out: dict[str, Any] = {}
    for key, ft in features.items():
        value = {"dtype": ft["dtype"], "_type": "Value"}
        out[key] = (
            value if list(ft["shape"]) == [1] else {"feature": value, "length": int(ft["shape"][0]), "_type": "List"}
        )
    return out


def schema(pa: Any, features: Mapping[str, Mapping[str, Any]]) -> Any:
    """The frames' Arrow schema, with the ``datasets`` features as its ``huggingface`` metadata."""
    fields = [pa.field(k, arrow_type(pa, ft)) for k, ft in features.items()]
    meta = {"huggingface": json.dumps({"info": {"features": hf_features(features)}})}
    return pa.schema(fields, metadata=meta)


def feature_stats(values: NDArray[Any]) -> dict[str, list[float] | list[int]]:
    """``min``, ``max``, ``mean``, ``std``, ``count`` and the quantiles of ``values`` per column.

    Parameters
    ----------
    values : ndarray, shape (n,) or (n, k)
        The feature's frames (``n >= 1``).

    Returns
    -------
    dict
        Each statistic as a list of ``k`` numbers (one for a scalar
        feature); ``count`` is ``[n]``.  The quantiles are computed over
        the frames themselves (``numpy.quantile``, linear).
    """
    a = np.asarray(values, dtype=np.float64)
    a = a.reshape(len(a), -1)
    out: dict[str, Any] = {
        "min": a.min(axis=0).tolist(),
        "max": a.max(axis=0).tolist(),
        "mean": a.mean(axis=0).tolist(),
        "std": a.std(axis=0).tolist(),
        "count": [len(a)],
    }
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(a, q, axis=0).tolist()
    return out


def is_our_dataset(path: Path) -> bool:
    """Whether ``path`` is a folder of LeRobot datasets that cogskills wrote (each with our card)."""
    if not path.is_dir() or path.is_symlink():
        return False
    entries = list(path.iterdir())
    for entry in entries:
        card = entry / "README.md"
        if entry.is_symlink() or not entry.is_dir() or not (entry / INFO_PATH).is_file() or not card.is_file():
            return False
        try:
            with open(card, encoding="utf-8") as fh:
                if fh.readline().rstrip("\n") != README:
                    return False
        except (OSError, UnicodeDecodeError):
            return False
    return bool(entries)
