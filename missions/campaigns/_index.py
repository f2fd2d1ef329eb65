"""The report folder's front pages: ``index.md`` and ``index.html`` (jinja2, autoescaped).

Every rate is shown with its counts and, for episode success rates, its 95 %
Wilson interval (``autonomy.json``'s ``counts``, computed by SciPy); the page
says where the results came from (``provenance``: commit or version, date,
seeds, package versions) and shows the LASA models when the main job fitted
them.  Every value that comes from data (labels, file names, reasons,
titles) is escaped: HTML by jinja2's autoescaping, Markdown by
:func:`md_text`.  The page works offline: its stylesheet sits beside it and
it loads nothing else.
"""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jinja2

from cogskills._atomic import looks_like_output, write_text
from cogskills.reports import page_stylesheet, rate_text

from ._specs import VALVE_LEVELS
from ._state import _engine_name

__all__ = ["md_text", "write_index"]

_STRATEGY_LABEL = {"pdmp": "p-DMP (calm + high demos)", "single": "single strategy (calm demos)"}
_HEADLINE = (
    "The headline precision (action, object and grasp per frame, the phase filtered; targets 97, 99, 97 and 95 %)"
)


def md_text(value: Any) -> str:
    """``value`` as Markdown text that cannot open a tag or break a table cell."""
    return html.escape(str(value), quote=False).replace("|", "\\|")


def _pct(v: float | None, digits: int = 1) -> str:
    return "-" if v is None else f"{100 * v:.{digits}f} %"


def _counted(s: Mapping[str, Any], key: str) -> Any:
    """``s["counts"][key]`` (rates with counts) when the summary has it, else the bare fractions ``s[key]``."""
    return (s.get("counts") or {}).get(key, s.get(key))


def _valve_rows(s: Mapping[str, Any]) -> list[tuple[str, list[Any]]]:
    valve = _counted(s, "valve") or {}
    return [(_STRATEGY_LABEL.get(k, k), [row.get(lv) for lv in VALVE_LEVELS]) for k, row in valve.items()]


