"""The figures of open-scene episodes: success per cell and per clutter, the target, the grasp, the tracks.

:func:`scene_metrics` is a pure function of the episodes' results (the dicts
:func:`~missions.campaigns.run_episode` returns for task ``"scene"``); episodes
that ended in an ``error`` (not the robot's doing) are counted apart and left out
of every rate.  :func:`scene_targets` sets the figures of the open-scene
sub-cells (:data:`SCENE_SUBCELLS`, each episode's ``subcell``) against their
targets (:data:`SCENE_TARGETS`), each rate with its counts and 95 % Wilson interval.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["SCENE_SUBCELLS", "SCENE_TARGETS", "scene_metrics", "scene_targets"]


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
        ``context`` the count per context mode; ``by_subcell`` keyed by the episodes'
        ``subcell`` (:data:`SCENE_SUBCELLS`; episodes without one left out), ``{n, success, rate}``.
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
        "by_subcell": _cells([r for r in rows if r.get("subcell")], lambda r: str(r["subcell"])),
    }


#: the open-scene sub-cells: one pick-up object, three pick-up objects, push (seeded object
#: count), a moderate current (pick-up and push, seeded count) and the fallback scenes (the
#: decided cell empty in the memory the episodes ran on)
SCENE_SUBCELLS = ("pick-up_1", "pick-up_3", "push", "moderate", "fallback")

#: per target: the comparison and the bound (a rate; ``context_gap`` in fractions, the absolute
#: difference of the inferred and the given context's success over the same scenes)
SCENE_TARGETS: Mapping[str, tuple[str, float]] = {
    "pick_up_one_object": (">=", 0.90),
    "pick_up_three_objects": (">=", 0.85),
    "push": (">=", 0.85),
    "fallback": (">=", 0.75),
    "moderate_current": (">=", 0.80),
    "wrong_object": ("<=", 0.02),
    "target_right": (">=", 0.98),
    "grasp_agreement": (">=", 0.90),
    "context_gap": ("abs<=", 0.03),
}

#: the sub-cell whose episodes' success each success target counts
_SUCCESS_OF = {
    "pick_up_one_object": "pick-up_1",
    "pick_up_three_objects": "pick-up_3",
    "push": "push",
    "fallback": "fallback",
    "moderate_current": "moderate",
}


def _count(hits: int, n: int) -> dict[str, Any]:
    """``k``, ``n``, ``"k/n"``, the rate and its 95 % Wilson interval (None, None when ``n`` is 0)."""
    from cogskills.reports import wilson_interval

    rate = _rate(hits, n)
    ci = None if n == 0 else [float(v) for v in wilson_interval(hits, n)]
    return {"value": rate, "k": int(hits), "n": int(n), "count": f"{hits}/{n}", "ci95": ci}


def _met(name: str, value: float | None) -> dict[str, Any]:
    op, bound = SCENE_TARGETS[name]
    if value is None:
        met = None
    elif op == ">=":
        met = value >= bound
    elif op == "<=":
        met = value <= bound
    else:
        met = abs(value) <= bound
    return {"target": bound, "op": op, "met": met}


def _scene_key(r: Mapping[str, Any]) -> tuple[Any, ...]:
    """What makes two runs the same scene: the sub-cell, action, seeds, current and object count."""
    return (r.get("subcell"), r.get("action"), r.get("seed"), r.get("world_seed"), r.get("level"), r.get("objects"))


def _context_gap(rows: Sequence[Mapping[str, Any]], given: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Inferred minus given success over the scenes both runs hold (neither an error)."""
    by_key = {_scene_key(r): r for r in given}
    pairs = [(r, by_key[_scene_key(r)]) for r in rows if _scene_key(r) in by_key]
    k_inf = sum(bool(a.get("success")) for a, _ in pairs)
    k_giv = sum(bool(b.get("success")) for _, b in pairs)
    n = len(pairs)
    value = None if n == 0 else (k_inf - k_giv) / n
    return {
        "value": value,
        "n": n,
        "count": f"{k_inf}/{n} inferred, {k_giv}/{n} given",
        "inferred": _count(k_inf, n),
        "given": _count(k_giv, n),
        **_met("context_gap", value),
    }


def scene_targets(
    results: Iterable[Mapping[str, Any]], given: Iterable[Mapping[str, Any]] = ()
) -> dict[str, dict[str, Any]]:
    """The open-scene figures against their targets (:data:`SCENE_TARGETS`).

    Parameters
    ----------
    results : iterable of mapping
        The inferred-context scene episodes, each with its ``subcell``
        (:data:`SCENE_SUBCELLS`; episodes without one count in the pooled targets only).
    given : iterable of mapping, optional
        The same scenes with the context given (the object and the teacher's grasp named).

    Returns
    -------
    dict
        Per target ``{value, k, n, count, ci95, target, op, met}``: the success targets over
        their sub-cell's episodes alone (``fallback`` over the fallback sub-cell's, which
        ran on the memory with the decided cell left empty, with ``decided_empty_cell`` and
        ``fallback_used`` beside it, ``{k, n}`` over the same episodes); ``wrong_object``
        (a wrong object touched or moved), ``target_right`` (where known) and
        ``grasp_agreement`` (both grasps known) over every inferred episode;
        ``context_gap`` the inferred minus the given success over the scenes both hold
        (``met`` when within the bound either way), with both rates.  ``met`` is None and
        ``value`` None where no episode counts.  Episodes with an ``error`` are left out.
    """
    rows = [dict(r) for r in results if not r.get("error")]
    giv = [dict(r) for r in given if not r.get("error")]
    out: dict[str, dict[str, Any]] = {}
    for name, sub in _SUCCESS_OF.items():
        sel = [r for r in rows if r.get("subcell") == sub]
        c = _count(sum(bool(r.get("success")) for r in sel), len(sel))
        out[name] = {**c, **_met(name, c["value"])}
    fb = [r for r in rows if r.get("subcell") == "fallback"]
    empty = [
        r
        for r in fb
        if r.get("empty_cell") is not None
        and [r.get("action"), r.get("goal_object"), r.get("decided_grasp")] == list(r["empty_cell"])
    ]
    out["fallback"]["decided_empty_cell"] = {"k": len(empty), "n": len(fb)}
    out["fallback"]["fallback_used"] = {"k": sum(bool(r.get("fallback_used")) for r in fb), "n": len(fb)}
    wrong = _count(sum(r.get("wrong_object") is not None for r in rows), len(rows))
    out["wrong_object"] = {**wrong, **_met("wrong_object", wrong["value"])}
    known = [bool(r["target_right"]) for r in rows if r.get("target_right") is not None]
    right = _count(sum(known), len(known))
    out["target_right"] = {**right, **_met("target_right", right["value"])}
    both = [r for r in rows if r.get("decided_grasp") and r.get("teacher_grasp")]
    agree = _count(sum(r["decided_grasp"] == r["teacher_grasp"] for r in both), len(both))
    out["grasp_agreement"] = {**agree, **_met("grasp_agreement", agree["value"])}
    out["context_gap"] = _context_gap(rows, giv)
    return out
