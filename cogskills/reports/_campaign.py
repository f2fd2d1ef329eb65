"""Tables and figures of autonomous campaigns (Carrera et al. Table I, Figs. 4-5; Santos et al. §V).

Every function takes episode results as plain dicts (the JSON an episode
returns: ``task``, ``success``, ``error`` when the episode failed for a reason
that is not the robot's, and the labels of its cell), so they work on results
read back from ``episodes.json`` as well as on fresh ones.  Episodes with an
``error`` are left out of every success rate and counted by :func:`count_errors`.

:func:`valve_table` and :func:`pick_table` give the fractions alone;
:func:`valve_counts` and :func:`pick_counts` give the same cells as
:func:`success_rate` entries (successes, trials, the fraction and its 95 %
Wilson interval, computed by SciPy), which is what a page quoting a rate
shows beside it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import save_figure
from ..labels import REGIMES

__all__ = [
    "CONFIDENCE",
    "context_table",
    "count_errors",
    "pick_counts",
    "pick_table",
    "plot_success_bars",
    "plot_trajectories",
    "rate_text",
    "success_rate",
    "valve_counts",
    "valve_table",
    "wilson_interval",
]

#: confidence level of every interval :func:`success_rate` reports
CONFIDENCE = 0.95


def _ran(results: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in results if not r.get("error")]


def count_errors(results: Sequence[Mapping[str, Any]]) -> int:
    """Number of episodes that ended in an error (not the robot's failure)."""
    return sum(1 for r in results if r.get("error"))


def valve_table(results: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Success fraction per strategy and current level: ``{strategy: {level: fraction}}``.

    Levels follow :data:`cogskills.labels.REGIMES`; a level with no episode
    that ran (all errors, or none asked) is absent.
    """
    ran = _ran(results)
    out: dict[str, dict[str, float]] = {}
    for s in sorted({r["strategy"] for r in results}):
        out[s] = {}
        for lv in REGIMES.values:
            sel = [bool(r["success"]) for r in ran if r["strategy"] == s and r["level"] == lv]
            if sel:
                out[s][lv] = float(np.mean(sel))
    return out


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, by :func:`scipy.stats.binomtest`.

    Parameters
    ----------
    successes : int
        Successes, ``0 <= successes <= trials``.
    trials : int
        Trials, at least 1.
    confidence : float, default=0.95
        Confidence level, in (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound, both in [0, 1].

    Examples
    --------
    >>> lo, hi = wilson_interval(5, 6)
    >>> round(lo, 4), round(hi, 4)
    (0.4365, 0.9699)
    """
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def success_rate(flags: Sequence[bool], confidence: float = CONFIDENCE) -> dict[str, Any] | None:
    """Successes, trials, fraction and Wilson interval of a list of outcomes (``None`` when empty).

    Returns
    -------
    dict or None
        ``{"successes": k, "trials": n, "rate": k / n, "ci95": [low, high]}``
        (JSON-able; ``ci95`` is at ``confidence``, 95 % by default).

    Examples
    --------
    >>> success_rate([True, True, False, True, True, True])["successes"]
    5
    >>> success_rate([]) is None
    True
    """
    n = len(flags)
    if not n:
        return None
    k = int(sum(bool(f) for f in flags))
    lo, hi = wilson_interval(k, n, confidence)
    return {"successes": k, "trials": n, "rate": k / n, "ci95": [lo, hi]}


def rate_text(entry: Mapping[str, Any] | float | None, digits: int = 1, interval: bool = True) -> str:
    """A rate as a page shows it: ``"83.3 % (5 / 6; 95 % CI 43.6-97.0 %)"``.

    Parameters
    ----------
    entry : mapping, float or None
        A :func:`success_rate` entry; a bare fraction (results written
        without counts) shows alone; ``None`` is ``"-"``.
    digits : int, default=1
        Decimals of the percentages.
    interval : bool, default=True
        Append the interval when the entry has one.

    Examples
    --------
    >>> rate_text(success_rate([True] * 5 + [False]))
    '83.3 % (5 / 6; 95 % CI 43.6-97.0 %)'
    >>> rate_text(0.5, digits=0), rate_text(None)
    ('50 %', '-')
    """
    if entry is None:
        return "-"
    if not isinstance(entry, Mapping):
        return f"{100 * float(entry):.{digits}f} %"
    text = f"{100 * float(entry['rate']):.{digits}f} % ({entry['successes']} / {entry['trials']}"
    ci = entry.get("ci95")
    if interval and ci is not None:
        text += f"; 95 % CI {100 * ci[0]:.{digits}f}-{100 * ci[1]:.{digits}f} %"
    return text + ")"


def valve_counts(results: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """:func:`valve_table` with counts: ``{strategy: {level: success_rate entry}}``."""
    ran = _ran(results)
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for s in sorted({r["strategy"] for r in results}):
        out[s] = {}
        for lv in REGIMES.values:
            entry = success_rate([bool(r["success"]) for r in ran if r["strategy"] == s and r["level"] == lv])
            if entry is not None:
                out[s][lv] = entry
    return out


def pick_counts(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """:func:`pick_table` with counts: every fraction as a :func:`success_rate` entry (or ``None``)."""
    ran = _ran(results)
    cells: dict[str, list[bool]] = {}
    for r in ran:
        cells.setdefault(f"{r['action']}/{r['object']}/{r['grasp']}", []).append(bool(r["success"]))
    return {
        "cells": {k: success_rate(v) for k, v in sorted(cells.items())},
        "demonstrated": success_rate([bool(r["success"]) for r in ran if not r.get("fallback_cell")]),
        "fallback": success_rate([bool(r["success"]) for r in ran if r.get("fallback_cell")]),
    }


def pick_table(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success per cell ``"action/object/grasp"`` plus the demonstrated and fallback totals.

    A total with no episode that ran is ``None`` (JSON ``null``), never NaN.
    """
    ran = _ran(results)
    cells: dict[str, list[bool]] = {}
    for r in ran:
        cells.setdefault(f"{r['action']}/{r['object']}/{r['grasp']}", []).append(bool(r["success"]))
    demo = [bool(r["success"]) for r in ran if not r.get("fallback_cell")]
    fb = [bool(r["success"]) for r in ran if r.get("fallback_cell")]
    return {
        "cells": {k: float(np.mean(v)) for k, v in sorted(cells.items())},
        "demonstrated": float(np.mean(demo)) if demo else None,
        "fallback": float(np.mean(fb)) if fb else None,
    }


def _rate(sel: Sequence[bool]) -> float | None:
    return float(np.mean(sel)) if sel else None


def context_table(pick: Sequence[Mapping[str, Any]], valve: Sequence[Mapping[str, Any]] = ()) -> dict[str, Any]:
    """How the inferred context did against the given one, over the same worlds.

    Parameters
    ----------
    pick, valve : sequence of dict
        Episode results; each spec's ``context`` is ``"inferred"`` (the default when
        absent) or ``"given"``; pick episodes flagged ``swapped`` are the swapped-object
        cell and stay out of ``pick_context``.

    Returns
    -------
    dict
        ``pick_context``: ``{"inferred": f, "given": f}``, success over all pick cells;
        ``valve_context``: ``{mode: {level: f}}`` (p-DMP strategy);
        ``object_at_reach``: fraction of inferred-context pick episodes (swapped cells
        included) whose object at the start of the reach is the world's;
        ``swapped_object``: ``{mode: f}`` success in the swapped-object cell;
        ``grasp_decisions``: inferred object -> decided grasp -> count;
        ``reprobes_per_episode``: mean re-probes of an inferred-context episode (pick
        and valve).  A rate with no episode is ``None``.
    """
    p_ran, v_ran = _ran(pick), _ran(valve)

    def mode(r: Mapping[str, Any]) -> str:
        return str(r.get("context", "inferred"))

    plain = [r for r in p_ran if not r.get("swapped")]
    swapped = [r for r in p_ran if r.get("swapped")]
    pick_ctx = {m: _rate([bool(r["success"]) for r in plain if mode(r) == m]) for m in ("inferred", "given")}
    swap_ctx = {m: _rate([bool(r["success"]) for r in swapped if mode(r) == m]) for m in ("inferred", "given")}
    valve_ctx: dict[str, dict[str, float]] = {}
    for m in ("inferred", "given"):
        row = {}
        for lv in REGIMES.values:
            sel = [
                bool(r["success"])
                for r in v_ran
                if mode(r) == m and r.get("level") == lv and r.get("strategy", "pdmp") == "pdmp"
            ]
            if sel:
                row[lv] = float(np.mean(sel))
        valve_ctx[m] = row
    inferred_pick = [r for r in p_ran if mode(r) == "inferred"]
    at_reach = [bool(r["object_right_at_reach"]) for r in inferred_pick if r.get("object_right_at_reach") is not None]
    # an episode that never reached the reach did not have its object right there
    at_reach += [False for r in inferred_pick if r.get("object_right_at_reach") is None]
    decisions: dict[str, dict[str, int]] = {}
    for r in inferred_pick:
        c = r.get("inferred") or {}
        if c.get("object") and c.get("grasp"):
            row2 = decisions.setdefault(str(c["object"]), {})
            row2[str(c["grasp"])] = row2.get(str(c["grasp"]), 0) + 1
    reprobes = [int(r.get("reprobes", 0)) for r in [*inferred_pick, *v_ran] if mode(r) == "inferred"]
    return {
        "pick_context": pick_ctx,
        "valve_context": valve_ctx,
        "object_at_reach": _rate(at_reach),
        "swapped_object": swap_ctx,
        "grasp_decisions": {k: dict(sorted(v.items())) for k, v in sorted(decisions.items())},
        "reprobes_per_episode": float(np.mean(reprobes)) if reprobes else None,
    }


def _envelope(
    demos: Sequence[Any], col: int, grid: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    a = np.array([np.interp(grid, d.t - d.t[0], d.x[:, col]) for d in demos])
    return a.mean(0), a.min(0), a.max(0)


def plot_trajectories(
    demos: Sequence[Any],
    runs: Sequence[Mapping[str, Any]],
    path: str | os.PathLike[str],
    *,
    key: str,
    dt: float,
    title: str,
    columns: Sequence[int] | None = None,
    names: Sequence[str] | None = None,
) -> Path:
    """Demonstration mean and envelope per DoF with autonomous trajectories over them.

    The layout of Carrera et al.'s Figs. 4-5: one panel per DoF, the
    demonstrations' mean and min-max envelope in grey, each run's trace
    (``run[key]``, shape (n, D), sampled every ``dt`` seconds) in green for a
    success and red for a failure.

    Returns
    -------
    Path
        The PNG written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = list(range(demos[0].n_dofs)) if columns is None else list(columns)
    labels = list(names or [demos[0].dof_names[c] for c in cols])
    grid = np.linspace(0.0, max(d.duration for d in demos), 200)
    n = len(cols)
    ncol = 4 if n > 4 else n
    nrow = int(math.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False)
    for k, c in enumerate(cols):
        ax = axes[k // ncol][k % ncol]
        m, lo, hi = _envelope(demos, c, grid)
        ax.fill_between(grid, lo, hi, color="0.8", label="demos (envelope)")
        ax.plot(grid, m, color="k", lw=1.5, label="demo mean")
        for r in runs:
            traj = np.asarray(r.get(key) or [], float)
            if traj.ndim != 2 or traj.shape[0] < 2 or k >= traj.shape[1]:
                continue
            ax.plot(
                np.arange(traj.shape[0]) * dt,
                traj[:, k],
                lw=0.8,
                alpha=0.7,
                color="tab:green" if r.get("success") else "tab:red",
            )
        ax.set_title(labels[k], fontsize=9)
        ax.tick_params(labelsize=7)
    for k in range(n, nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    axes[0][0].legend(fontsize=6, loc="best")
    fig.suptitle(title + " (green: success, red: failure)", fontsize=10)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=90)
    plt.close(fig)
    return out


def plot_success_bars(groups: Mapping[str, Mapping[str, float]], path: str | os.PathLike[str], title: str) -> Path:
    """Grouped success bars, ``{series: {category: fraction}}``; current levels in their order.

    Returns
    -------
    Path
        The PNG written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = REGIMES.values
    cats = sorted(
        {c for g in groups.values() for c in g}, key=lambda c: (levels.index(c) if c in levels else len(levels), c)
    )
    fig, ax = plt.subplots(figsize=(max(4.0, 0.9 * len(cats) * max(1, len(groups))), 3.2))
    w = 0.8 / max(1, len(groups))
    for i, (s, g) in enumerate(groups.items()):
        ax.bar(np.arange(len(cats)) + i * w, [100 * g.get(c, np.nan) for c in cats], width=w, label=s)
    ax.set_xticks(np.arange(len(cats)) + w * (len(groups) - 1) / 2)
    tilt = len(cats) > 4
    ax.set_xticklabels(cats, rotation=30 if tilt else 0, ha="right" if tilt else "center", fontsize=8)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=90)
    plt.close(fig)
    return out
