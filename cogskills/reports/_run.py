"""Replay of a saved executor run: what happened, phase by phase, from its log alone.

A :class:`~cogskills.execution.RunLog` holds every tick's sensed values,
set-points and phase estimates, and the events of the run (memory answers,
phase changes, re-grasps, the outcome).  :func:`run_summary` turns it into
a JSON-able account; :func:`run_markdown` and :func:`run_html` into a
page (Markdown, or HTML that works offline); :func:`plot_run` into one PNG with the executed and filtered phase, the commanded and sensed
motion, the contact wrench and the distance to the target, with the phase
changes and memory answers marked on the time axis; :func:`write_replay`
writes all three for one log.
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import looks_like_output, save_figure, write_text
from ..labels import Phase

if TYPE_CHECKING:
    from ..execution import RunLog

__all__ = [
    "command_split_table",
    "learned_share_table",
    "plot_run",
    "run_html",
    "run_markdown",
    "run_summary",
    "write_replay",
]

_PHASES = tuple(p.value for p in Phase)
#: the command's parts, as :data:`cogskills.execution.PARTS` names them (the reports sit beside
#: the executor and do not import it)
_PARTS = ("model", "coupling", "tracking", "hand_written", "safety")


def _finite_rows(a: NDArray[Any]) -> NDArray[np.bool_]:
    out: NDArray[np.bool_] = np.all(np.isfinite(a), axis=1) if a.ndim == 2 else np.isfinite(a)
    return out


def _moving_mean(x: NDArray[Any], width: int) -> NDArray[Any]:
    """Centred moving mean of each column of ``x (n, k)``, edges padded with the end values."""
    if width <= 1 or len(x) < 2:
        return x
    lo, hi = width // 2, width - 1 - width // 2
    xp = np.concatenate([np.repeat(x[:1], lo, axis=0), x, np.repeat(x[-1:], hi, axis=0)])
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), xp]), axis=0)
    out: NDArray[Any] = (c[width:] - c[:-width]) / width
    return out


def run_summary(log: RunLog) -> dict[str, Any]:
    """Account of one run from its log (JSON-able).

    Returns
    -------
    dict
        ``meta`` and ``outcome`` as logged; ``ticks`` and ``duration_s``;
        ``phases``: per executed phase its seconds, ticks, the fraction
        of its ticks where the filtered phase agreed (NaN when the run was
        not interpreted), the learned share (the model's and the DMP coupling's
        fractions of the command, :meth:`~cogskills.execution.RunLog.learned_share`;
        NaN when it cannot be told), ``command_split`` (part to its fraction of
        the command, :meth:`~cogskills.execution.RunLog.command_split`; empty for a
        log without parts) and the mean pace of the canonical system (phase stopping; NaN
        without a DMP); ``memory``: the answers in order (time, requested
        leaf, answered leaf, fallback); ``events``: how many of each kind;
        ``max_set_point``: the largest commanded vehicle and end-effector
        speed; ``max_force``: the largest sensed contact force, N.
    """
    a = log.arrays()
    n = len(log)
    phase, filt = a["phase"][:, 0], a["phase_filtered"][:, 0]
    # the seconds per phase the executor reports in its outcome: one computation for both
    seconds = log.phase_seconds()
    phases: dict[str, dict[str, Any]] = {}
    shares = log.learned_share()
    splits = log.command_split()
    for i, name in enumerate(_PHASES):
        sel = phase == i
        k = int(sel.sum())
        if not k:
            continue
        known = sel & np.isfinite(filt)
        agree = float(np.mean(filt[known] == i)) if known.any() else math.nan
        phases[name] = {"seconds": seconds[name], "ticks": k, "filtered_agrees": agree}
        phases[name]["learned_share"] = float(shares.get(name, math.nan))
        phases[name]["command_split"] = dict(splits.get(name, {}))
        rate = a["phase_rate"][sel, 0] if "phase_rate" in a else np.zeros(0)
        rate = rate[np.isfinite(rate)]
        phases[name]["phase_rate"] = float(rate.mean()) if rate.size else math.nan
    counts: dict[str, int] = {}
    for e in log.events:
        counts[e["event"]] = counts.get(e["event"], 0) + 1
    memory = [
        {
            "t": e["t"],
            "requested": _labels(e.get("requested")),
            "key": _labels(e.get("key")),
            "kind": e.get("kind"),
            "fallback": bool(e.get("fallback")),
            "trigger": e.get("trigger", "phase"),
            "posterior": e.get("posterior") if isinstance(e.get("posterior"), dict) else {},
        }
        for e in log.events
        if e["event"] == "memory"
    ]

    def _max_norm(name: str, cols: slice) -> float:
        v = a[name][:, cols] if n else np.zeros((0, 1))
        v = v[_finite_rows(v)]
        return float(np.linalg.norm(v, axis=1).max()) if len(v) else math.nan

    return {
        "meta": dict(log.meta),
        "outcome": dict(log.outcome),
        "ticks": n,
        "duration_s": float(sum(seconds.values())),
        "phases": phases,
        "memory": memory,
        "context": dict(log.outcome["context"]) if isinstance(log.outcome.get("context"), dict) else {},
        "events": dict(sorted(counts.items())),
        "max_set_point": {
            "vehicle_m_s": _max_norm("cmd_vehicle", slice(0, 3)),
            "ee_m_s": _max_norm("cmd_ee", slice(0, 3)),
        },
        "max_force": _max_norm("wrench", slice(0, 3)),
    }


def _labels(v: Any) -> list[str] | None:
    """A leaf key as logged (a list of labels), or None for anything else."""
    return [str(x) for x in v] if isinstance(v, list) else None


def _number(v: Any) -> float | None:
    """A probability as logged, or None when it is not a number."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.3g}"
    if isinstance(v, (list, tuple)):
        return "/".join(str(x) for x in v)
    return str(v)


