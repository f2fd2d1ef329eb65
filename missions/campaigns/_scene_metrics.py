"""The figures of open-scene episodes: success per cell and per clutter, the target, the grasp, the tracks.

:func:`scene_metrics` is a pure function of the episodes' results (the dicts
:func:`~missions.campaigns.run_episode` returns for task ``"scene"``); episodes
that ended in an ``error`` (not the robot's doing) are counted apart and left out
of every rate.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["scene_metrics"]


def _rate(hits: int, n: int) -> float | None:
    return None if n == 0 else hits / n


def _cells(rows: Sequence[Mapping[str, Any]], key: Any) -> dict[str, dict[str, Any]]:
    out: dict[str, list[bool]] = {}
    for r in rows:
        out.setdefault(key(r), []).append(bool(r.get("success")))
    return {k: {"n": len(v), "success": sum(v), "rate": _rate(sum(v), len(v))} for k, v in sorted(out.items())}


def _flag(rows: Sequence[Mapping[str, Any]], name: str) -> dict[str, Any]:
    """Episodes where ``name`` is known (not None), and how many of them it is true in."""
    known = [bool(r[name]) for r in rows if r.get(name) is not None]
    return {"n": len(known), "true": sum(known), "rate": _rate(sum(known), len(known))}


def scene_metrics(results: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The open-scene figures of a list of episode results.

    Parameters
    ----------
    results : iterable of mapping
        Scene episode results (``success``, ``action``, ``goal_object``, ``objects``,
        ``wrong_object``, ``target_right``, ``decided_grasp``, ``teacher_grasp``,
        ``fallback_used``, ``track_classes``, ``context_mode``; ``error`` when the episode
        failed for a reason not the robot's).

    Returns
    -------
    dict
        ``n``, ``errors``, ``success`` (n, success, rate); ``by_cell`` keyed
        ``"action/object"`` and ``by_objects`` keyed by the object count, each
        ``{n, success, rate}``; ``target_right`` and ``fallback_used`` (``{n, true, rate}``
        over the episodes where it is known); ``wrong_object`` (``{n, true, rate}``: a
        wrong object touched or moved); ``grasp_agreement`` (``{n, true, rate}`` over the
        episodes with both a decided and a teacher grasp); ``decisions``, the table
        ``{teacher grasp: {decided grasp: count}}`` (``"none"`` for a missing one);
        ``confusion``, ``{true kind: {predicted kind: count}}`` over every classified track;
        ``context`` the count per context mode.
    """
    rows_all = [dict(r) for r in results]
    errors = [r for r in rows_all if r.get("error")]
    rows = [r for r in rows_all if not r.get("error")]
    wins = sum(bool(r.get("success")) for r in rows)
    both = [r for r in rows if r.get("decided_grasp") and r.get("teacher_grasp")]
    agree = sum(r["decided_grasp"] == r["teacher_grasp"] for r in both)
    decisions: dict[str, dict[str, int]] = {}
    for r in rows:
        t, d = str(r.get("teacher_grasp") or "none"), str(r.get("decided_grasp") or "none")
        decisions.setdefault(t, {})
        decisions[t][d] = decisions[t].get(d, 0) + 1
    confusion: dict[str, dict[str, int]] = {}
    for r in rows:
        for truth, pred in r.get("track_classes") or ():
            confusion.setdefault(str(truth), {})
            confusion[str(truth)][str(pred)] = confusion[str(truth)].get(str(pred), 0) + 1
    context: dict[str, int] = {}
    for r in rows:
        m = str(r.get("context_mode", "inferred"))
        context[m] = context.get(m, 0) + 1
    wrong = [r.get("wrong_object") is not None for r in rows]
    return {
        "n": len(rows),
        "errors": len(errors),
        "success": {"n": len(rows), "success": wins, "rate": _rate(wins, len(rows))},
        "by_cell": _cells(rows, lambda r: f"{r.get('action')}/{r.get('goal_object')}"),
        "by_objects": _cells(rows, lambda r: str(r.get("objects"))),
        "target_right": _flag(rows, "target_right"),
        "wrong_object": {"n": len(rows), "true": sum(wrong), "rate": _rate(sum(wrong), len(rows))},
        "grasp_agreement": {"n": len(both), "true": agree, "rate": _rate(agree, len(both))},
        "decisions": {k: dict(sorted(v.items())) for k, v in sorted(decisions.items())},
        "fallback_used": _flag(rows, "fallback_used"),
        "confusion": {k: dict(sorted(v.items())) for k, v in sorted(confusion.items())},
        "context": dict(sorted(context.items())),
    }
