"""Two results folders side by side: every campaign metric, both values, their counts and the difference.

A results folder is what ``cogskills pipeline --out DIR`` (or ``cogskills
autonomy``) writes: ``autonomy.json`` (the autonomy loop's summary) and
``summary.json`` (the LASA job), either or both.  :func:`load_results` reads
one and refuses anything else; :func:`compare_results` lines two up metric by
metric; :func:`compare_text`, :func:`compare_markdown` and
:func:`compare_html` lay the comparison out.

A success rate is compared with its counts and its 95 % Wilson interval when
the results carry them (``autonomy.json``'s ``counts``); results written
before counts were recorded show their fractions alone.  Differences are
``B - A``: percentage points for rates, the metric's own unit otherwise.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..labels import REGIMES
from ..validation import ValidationError
from ._campaign import rate_text

__all__ = ["RESULT_FILES", "compare_html", "compare_markdown", "compare_results", "compare_text", "load_results"]

#: the files that make a folder a results folder (at least one of them)
RESULT_FILES = ("autonomy.json", "summary.json")


def load_results(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a results folder.

    Parameters
    ----------
    folder : path
        The ``--out`` folder of ``cogskills pipeline`` or ``cogskills autonomy``.

    Returns
    -------
    dict
        ``path`` (str), ``autonomy`` and ``summary`` (the parsed files, ``None``
        when absent).

    Raises
    ------
    ValidationError
        When ``folder`` is not a directory, holds neither file, a file is
        not a JSON object, or its metrics are not laid out as the pipeline
        writes them.
    """
    path = Path(folder)
    if not path.is_dir():
        raise ValidationError(
            f"{folder}: not a results folder (no such directory); give the --out folder of cogskills pipeline"
        )
    out: dict[str, Any] = {"path": str(path), "autonomy": None, "summary": None}
    for name in RESULT_FILES:
        f = path / name
        if not f.is_file():
            continue
        try:
            doc = json.loads(f.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValidationError(f"{f}: not readable as JSON ({exc}); rerun the job that wrote it") from None
        if not isinstance(doc, dict):
            raise ValidationError(f"{f}: expected a JSON object, found {type(doc).__name__}; rerun the job")
        out[name.removesuffix(".json")] = doc
    if out["autonomy"] is None and out["summary"] is None:
        raise ValidationError(
            f"{folder}: not a results folder (neither {' nor '.join(RESULT_FILES)} in it); "
            "give the --out folder of cogskills pipeline"
        )
    try:  # the layout is checked here, where the folder can be named, not midway through a comparison
        compare_results(out, out)
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise ValidationError(
            f"{folder}: its results files do not have the layout cogskills pipeline writes "
            f"({type(exc).__name__}: {exc}); rerun the job that wrote them"
        ) from None
    return out


def _rate(entry: Any) -> float | None:
    if entry is None:
        return None
    if isinstance(entry, Mapping):
        return float(entry["rate"])
    return float(entry)


def _difference(a: Any, b: Any) -> float | None:
    ra, rb = _rate(a), _rate(b)
    return None if ra is None or rb is None else rb - ra


def _rows(names: Sequence[str], a: Mapping[str, Any], b: Mapping[str, Any], label: Any = str) -> list[dict[str, Any]]:
    return [
        {"metric": label(k), "a": a.get(k), "b": b.get(k), "difference": _difference(a.get(k), b.get(k))} for k in names
    ]


def _union(*maps: Mapping[str, Any], order: Sequence[str] = ()) -> list[str]:
    keys = {k for m in maps for k in m}
    return [k for k in order if k in keys] + sorted(keys - set(order))


def _counts(doc: Mapping[str, Any] | None, key: str) -> Any:
    """``doc["counts"][key]`` when the results have counts, else the bare fractions ``doc[key]``."""
    if not doc:
        return {}
    counts = doc.get("counts") or {}
    return counts.get(key, doc.get(key)) or {}


def _valve_rows(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    va, vb = _counts(a, "valve"), _counts(b, "valve")
    rows = []
    for strat in _union(va, vb, order=("pdmp", "single")):
        sa, sb = va.get(strat) or {}, vb.get(strat) or {}
        rows += _rows(_union(sa, sb, order=REGIMES.values), sa, sb, label=lambda lv, s=strat: f"{s}, {lv} current")
    return rows


def _pick_rows(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    pa, pb = _counts(a, "pick"), _counts(b, "pick")
    ca, cb = pa.get("cells") or {}, pb.get("cells") or {}
    rows = _rows(_union(ca, cb), ca, cb)
    totals = ("demonstrated", "fallback")
    rows += _rows(totals, pa, pb, label=lambda k: f"{k} cells")
    return [r for r in rows if r["a"] is not None or r["b"] is not None]


def _precision_rows(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    rows = []
    for mode, title in (("precision_per_frame", "per frame"), ("precision_filtered", "filtered")):
        pa, pb = _counts(a, mode), _counts(b, mode)
        rows += _rows(_union(pa, pb), pa, pb, label=lambda v, t=title: f"{v} ({t})")
    return rows


def _value_rows(items: Sequence[tuple[str, Any, Any]]) -> list[dict[str, Any]]:
    rows = []
    for label, va, vb in items:
        if va is None and vb is None:
            continue
        fa = None if va is None else float(va)
        fb = None if vb is None else float(vb)
        diff = None if fa is None or fb is None else fb - fa
        rows.append({"metric": label, "a": fa, "b": fb, "difference": diff})
    return rows


def _get(doc: Mapping[str, Any] | None, *path: str) -> Any:
    cur: Any = doc
    for key in path:
        if not isinstance(cur, Mapping):
            return None
        cur = cur.get(key)
    return cur


def _provenance(res: Mapping[str, Any]) -> dict[str, Any]:
    """The folder's recorded provenance; for results written before it was recorded, what is known."""
    for doc in (res["autonomy"], res["summary"]):
        if doc and doc.get("provenance"):
            return {"path": res["path"], **doc["provenance"]}
    prov: dict[str, Any] = {}
    if res["summary"]:
        prov = {"version": _get(res["summary"], "versions", "cogskills"), "seeds": {"base": res["summary"].get("seed")}}
    return {"path": res["path"], **prov}


def compare_results(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """Line up two :func:`load_results` folders metric by metric.

    Returns
    -------
    dict
        ``a`` and ``b``: each folder's path and provenance; ``tables``: a
        list of ``{"title", "kind", "unit", "rows"}`` where ``kind`` is
        ``"rate"`` (values are :func:`~cogskills.reports.success_rate`
        entries or bare fractions, the difference in fractions) or
        ``"value"`` (numbers, the difference in ``unit``); each row is
        ``{"metric", "a", "b", "difference"}`` with ``None`` where a folder
        has no such metric.  Tables neither folder has are left out.
    """
    aa, ba = a["autonomy"], b["autonomy"]
    sa, sb = a["summary"], b["summary"]
    tables = [
        {
            "title": "Valve turning: success per strategy and current level",
            "kind": "rate",
            "unit": "",
            "rows": _valve_rows(aa, ba),
        },
        {"title": "Pick and push: success per cell", "kind": "rate", "unit": "", "rows": _pick_rows(aa, ba)},
        {
            "title": "Interpretation precision (held-out frames)",
            "kind": "rate",
            "unit": "",
            "rows": _precision_rows(aa, ba),
        },
        {
            "title": "Campaign",
            "kind": "value",
            "unit": "",
            "rows": _value_rows(
                [
                    ("episodes", _get(aa, "episodes"), _get(ba, "episodes")),
                    ("episodes ended in an error", _get(aa, "errors"), _get(ba, "errors")),
                    ("episodes per minute", _get(aa, "episodes_per_minute"), _get(ba, "episodes_per_minute")),
                    (
                        "demonstrations registered",
                        _get(aa, "demonstrations", "registered"),
                        _get(ba, "demonstrations", "registered"),
                    ),
                ]
            ),
        },
        {
            "title": "LASA models (in-sample, median over demonstrations)",
            "kind": "value",
            "unit": "",
            "rows": _value_rows(
                [
                    (f"{m.upper()} {what} error", _get(sa, "metrics", m, key), _get(sb, "metrics", m, key))
                    for m in ("gmr", "dmp")
                    for what, key in (("mean", "median_rmse"), ("final-point", "median_final"))
                ]
            ),
        },
    ]
    return {"a": _provenance(a), "b": _provenance(b), "tables": [t for t in tables if t["rows"]]}


# --------------------------------------------------------------------------- layouts
def _cell(table: Mapping[str, Any], v: Any) -> str:
    if table["kind"] == "rate":
        return rate_text(v)
    if v is None:
        return "-"
    return f"{float(v):.4g}"


def _diff(table: Mapping[str, Any], d: float | None) -> str:
    if d is None or not math.isfinite(d):
        return "-"
    if table["kind"] == "rate":
        return f"{100 * d:+.1f} pp"
    return f"{d:+.4g}"


def _origin(p: Mapping[str, Any]) -> str:
    """One line: the folder, the code (commit or version), the date, the base seed."""
    if p.get("commit"):
        code = f"commit {str(p['commit'])[:12]}" + (" with uncommitted changes" if p.get("dirty") else "")
    else:
        code = f"cogskills {p.get('version') or '?'}"
    date = str(p["date"]).replace("T", " ").replace("+00:00", " UTC") if p.get("date") else "date not recorded"
    seeds = p.get("seeds") or {}
    seed = f"seed {seeds['base']}" if seeds.get("base") is not None else "seed not recorded"
    return f"{p['path']}: {code}, {date}, {seed}"


def compare_text(cmp: Mapping[str, Any]) -> str:
    """The comparison as plain-text tables (what ``cogskills report compare`` prints)."""
    lines = [f"A = {_origin(cmp['a'])}", f"B = {_origin(cmp['b'])}"]
    for t in cmp["tables"]:
        body = [(r["metric"], _cell(t, r["a"]), _cell(t, r["b"]), _diff(t, r["difference"])) for r in t["rows"]]
        head = ("metric", "A", "B", "B - A")
        widths = [max(len(row[i]) for row in [head, *body]) for i in range(4)]
        lines += ["", t["title"]]
        for row in [head, *body]:
            lines.append("  ".join([row[0].ljust(widths[0]), *(c.rjust(w) for c, w in zip(row[1:], widths[1:]))]))
    return "\n".join(lines) + "\n"


def _md(v: Any) -> str:
    import html

    return html.escape(str(v), quote=False).replace("|", "\\|")


def compare_markdown(cmp: Mapping[str, Any]) -> str:
    """The comparison as one Markdown page (every value from the folders escaped)."""
    lines = ["# cogskills results compared", "", f"- A: {_md(_origin(cmp['a']))}", f"- B: {_md(_origin(cmp['b']))}"]
    for t in cmp["tables"]:
        lines += ["", f"## {_md(t['title'])}", "", "| metric | A | B | B - A |", "|---|---:|---:|---:|"]
        for r in t["rows"]:
            lines.append(
                f"| {_md(r['metric'])} | {_md(_cell(t, r['a']))} | {_md(_cell(t, r['b']))} | {_md(_diff(t, r['difference']))} |"
            )
    lines += ["", "Rates: successes / trials and the 95 % Wilson interval; differences in percentage points.", ""]
    return "\n".join(lines)


def compare_html(cmp: Mapping[str, Any]) -> str:
    """The comparison as one HTML page (jinja2, autoescaped, its stylesheet inlined; loads nothing)."""
    from ._html import page_stylesheet, template_env

    return (
        template_env()
        .get_template("compare.html.j2")
        .render(
            cmp=cmp,
            origin=_origin,
            cell=_cell,
            diff=_diff,
            css=page_stylesheet(),
        )
    )