def _md(v: Any) -> str:
    """Text from a log as Markdown that cannot open a tag or break a table cell."""
    return html.escape(str(v), quote=False).replace("|", "\\|")


def _split_lines(summary: dict[str, Any], pct: Any) -> list[str]:
    """The Markdown table of each phase's command split (none when no phase has one)."""
    rows = [(name, p.get("command_split") or {}) for name, p in summary["phases"].items()]
    if not any(split for _, split in rows):
        return []
    out = [
        "",
        "Command split (each part's mean fraction of the command; the learned share is model + coupling):",
        "",
        "| phase | " + " | ".join(k.replace("_", "-") for k in _PARTS) + " |",
        "|---|" + "---:|" * len(_PARTS),
    ]
    for name, split in rows:
        out.append(f"| {_md(name)} | " + " | ".join(pct(split.get(k, math.nan)) for k in _PARTS) + " |")
    return out


def run_markdown(summary: dict[str, Any], title: str = "run") -> str:
    """One Markdown page of a :func:`run_summary`; every value from the log is escaped."""
    out = summary.get("outcome", {})
    meta = summary.get("meta", {})
    lines = [
        f"# {_md(title)}",
        "",
        f"{_md(meta.get('action') or '?')} / {_md(meta.get('object') or '(interpreted)')} / "
        f"{_md(meta.get('grasp') or '(interpreted)')}: "
        f"**{_md(out.get('reason', 'no outcome logged'))}**"
        + (f", success {_md(out['success'])}" if "success" in out else "")
        + f", {summary['ticks']} ticks over {summary['duration_s']:.1f} s.",
        "",
        "| phase | seconds | ticks | filtered phase agrees | learned share | DMP pace |",
        "|---|---:|---:|---:|---:|---:|",
    ]

    def _pct(v: Any) -> str:
        return "-" if v is None or not math.isfinite(v) else f"{100 * v:.1f} %"

    for name, p in summary["phases"].items():
        rate = p.get("phase_rate", math.nan)
        lines.append(
            f"| {_md(name)} | {p['seconds']:.1f} | {p['ticks']} | {_pct(p['filtered_agrees'])} | "
            f"{_pct(p.get('learned_share', math.nan))} | {'-' if not math.isfinite(rate) else f'{rate:.2f}'} |"
        )
    lines += _split_lines(summary, _pct)
    ctx = summary.get("context") or {}
    if ctx:
        gp = ctx.get("grasp_posterior")
        g = ctx.get("grasp")
        p_g = _number(gp.get(g)) if isinstance(gp, dict) and isinstance(g, str) else None
        lines += [
            "",
            f"Context {_md(ctx.get('mode', '?'))}: object {_md(ctx.get('object'))}, grasp {_md(g)}"
            + (f" (p = {_fmt(p_g)})" if p_g is not None else "")
            + f", object at the reach {_md(ctx.get('object_at_reach'))}, regime {_md(ctx.get('regime'))}, "
            f"{_md(ctx.get('reprobes', 0))} re-probes, {_md(ctx.get('looks', 0))} looks.",
        ]
    lines += [
        "",
        "| t (s) | requested | answered | kind | fallback | trigger | p(object) |",
        "|---:|---|---|---|---|---|---:|",
    ]
    for m in summary["memory"]:
        po = (m.get("posterior") or {}).get("object")
        req = m["requested"] or []
        p_obj = _number(po.get(req[1])) if isinstance(po, dict) and len(req) > 1 else None
        lines.append(
            f"| {m['t']:.1f} | {_md(_fmt(m['requested']))} | {_md(_fmt(m['key']))} | {_md(m['kind'])} | "
            f"{'yes' if m['fallback'] else 'no'} | {_md(m.get('trigger', 'phase'))} | "
            f"{'-' if p_obj is None else _fmt(p_obj)} |"
        )
    lines += [
        "",
        "Events: " + ", ".join(f"{_md(k)} x{v}" for k, v in summary["events"].items()) + ".",
        f"Largest set-points: vehicle {_fmt(summary['max_set_point']['vehicle_m_s'])} m/s, "
        f"end effector {_fmt(summary['max_set_point']['ee_m_s'])} m/s; "
        f"largest contact force {_fmt(summary['max_force'])} N.",
        "",
    ]
    return "\n".join(lines)


