"""The report folder's front pages: ``index.md`` and ``index.html`` (jinja2, autoescaped).

Every value that comes from data (labels, file names, reasons, titles) is
escaped: HTML by jinja2's autoescaping, Markdown by :func:`md_text`.  The page
works offline: its stylesheet sits beside it and it loads nothing else.
"""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jinja2

from cogskills._atomic import looks_like_output, write_text

from ._specs import VALVE_LEVELS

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


def _env() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("scenarios.campaigns", "templates"),
        autoescape=jinja2.select_autoescape(("html", "j2")),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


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
        "## Valve turning (success per current level, Carrera et al. Table I)",
        "",
        "| strategy | " + " | ".join(VALVE_LEVELS) + " |",
        "|---|" + "---:|" * len(VALVE_LEVELS),
    ]
    for strat, row in s["valve"].items():
        lines.append(
            f"| {e(_STRATEGY_LABEL.get(strat, strat))} | " + " | ".join(_pct(row.get(lv)) for lv in VALVE_LEVELS) + " |"
        )
    pt = s["pick"]
    lines += ["", "## Pick and push (success per cell)", "", "| cell | success |", "|---|---:|"]
    lines += [f"| {e(cell)} | {_pct(v, 0)} |" for cell, v in pt["cells"].items()]
    lines += [
        f"| **demonstrated cells** | **{_pct(pt['demonstrated'])}** |",
        f"| **fallback cells** | **{_pct(pt['fallback'])}** |",
        "",
        "## Interpretation precision (held-out streams)",
        "",
        "| variable | per frame | filtered |",
        "|---|---:|---:|",
    ]
    pf, fl = s.get("precision_per_frame", {}), s.get("precision_filtered", {})
    for k in sorted(set(pf) | set(fl)):
        lines.append(f"| {e(k)} | {_pct(pf.get(k), 2)} | {_pct(fl.get(k), 2)} |")
    lines += [
        "",
        f"{_HEADLINE}: " + ", ".join(f"{e(k)} {_pct(v, 2)}" for k, v in s["precision"].items()) + ".",
        "",
        "## Plots",
        "",
    ] + [f"![{e(p.stem)}]({e(p.name)})" for p in plots]
    if s.get("replays"):
        lines += [
            "",
            "## Run replays",
            "",
            "Every episode's log is in `logs/` (`cogskills report run logs/ --out DIR` replays them all); "
            "a few of them:",
            "",
        ]
        for rp in s["replays"]:
            lines += [
                f"- {e(rp['title'])} ({e(rp['reason'])}): [{e(rp['md'])}]({e(rp['md'])})",
                "",
                f"![{e(rp['title'])}]({e(rp['png'])})",
            ]
    lines += ["", "## Outcomes", ""] + [f"- {e(k)}: {v}" for k, v in s["abort_reasons"].items()]
    lines += ["", "## Confusion reports", ""]
    for c in confusion:
        lines += [f"### {e(c['title'])}", "", c["report"].to_markdown()]
    lines += ["", "Files: `autonomy.json`, `episodes.json`, `confusion_*.json`.", ""]
    return "\n".join(lines)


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
    page = env.get_template("index.html.j2").render(
        s=summary,
        levels=VALVE_LEVELS,
        strategy_label=_STRATEGY_LABEL,
        pct=_pct,
        headline=_HEADLINE,
        plots=[p.name for p in plots],
        confusion=confusion,
    )
    page_path = outp / "index.html"
    write_text(page_path, page, overwrite=True, is_ours=looks_like_output)
    css = env.loader.get_source(env, "style.css")[0]  # type: ignore[union-attr]
    write_text(outp / "style.css", css, overwrite=True, is_ours=looks_like_output)
    return md, page_path
