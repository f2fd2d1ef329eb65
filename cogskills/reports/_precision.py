"""Precision per task family and on the robot's own streams (Santos et al. Table II, scored honestly).

Pooled over every family, a precision counts frames whose estimate cannot be
wrong: the valve family's object and grasp have one state each, and the
executor is *given* the action (the mission goal), so scoring it measures
nothing.  :func:`family_precision` scores each family (the streams' action)
apart, with the action given as the executor gives it, and leaves out of a
family every variable whose labels show one state in it.

:func:`robot_stream_counts` scores what the robot itself estimated while it ran
(its run log) against the teacher's labelling of the same ticks: the phase the
scenario's labelling rule gives the true state of that run (the scorer knows
the truth; the robot never did), and the object, grasp and current regime the
world held.  :func:`robot_stream_precision` pools such counts per family.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..validation import ValidationError
from ._confusion import MODES, confusion_report

__all__ = [
    "GIVEN_VARIABLES",
    "ROBOT_STREAM_EVENTS",
    "family_confusions",
    "family_precision",
    "robot_stream_counts",
    "robot_stream_precision",
]

#: variables the executor is given (the mission goal), never scored
GIVEN_VARIABLES = ("action",)
#: run-log events whose ``posterior`` is the robot's context estimate at that moment
ROBOT_STREAM_EVENTS = ("context", "memory", "object at reach")


def _scored(counts: NDArray[np.int64]) -> bool:
    """A confusion (rows true) scores something when its truth shows two states or more."""
    return int((counts.sum(axis=1) > 0).sum()) > 1


def family_precision(
    confusions: Mapping[str, Mapping[str, Mapping[str, ArrayLike]]], *, given: Sequence[str] = GIVEN_VARIABLES
) -> dict[str, dict[str, Any]]:
    """Precision per family from its confusions, single-state and given variables left out.

    Parameters
    ----------
    confusions : mapping
        ``confusions[family][variable][mode]``: the confusion counts, shape (k, k),
        rows the true state, columns the estimate (``mode`` in :data:`MODES`).
    given : sequence of str, default :data:`GIVEN_VARIABLES`
        Variables the executor is given; left out of every family.

    Returns
    -------
    dict
        Per family: ``per_frame`` and ``filtered`` (variable -> fraction of frames
        right), ``counts`` (mode -> variable -> ``[right, frames]``) and
        ``left_out`` (the variables not scored: given, or one true state in the family).
    """
    out: dict[str, dict[str, Any]] = {}
    for fam, by_var in confusions.items():
        res: dict[str, Any] = {m: {} for m in MODES}
        res["counts"] = {m: {} for m in MODES}
        left = []
        for var, modes in by_var.items():
            mats = {m: np.asarray(modes[m], dtype=np.int64) for m in MODES if m in modes}
            for m, c in mats.items():
                if c.ndim != 2 or c.shape[0] != c.shape[1]:
                    raise ValidationError(f"confusions[{fam!r}][{var!r}][{m!r}] must be square (k, k), got {c.shape}")
            if var in given or not mats or not all(_scored(c) for c in mats.values()):
                left.append(var)
                continue
            for m, c in mats.items():
                n = int(c.sum())
                res[m][var] = float(np.trace(c)) / n
                res["counts"][m][var] = [int(np.trace(c)), n]
        res["left_out"] = sorted(left)
        out[fam] = res
    return out


def family_confusions(
    network: Any, streams: Sequence[Any], *, given: Sequence[str] = GIVEN_VARIABLES
) -> tuple[dict[str, dict[str, dict[str, NDArray[np.int64]]]], dict[str, int]]:
    """Confusions per family (the streams' action), each family interpreted with its action given.

    Returns
    -------
    confusions : dict
        ``confusions[family][variable][mode]`` (k, k) counts, for :func:`family_precision`.
    frames : dict of str to int
        Frames per family.
    """
    by_fam: dict[str, list[Any]] = {}
    for d in streams:
        by_fam.setdefault(str(d.action), []).append(d)
    conf: dict[str, dict[str, dict[str, NDArray[np.int64]]]] = {}
    frames = {}
    for fam, ds in by_fam.items():
        hold = {"action": fam} if "action" in given and "action" in network.variables else {}
        rep = confusion_report(network, ds, given=hold, source=f"family {fam}")
        conf[fam] = {v: {m: r[m].counts for m in MODES} for v, r in rep.variables.items()}
        for v in given:
            if v in network.variables and v not in conf[fam]:
                conf[fam][v] = {}  # given: recorded as left out
        frames[fam] = int(sum(d.n_samples for d in ds))
    return conf, frames


def _map(posterior: Mapping[str, float]) -> str | None:
    return max(posterior, key=lambda k: posterior[k]) if posterior else None


def robot_stream_counts(
    phase_filtered: ArrayLike,
    teacher_phase: ArrayLike,
    events: Iterable[Mapping[str, Any]],
    truth: Mapping[str, str],
    *,
    phases: Sequence[str],
) -> dict[str, list[int]]:
    """The robot's own estimates of one run against the teacher's labels: ``[right, scored]`` per variable.

    Parameters
    ----------
    phase_filtered : array-like, shape (n,)
        The run log's ``phase_filtered`` channel: per tick the index (into ``phases``)
        of the filtered MAP phase, NaN where the robot had no estimate (counted wrong).
    teacher_phase : array-like of str, shape (n,)
        The teacher's phase label of the same ticks.
    events : iterable of dict
        The run log's events; those in :data:`ROBOT_STREAM_EVENTS` with a
        ``posterior`` are the robot's context estimate at that moment.
    truth : mapping of str to str
        What the world held (``object``, ``grasp``, ``regime``): each variable of an
        event's posterior that is in ``truth`` and not in :data:`GIVEN_VARIABLES` is scored
        by its MAP (the grasp by the grasp decision's, once taken).
    phases : sequence of str
        The phase names in the channel's index order.

    Returns
    -------
    dict of str to [int, int]
        ``phase``: ticks right and ticks; every other variable: events right and events.
    """
    est = np.asarray(phase_filtered, dtype=float).reshape(-1)
    lab = np.asarray(teacher_phase, dtype=str).reshape(-1)
    if est.shape != lab.shape:
        raise ValidationError(f"teacher_phase has {lab.size} ticks, phase_filtered {est.size}; label the same ticks")
    names = np.asarray(list(phases), dtype=str)
    ok = np.isfinite(est) & (est >= 0) & (est < len(names))
    right = np.zeros(est.shape, dtype=bool)
    right[ok] = names[est[ok].astype(int)] == lab[ok]
    out = {"phase": [int(right.sum()), int(est.size)]}
    for ev in events:
        post = ev.get("posterior")
        if ev.get("event") not in ROBOT_STREAM_EVENTS or not isinstance(post, Mapping):
            continue
        for var, true in truth.items():
            if var in GIVEN_VARIABLES:
                continue
            p = post.get("grasp_decision") if var == "grasp" and post.get("grasp_decision") else post.get(var)
            if not isinstance(p, Mapping) or not p:
                continue
            k = out.setdefault(var, [0, 0])
            k[0] += int(_map(p) == true)
            k[1] += 1
    return out


def robot_stream_precision(episodes: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Precision of the robot's own streams per family, pooled over episodes.

    Parameters
    ----------
    episodes : iterable of dict
        Episode results carrying ``robot_stream``: ``{"family": action, "counts":
        {variable: [right, scored]}, "truth": {variable: state}}`` (episodes
        without it, and errored ones, are skipped).

    Returns
    -------
    dict
        Per family: ``precision`` (variable -> fraction right), ``counts``
        (variable -> ``[right, scored]``: ticks for the phase, logged estimates for
        the rest), ``episodes`` and ``left_out`` (variables whose truth shows one
        state over the family's episodes).
    """
    pooled: dict[str, dict[str, list[int]]] = {}
    states: dict[str, dict[str, set[str]]] = {}
    n_ep: dict[str, int] = {}
    for r in episodes:
        rs = r.get("robot_stream")
        if not isinstance(rs, Mapping) or r.get("error"):
            continue
        fam = str(rs["family"])
        n_ep[fam] = n_ep.get(fam, 0) + 1
        for var, (k, n) in rs["counts"].items():
            t = pooled.setdefault(fam, {}).setdefault(var, [0, 0])
            t[0] += int(k)
            t[1] += int(n)
        for var, s in (rs.get("truth") or {}).items():
            states.setdefault(fam, {}).setdefault(var, set()).add(str(s))
    out: dict[str, dict[str, Any]] = {}
    for fam, by_var in pooled.items():
        one = sorted(v for v, ss in states.get(fam, {}).items() if len(ss) < 2 and v in by_var)
        kept = {v: kn for v, kn in by_var.items() if v not in one and kn[1] > 0}
        out[fam] = {
            "precision": {v: k / n for v, (k, n) in kept.items()},
            "counts": kept,
            "episodes": n_ep[fam],
            "left_out": one,
        }
    return out