def _finite(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def run_html(
    summary: dict[str, Any],
    title: str = "run",
    *,
    png: str | None = None,
    markdown: str | None = None,
    back: str | None = None,
) -> str:
    """One HTML page of a :func:`run_summary` (jinja2, autoescaped, its stylesheet inlined).

    The page holds what :func:`run_markdown` holds and shows the replay
    figure; it loads nothing but the files it is given the names of.

    Parameters
    ----------
    summary : dict
        A :func:`run_summary`.
    title : str, default="run"
    png : str, optional
        The replay figure's address relative to the page (shown when given).
    markdown : str, optional
        The Markdown page's address relative to the page (linked when given).
    back : str, optional
        Address of the page that lists the replays (linked when given).

    Returns
    -------
    str
        The page.
    """
    from ._html import page_stylesheet, template_env

    def pct(v: Any) -> str:
        f = _finite(v)
        return "-" if f is None else f"{100 * f:.1f} %"

    def num(v: Any, fmt: str) -> str:
        f = _finite(v)
        return "-" if f is None else fmt % f

    memory = []
    for m in summary["memory"]:
        po = (m.get("posterior") or {}).get("object") or {}
        req = m["requested"] or []
        memory.append(
            {
                "t": float(m["t"]),
                "requested": _fmt(m["requested"]),
                "key": _fmt(m["key"]),
                "kind": m["kind"],
                "fallback": bool(m["fallback"]),
                "trigger": m.get("trigger", "phase"),
                "p_object": po.get(req[1]) if len(req) > 1 else None,
            }
        )
    ctx = summary.get("context") or {}
    gp = ctx.get("grasp_posterior") or {}
    return (
        template_env()
        .get_template("run.html.j2")
        .render(
            s=summary,
            title=title,
            meta=summary.get("meta", {}),
            outcome=summary.get("outcome", {}),
            ctx=ctx,
            grasp_p=_finite(gp[ctx["grasp"]]) if ctx.get("grasp") in gp else None,
            memory=memory,
            pct=pct,
            num=num,
            png=png,
            markdown=markdown,
            back=back,
            css=page_stylesheet(),
        )
    )


def write_replay(
    log: RunLog,
    out: str | os.PathLike[str],
    name: str,
    *,
    title: str | None = None,
    back: str | None = None,
    overwrite: bool = False,
) -> dict[str, Path]:
    """Write ``NAME.md``, ``NAME.png`` and ``NAME.html`` (which shows the PNG and links the Markdown) into ``out``.

    Parameters
    ----------
    log : RunLog
    out : path
        Folder (created).
    name : str
        File stem of the three files.
    title : str, optional
        Title of the figure (default ``name``); the pages are titled ``name``.
    back : str, optional
        Address, relative to ``out``, of a page the HTML page links back to.
    overwrite : bool, default False
        Replace the three files where they exist already (only files of their kind;
        each is written beside its place and renamed into it, never through a link).

    Returns
    -------
    dict of str to Path
        ``{"md": ..., "png": ..., "html": ...}``.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    s = run_summary(log)
    md, png, page = folder / f"{name}.md", folder / f"{name}.png", folder / f"{name}.html"
    write_text(md, run_markdown(s, title=name), overwrite=overwrite, is_ours=looks_like_output)
    plot_run(log, png, title=title or name)
    write_text(
        page,
        run_html(s, title=name, png=png.name, markdown=md.name, back=back),
        overwrite=overwrite,
        is_ours=looks_like_output,
    )
    return {"md": md, "png": png, "html": page}


def plot_run(log: RunLog, path: str | os.PathLike[str], title: str | None = None) -> Path:
    """Write the run's replay figure (PNG) to ``path``; returns the path.

    Five panels over time: executed and filtered phase; the filtered phase
    posterior; vehicle and end-effector speed, commanded against sensed (finite
    differences of the logged poses, 1 s mean); contact force and torque;
    distance to the target.  Dashed lines mark the phase changes, dots the memory answers
    (red when the memory fell back to a neighbouring leaf).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = log.arrays()
    n = len(log)
    t = a["t"][:, 0]
    fig, axes = plt.subplots(
        5, 1, figsize=(8, 10), sharex=True, gridspec_kw={"height_ratios": [1.0, 0.6, 1.0, 1.0, 0.8]}
    )
    ax = axes[0]
    ax.step(t, a["phase"][:, 0], where="post", color="k", lw=1.5, label="executed")
    ax.plot(t, a["phase_filtered"][:, 0], ".", ms=2, color="tab:blue", label="filtered (MAP)")
    ax.set_yticks(range(3))
    ax.set_yticklabels(_PHASES, fontsize=7)
    ax.set_ylim(-0.6, 2.4)
    ax.legend(fontsize=6, ncol=2, loc="upper left")
    ax.set_title(title or "run replay", fontsize=10)

    ax = axes[1]
    post = np.nan_to_num(a["phase_posterior"], nan=0.0)
    if n:
        ax.stackplot(t, post.T, labels=[f"P({p})" for p in _PHASES], alpha=0.8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("posterior", fontsize=8)
    ax.legend(fontsize=6, ncol=3, loc="lower left")

    ax = axes[2]
    if n > 1:
        dt = np.diff(t)
        dt[dt <= 0] = np.nan
        # the sensed poses are noisy (navigation, visual target): positions are averaged over
        # 1 s before they are differentiated (a mean of noisy speeds would be biased upwards)
        width = max(1, int(round(1.0 / float(np.nanmedian(dt)))))
        for name, cmd, label in (("vehicle_pose", "cmd_vehicle", "vehicle"), ("ee_pose", "cmd_ee", "end effector")):
            v = np.linalg.norm(np.diff(_moving_mean(a[name][:, :3], width), axis=0), axis=1) / dt
            ax.plot(t[1:], v, lw=0.8, label=f"{label} sensed (1 s mean)")
            ax.plot(t, np.linalg.norm(a[cmd][:, :3], axis=1), lw=0.8, ls="--", label=f"{label} commanded")
    ax.set_ylabel("speed (m/s)", fontsize=8)
    ax.legend(fontsize=6, ncol=2)

    ax = axes[3]
    ax.plot(t, np.linalg.norm(a["wrench"][:, :3], axis=1), lw=0.8, label="force (N)")
    ax.plot(t, np.linalg.norm(a["wrench"][:, 3:], axis=1), lw=0.8, label="torque (N m)")
    ax.set_ylabel("F/T", fontsize=8)
    ax.legend(fontsize=6)

    ax = axes[4]
    ax.plot(t, a["distance"][:, 0], lw=0.8, color="tab:purple")
    ax.set_ylabel("distance (m)", fontsize=8)
    ax.set_xlabel("time (s)", fontsize=8)

    for e in log.events:
        if e["event"] == "phase":
            for axx in axes:
                axx.axvline(e["t"], color="0.5", ls=":", lw=0.8)
        elif e["event"] == "memory":
            axes[0].plot([e["t"]], [-0.45], "o", ms=4, color="tab:red" if e.get("fallback") else "tab:green")
    for axx in axes:
        axx.tick_params(labelsize=7)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=90)
    plt.close(fig)
    return out


def learned_share_table(results: Any) -> dict[str, dict[str, float]]:
    """Mean learned share per task and phase over episode results (task to phase to mean).

    Parameters
    ----------
    results : sequence of mapping
        Episode results with ``task`` and ``learned_share`` (phase to the episode's
        mean, as :meth:`~cogskills.execution.RunLog.learned_share` gives); episodes
        that ended in an error or carry no share are left out.

    Returns
    -------
    dict of str to dict of str to float
    """
    acc: dict[str, dict[str, list[float]]] = {}
    for r in results:
        if r.get("error") or not r.get("learned_share"):
            continue
        for phase, v in r["learned_share"].items():
            if v is not None and math.isfinite(float(v)):
                acc.setdefault(str(r["task"]), {}).setdefault(str(phase), []).append(float(v))
    return {
        task: {p: float(np.mean(v)) for p, v in sorted(ph.items(), key=lambda kv: _PHASES.index(kv[0]))}
        for task, ph in acc.items()
    }


def command_split_table(results: Any) -> dict[str, dict[str, dict[str, float]]]:
    """Mean command split per task and phase over episode results (task to phase to part to mean).

    Parameters
    ----------
    results : sequence of mapping
        Episode results with ``task`` and ``command_split`` (phase to part to the episode's
        fraction, as :meth:`~cogskills.execution.RunLog.command_split` gives); episodes that
        ended in an error or carry no split are left out, and so is a phase whose fractions
        are not finite (every tick at rest).

    Returns
    -------
    dict of str to dict of str to dict of str to float
        The five parts of each phase (their means add up to 1), phases in chain order.
    """
    acc: dict[str, dict[str, list[list[float]]]] = {}
    for r in results:
        if r.get("error") or not r.get("command_split"):
            continue
        for phase, split in r["command_split"].items():
            row = [float(split.get(k, math.nan)) for k in _PARTS]
            if all(math.isfinite(v) for v in row):
                acc.setdefault(str(r["task"]), {}).setdefault(str(phase), []).append(row)
    return {
        task: {
            p: dict(zip(_PARTS, (float(v) for v in np.mean(rows, axis=0))))
            for p, rows in sorted(ph.items(), key=lambda kv: _PHASES.index(kv[0]))
        }
        for task, ph in acc.items()
    }