def _precision_rows(s: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
    pf, fl = _counted(s, "precision_per_frame") or {}, _counted(s, "precision_filtered") or {}
    return [(k, pf.get(k), fl.get(k)) for k in sorted(set(pf) | set(fl))]


def _frames(entry: Any, digits: int = 2) -> str:
    """A frame precision: ``"97.12 % (4812 / 4955 frames, 6 streams)"`` (a bare fraction alone)."""
    if not isinstance(entry, Mapping):
        return _pct(entry, digits)
    return (
        f"{100 * entry['rate']:.{digits}f} % ({entry['successes']} / {entry['trials']} frames"
        + (f", {entry['streams']} streams" if "streams" in entry else "")
        + ")"
    )


def _origin(p: Mapping[str, Any]) -> str:
    """One line: the code (commit or version), the date, the seeds, the worlds' physics engine."""
    if not p:
        return "provenance not recorded"
    code = (
        f"commit {str(p['commit'])[:12]}" + (" with uncommitted changes" if p.get("dirty") else "")
        if p.get("commit")
        else f"cogskills {p.get('version', '?')} (installed)"
    )
    seeds = p.get("seeds") or {}
    base = f"seed {seeds['base']}" if "base" in seeds else "seeds not recorded"
    engine = f", worlds on {_engine_name(p['engine'])}" if p.get("engine") else ""
    return f"{code}, {_date(p.get('date'))}, {base}{engine}"


def _date(iso: Any) -> str:
    """``2026-01-02T03:04:05+00:00`` as ``2026-01-02 03:04:05 UTC`` (other text as it is)."""
    if not isinstance(iso, str) or not iso:
        return "date not recorded"
    return iso.replace("T", " ").replace("+00:00", " UTC")


def _seed_text(v: Any) -> str:
    if isinstance(v, list) and len(v) > 3 and v == list(range(int(v[0]), int(v[0]) + len(v))):
        return f"{v[0]}-{v[-1]} ({len(v)} seeds)"
    if isinstance(v, list):
        return ", ".join(str(x) for x in v)
    return str(v)


def _env() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("missions.campaigns", "templates"),
        autoescape=jinja2.select_autoescape(("html", "j2")),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _lasa_lines(lasa: Mapping[str, Any] | None) -> list[str]:
    """The LASA job's section of ``index.md`` (none when its stages did not run)."""
    e = md_text
    lines: list[str] = []
    if lasa:
        lines += [
            "",
            f"## LASA {e(lasa['shape'])} (GMR and DMP, {lasa['n_demos']} demonstrations)",
            "",
            "| model | median error | mean error | median final-point error |",
            "|---|---:|---:|---:|",
        ]
        for name, m in lasa["models"].items():
            lines.append(
                f"| {e(name.upper())} | {m['median_rmse']:.3g} | {m['mean_rmse']:.3g} | {m['median_final']:.3g} |"
            )
        lines += ["", e(lasa.get("definition", ""))]
        if lasa.get("figure"):
            lines += ["", f"![LASA {e(lasa['shape'])}]({e(lasa['figure'])})"]
    return lines


def _replay_lines(replays: Sequence[Mapping[str, Any]] | None) -> list[str]:
    """The replayed runs' section of ``index.md`` (none without replays)."""
    e = md_text
    lines: list[str] = []
    if replays:
        lines += [
            "",
            "## Run replays",
            "",
            "Every episode's log is in `logs/` (`cogskills report run logs/ --out DIR` replays them all); "
            "a few of them:",
            "",
        ]
        for rp in replays:
            page = rp.get("html") or rp["md"]
            lines += [
                f"- {e(rp['title'])} ({e(rp['reason'])}): [{e(page)}]({e(page)}) ([Markdown]({e(rp['md'])}))",
                "",
                f"![{e(rp['title'])}]({e(rp['png'])})",
            ]
    return lines


def _scene_view(s: Mapping[str, Any]) -> dict[str, Any] | None:
    """What the page shows of the open scenes (None when they did not run): the rates with
    counts, the decisions and the tracks' confusion as row lists, the runs' pictures."""
    sc, m = s.get("scene"), s.get("scene_metrics")
    if not sc or not m:
        return None
    c = sc["counts"]
    kinds_t = sorted(m["confusion"])
    kinds_p = sorted({p for row in m["confusion"].values() for p in row})
    grasps_t = sorted(m["decisions"])
    grasps_d = sorted({d for row in m["decisions"].values() for d in row})
    demos = sc.get("demonstrations") or {}
    return {
        "n": m["n"],
        "errors": m["errors"],
        "success": c["success"],
        "by_cell": list(c["by_cell"].items()),
        "by_objects": [(f"{k} object{'s' if k != '1' else ''}", v) for k, v in c["by_objects"].items()],
        "flags": [
            ("acted track is the goal at the reach (target_right)", c["target_right"]),
            ("a wrong object touched or moved (wrong_object)", c["wrong_object"]),
            ("decided grasp = the teacher's (grasp agreement)", c["grasp_agreement"]),
            ("another cell's leaf run by the arm (fallback_used)", c["fallback_used"]),
        ],
        "decisions": (grasps_d, [(t, [m["decisions"][t].get(d, 0) for d in grasps_d]) for t in grasps_t]),
        "confusion": (kinds_p, [(t, [m["confusion"][t].get(k, 0) for k in kinds_p]) for t in kinds_t]),
        "demos": ", ".join(
            f"{a} {d['taught']} taught of {d['scenes']} scenes ({d['successful']} successful)" for a, d in demos.items()
        ),
        "seeds": [(k.replace("_", " "), _seed_text(v)) for k, v in sc["seeds"].items()],
        "runs": sc.get("runs") or [],
    }


def _outcome_text(row: Mapping[str, Any]) -> str:
    """An Engines row's outcome: ``"success (completed)"``, ``"failure (...)"`` or why it did not run."""
    if not row.get("ran"):
        return f"not run: {row.get('note', '')}"
    if row.get("error"):
        return f"error: {row['error']}"
    return f"{'success' if row.get('success') else 'failure'} ({row.get('reason')})"


def _same_world(row: Mapping[str, Any]) -> str:
    """An Engines row's same world on the engine the skills were learned in: ``"success on PyBullet"``."""
    v = row.get("own_success")
    return "-" if v is None else f"{'success' if v else 'failure'} on {_engine_name(row.get('learned_in'))}"


def _engines_title(engines: Sequence[Mapping[str, Any]] | None) -> str:
    """The Engines section's subtitle: which way the skills went."""
    if not engines:
        return "transfer: skills executed on another physics engine"
    first = engines[0]
    return f"transfer: skills learned in {_engine_name(first.get('learned_in'))} executed on {_engine_name(first.get('engine'))}"


def _scene_lines(view: Mapping[str, Any] | None, engines: Sequence[Mapping[str, Any]] | None) -> list[str]:
    """The open scenes' and the engines' sections of ``index.md``."""
    e = md_text
    lines: list[str] = ["", "## Open scenes", ""]
    if view is None:
        lines.append("Not run at this scale.")
    else:
        lines += [
            f"{view['n']} open scenes, the context inferred ({view['errors']} ended in an error); "
            f"memory: {e(view['demos'])}. Seeds (development): "
            + "; ".join(f"{e(k)} {e(v)}" for k, v in view["seeds"])
            + ".",
            "",
            "| action/object | success |",
            "|---|---:|",
        ]
        lines += [f"| {e(k)} | {rate_text(v)} |" for k, v in view["by_cell"]]
        lines += [f"| **all** | **{rate_text(view['success'])}** |", "", "| objects | success |", "|---|---:|"]
        lines += [f"| {e(k)} | {rate_text(v)} |" for k, v in view["by_objects"]]
        lines += ["", "| figure | rate |", "|---|---:|"] + [f"| {e(k)} | {rate_text(v)} |" for k, v in view["flags"]]
        for title, (cols, rows) in (
            ("teacher's grasp \\ decided", view["decisions"]),
            ("true kind \\ predicted", view["confusion"]),
        ):
            lines += ["", f"| {title} | " + " | ".join(e(c) for c in cols) + " |", "|---|" + "---:|" * len(cols)]
            lines += [f"| {e(t)} | " + " | ".join(str(v) for v in vals) + " |" for t, vals in rows]
        lines.append("")
        for rp in view["runs"]:
            lines += [
                "",
                f"- {e(rp['title'])} ({e(rp['reason'])}): [{e(rp['html'])}]({e(rp['html'])})",
                "",
                f"![{e(rp['title'])}]({e(rp['png'])})",
            ]
    lines += ["", "## Engines", ""]
    if not engines:
        lines.append("Not run at this scale.")
    else:
        lines += [_engines_title(engines) + ".", ""]
        lines += ["| engine | episode | outcome | same world, engine learned in |", "|---|---|---|---|"]
        lines += [f"| {e(r['engine'])} | {e(r['what'])} | {e(_outcome_text(r))} | {_same_world(r)} |" for r in engines]
    return lines


def _markdown(s: Mapping[str, Any], plots: Sequence[Path], confusion: Sequence[Mapping[str, Any]]) -> str:
    e = md_text
    lines = [
        "# cogskills autonomy run",
        "",
        f"{s['demonstrations']['registered']} demonstrations registered, "
        f"{s['training']['models']} models trained, {s['episodes']} autonomous episodes "
        f"({s['episodes_per_minute']:.1f} per minute)"
        + (f", **{s['errors']} ended in an error**" if s.get("errors") else "")
        + ".",
        "",
        f"Results of {e(_origin(s.get('provenance') or {}))}. Rates: successes / trials and the "
        "95 % Wilson interval (SciPy).",
        "",
        "## Valve turning (success per current level, Carrera et al. Table I)",
        "",
        "| strategy | " + " | ".join(VALVE_LEVELS) + " |",
        "|---|" + "---:|" * len(VALVE_LEVELS),
    ]
    for label, cells in _valve_rows(s):
        lines.append(f"| {e(label)} | " + " | ".join(rate_text(c) for c in cells) + " |")
    pt = _counted(s, "pick")
    lines += ["", "## Pick and push (success per cell)", "", "| cell | success |", "|---|---:|"]
    lines += [f"| {e(cell)} | {rate_text(v, 0)} |" for cell, v in pt["cells"].items()]
    lines += [
        f"| **demonstrated cells** | **{rate_text(pt['demonstrated'])}** |",
        f"| **fallback cells** | **{rate_text(pt['fallback'])}** |",
        "",
        "## Interpretation precision (held-out streams)",
        "",
        "| variable | per frame | filtered |",
        "|---|---:|---:|",
    ]
    for k, pf, fl in _precision_rows(s):
        lines.append(f"| {e(k)} | {_frames(pf)} | {_frames(fl)} |")
    lines += [
        "",
        "Frames of one stream are not independent trials: precisions carry their counts, no interval.",
        "",
        f"{_HEADLINE}: " + ", ".join(f"{e(k)} {_pct(v, 2)}" for k, v in s["precision"].items()) + ".",
        "",
        "## Plots",
        "",
    ] + [f"![{e(p.stem)}]({e(p.name)})" for p in plots]
    lines += _scene_lines(_scene_view(s), s.get("engines"))
    lines += _lasa_lines(s.get("lasa"))
    lines += _replay_lines(s.get("replays"))
    lines += ["", "## Outcomes", ""] + [f"- {e(k)}: {v}" for k, v in s["abort_reasons"].items()]
    lines += ["", "## Confusion reports", ""]
    for c in confusion:
        lines += [f"### {e(c['title'])}", "", c["report"].to_markdown()]
    prov = s.get("provenance") or {}
    if prov:
        lines += ["", "## Where these results came from", ""]
        lines += [f"- {e(k)}: {e(v)}" for k, v in _provenance_items(prov)]
    lines += ["", "Files: `autonomy.json`, `episodes.json`, `confusion_*.json`.", ""]
    return "\n".join(lines)


def _provenance_items(p: Mapping[str, Any]) -> list[tuple[str, str]]:
    code = (
        f"{p['commit']}" + (" (with uncommitted changes)" if p.get("dirty") else "")
        if p.get("commit")
        else "not a checkout"
    )
    items = [
        ("commit", code),
        ("cogskills", str(p.get("version", "?"))),
        ("date", _date(p.get("date"))),
        ("python", f"{p.get('python', '?')} on {p.get('platform', '?')}"),
    ]
    items += [(f"seeds: {k.replace('_', ' ')}", _seed_text(v)) for k, v in (p.get("seeds") or {}).items()]
    versions = p.get("versions") or {}
    items.append(("versions", ", ".join(f"{k} {v}" for k, v in versions.items())))
    return items


def write_index(
    out: str | os.PathLike[str],
    summary: Mapping[str, Any],
    plots: Sequence[Path],
    confusion: Sequence[Mapping[str, Any]],
) -> tuple[Path, Path]:
    """Write ``index.md``, ``index.html`` and ``style.css`` into ``out``.

    Parameters
    ----------
    out : path
        The report folder (the figures and replays are already in it).
    summary : mapping
        The loop's summary (``autonomy.json``).
    plots : sequence of Path
        Figures in ``out``, shown in a grid.
    confusion : sequence of mapping
        ``{"title": str, "report": ConfusionReport}`` per network.

    Returns
    -------
    (Path, Path)
        ``index.md`` and ``index.html``.
    """
    outp = Path(out)
    md = outp / "index.md"
    write_text(md, _markdown(summary, plots, confusion), overwrite=True, is_ours=looks_like_output)
    env = _env()
    prov = summary.get("provenance") or {}
    page = env.get_template("index.html.j2").render(
        s=summary,
        levels=VALVE_LEVELS,
        valve_rows=_valve_rows(summary),
        pick=_counted(summary, "pick"),
        precision_rows=_precision_rows(summary),
        rate=rate_text,
        frames=_frames,
        pct=_pct,
        headline=_HEADLINE,
        plots=[p.name for p in plots],
        confusion=confusion,
        lasa=summary.get("lasa"),
        scene=_scene_view(summary),
        engines=summary.get("engines"),
        outcome_text=_outcome_text,
        same_world=_same_world,
        engines_title=_engines_title(summary.get("engines")),
        origin=_origin(prov),
        provenance=_provenance_items(prov) if prov else [],
        versions=prov.get("versions") or {},
    )
    page_path = outp / "index.html"
    write_text(page_path, page, overwrite=True, is_ours=looks_like_output)
    write_text(outp / "style.css", page_stylesheet(), overwrite=True, is_ours=looks_like_output)
    return md, page_path
