"""Named columns of demonstrations for the GMM skill, and its parameter checks.

``"t"`` and ``"s"`` are time since the first sample and normalised time; a
DoF name is a column of ``Demonstration.x``; a feature is named by its key
(one column) or ``key[j]`` (column ``j``).  See :mod:`cogskills.skills._gmm`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator

from ..data import Demonstration
from ..geometry import TWO_PI
from ..validation import ValidationError, check_names

__all__ = [
    "TIME_COLUMNS",
    "angular_columns",
    "check_param_names",
    "column",
    "column_names",
    "resolve_seed",
    "stacked_columns",
]

#: reserved column names: they always mean time
TIME_COLUMNS = ("t", "s")
_FEATURE_COLUMN = re.compile(r"^(?P<key>.+)\[(?P<col>\d+)\]$")


def _available_columns(demo: Demonstration) -> list[str]:
    cols = list(TIME_COLUMNS) + [n for n in demo.dof_names if n not in TIME_COLUMNS]
    for key, arr in demo.features.items():
        if arr.shape[1] == 1:
            cols.append(key)
        else:
            cols.append(f"{key}[0..{arr.shape[1] - 1}]")
    return cols


def column(demo: Demonstration, name: str, field: str, index: int) -> NDArray[np.float64]:
    """One named column of one demonstration, shape (n,)."""
    if name in TIME_COLUMNS:
        t: NDArray[np.float64] = demo.t - demo.t[0]
        return t if name == "t" else t / t[-1]
    if name in demo.dof_names:
        return demo.x[:, demo.dof_names.index(name)]
    feat = demo.features.get(name)
    if feat is not None:
        if feat.shape[1] != 1:
            raise ValidationError(
                f"column {name!r} in {field} names a feature with {feat.shape[1]} columns; "
                f"pick one as {name}[0] .. {name}[{feat.shape[1] - 1}]"
            )
        return feat[:, 0]
    match = _FEATURE_COLUMN.match(name)
    if match and match["key"] in demo.features:
        feat = demo.features[match["key"]]
        col = int(match["col"])
        if col >= feat.shape[1]:
            raise ValidationError(
                f"column {name!r} in {field} is out of range: feature {match['key']!r} has "
                f"{feat.shape[1]} columns (0..{feat.shape[1] - 1})"
            )
        return feat[:, col]
    raise ValidationError(
        f"unknown column {name!r} in {field} (demonstrations[{index}]); expected one of "
        f"{', '.join(_available_columns(demo))}"
    )


def angular_columns(demo: Demonstration, names: Sequence[str]) -> list[int]:
    """Positions in ``names`` of the DoF columns flagged angular in ``demo``."""
    return [
        j
        for j, c in enumerate(names)
        if c not in TIME_COLUMNS and c in demo.dof_names and bool(demo.angular[demo.dof_names.index(c)])
    ]


def resolve_seed(random_state: Any) -> int:
    """An int seed for scikit-learn from an int, a Generator or None."""
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**31 - 1))
    if random_state is None:
        return int(np.random.default_rng().integers(0, 2**31 - 1))
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        return int(random_state)
    raise ValidationError(f"random_state must be None, an int or a numpy Generator, got {type(random_state).__name__}")


def check_param_names(est: BaseEstimator, params: dict[str, Any]) -> None:
    """Refuse unknown constructor parameter names before anything is set."""
    valid = est.get_params(deep=False)
    for key in params:
        if key not in valid:
            raise ValidationError(
                f"unknown parameter {key!r} for {type(est).__name__}; valid: {', '.join(sorted(valid))}"
            )


def column_names(field: str, value: Sequence[str], what: str) -> tuple[str, ...]:
    """Check ``inputs`` / ``outputs``: a non-empty sequence of distinct column names."""
    if isinstance(value, str):
        raise ValidationError(
            f"{field} must be a sequence of column names, got the string {value!r}; write {field}=({value!r},)"
        )
    names = tuple(str(c) for c in value)
    if not names:
        raise ValidationError(f"{field} is empty; give at least one {what}")
    check_names(field, names, len(names))
    return names


def stacked_columns(
    demos: Sequence[Demonstration], names: Sequence[str], inputs: Sequence[str]
) -> tuple[NDArray[np.float64], list[int]]:
    """The named columns of all demonstrations stacked ``(sum n, len(names))``, and the angular ones.

    Angular DoF columns are unwrapped along each demonstration and shifted by
    multiples of :math:`2\\pi` onto the first demonstration's branch.
    """
    blocks = [
        np.column_stack([column(d, c, "inputs" if c in inputs else "outputs", i) for c in names])
        for i, d in enumerate(demos)
    ]
    angular = angular_columns(demos[0], names)
    for j in angular:
        # angles: continuous along each demo, all on the first demo's branch
        ref = None
        for b in blocks:
            b[:, j] = np.unwrap(b[:, j])
            ref = b[0, j] if ref is None else ref
            b[:, j] -= TWO_PI * np.round((b[0, j] - ref) / TWO_PI)
    return np.vstack(blocks), angular
