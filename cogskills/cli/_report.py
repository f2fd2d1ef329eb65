"""Command family ``report``: ``cogskills report confusion``, ``run`` and ``compare``.

Labelled streams come from the skill memory (``--db``, the default source),
from files (``--input``, any format :mod:`cogskills.io` reads; a directory
means every ``.npz`` in it) or from the known synthetic model
(``--synthetic N``).  The network is loaded from the memory
(``--network NAME``) or fitted on a seeded split of the streams by stream
and tested on the held-out rest; ``--save-network NAME`` keeps it in the
memory.

``report run`` replays run logs (text, JSON, or Markdown + PNG + HTML pages);
``report compare A B`` lays two results folders of ``cogskills pipeline``
side by side.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import check_destination, looks_like_output, staged_dir, write_text
from .._limits import MAX_SYNTHETIC_STREAMS, check_count, check_seed
from ..validation import ValidationError
from ._memory import add_db_argument, open_memory
from ._output import JSON_HELP, print_json

__all__ = ["add_commands", "cmd_compare", "cmd_confusion", "cmd_run"]

FORMATS = ("table", "json", "markdown", "png")
#: the files ``report confusion --out`` writes, per format
_CONFUSION_FILES = (("json", "report.json"), ("markdown", "report.md"), ("png", "confusion.png"))


def _check_out(out: str, names: list[str], force: bool) -> None:
    """Refuse ``--out`` before the work: a link or a file, or files of these names there (without --force)."""
    folder = check_destination(out, kind="folder", merge=True, flag="--out")
    for name in names:
        check_destination(folder / name, overwrite=force, is_ours=looks_like_output, flag="--out")


# long by declaration only: one parser and its options per command, in the order of --help
def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``report confusion``, ``report run`` and ``report compare``."""
    p = sub.add_parser(
        "report",
        help="reports: confusion and precision of the interpretation, replay of run logs, results compared",
    )
    rsub = p.add_subparsers(dest="report_command", metavar="REPORT")

    def no_report(_: argparse.Namespace) -> int:
        p.print_usage(sys.stderr)
        print("cogskills report: error: give a report: confusion, run or compare", file=sys.stderr)
        return 2

    p.set_defaults(func=no_report)
    c = rsub.add_parser(
        "confusion",
        help="confusion matrices and precision per variable on labelled streams",
        description="Interpret labelled streams frame by frame and with the phase filter; print "
        "or write row-normalised confusion matrices (Santos et al. Table I), precision "
        "per variable (Table II) and per-class precision/recall/F1.",
    )
    add_db_argument(c)
    c.add_argument(
        "--input",
        nargs="+",
        metavar="FILE",
        default=[],
        help="labelled streams from files (.npz, .csv, bags; a directory: its .npz files)",
    )
    c.add_argument(
        "--synthetic", type=int, metavar="N", default=0, help="add N streams sampled from the known synthetic model"
    )
    c.add_argument(
        "--noise", type=float, default=2.0, help="extra measurement noise of the synthetic streams (default 2)"
    )
    c.add_argument("--network", metavar="NAME", help="use the network stored under NAME in the memory")
    c.add_argument("--save-network", metavar="NAME", help="store the fitted network in the memory")
    c.add_argument(
        "--test-fraction",
        type=float,
        default=0.3,
        help="fraction of streams held out for the report when fitting (default 0.3)",
    )
    c.add_argument("--seed", type=int, default=0, help="seed of the split and synthetic streams")
    c.add_argument(
        "--parents",
        action="append",
        default=[],
        metavar="FEATURE=VAR,VAR",
        help="discrete parents of a feature's likelihood when fitting, e.g. "
        "theta=action,grasp,phase (default theta=grasp,phase laser=object "
        "distance=phase current=regime; repeatable)",
    )
    c.add_argument(
        "--given",
        action="append",
        default=[],
        metavar="VAR=STATE",
        help="hard evidence for every frame, e.g. action=pick-up (repeatable)",
    )
    c.add_argument("--out", metavar="DIR", help="write report.json, report.md, confusion.png here")
    c.add_argument("--force", action="store_true", help="replace report files that --out holds already")
    c.add_argument(
        "--format",
        default="table",
        metavar="LIST",
        help=f"comma-separated outputs among {', '.join(FORMATS)} (default: table; with --out: all)",
    )
    c.add_argument(
        "--json",
        action="store_true",
        help="print the report as one JSON object on the last line of stdout, in place of the table "
        "(and of --format json)",
    )
    c.set_defaults(func=cmd_confusion)
    r = rsub.add_parser(
        "run",
        help="replay saved executor runs (the logs of `cogskills run --logs DIR`)",
        description="Read run logs (STEM.npz + STEM.json, or a directory of them) and print what "
        "happened phase by phase: outcome, phase times, whether the filtered phase "
        "agreed, the memory answers; with --out also a Markdown page, a PNG and an HTML "
        "page (showing the PNG) per run.",
    )
    r.add_argument(
        "logs",
        nargs="+",
        metavar="LOG",
        help="a log stem (path without .npz/.json), one of its two files, or a directory",
    )
    r.add_argument("--out", metavar="DIR", help="write <stem>.md, <stem>.png and <stem>.html per run here")
    r.add_argument(
        "--force", action="store_true", help="replace <stem>.md, <stem>.png and <stem>.html that --out holds already"
    )
    r.add_argument(
        "--json",
        action="store_true",
        help="print the summaries as one JSON object (run name to summary) on the last line of stdout",
    )
    r.set_defaults(func=cmd_run)
    cmp = rsub.add_parser(
        "compare",
        help="two results folders side by side (every campaign metric, counts, intervals, difference)",
        description="Read two results folders (the --out folders of `cogskills pipeline` or "
        "`cogskills autonomy`) and print one table per campaign metric: both values with their "
        "counts and 95 % Wilson intervals, and the difference B - A; with --out also "
        "compare.json, compare.md and compare.html.",
    )
    cmp.add_argument("a", metavar="A", help="the first results folder")
    cmp.add_argument("b", metavar="B", help="the second results folder")
    cmp.add_argument("--out", metavar="DIR", help="write compare.json, compare.md and compare.html here")
    cmp.add_argument("--force", action="store_true", help="replace the compare.* files --out holds already")
    cmp.add_argument("--json", action="store_true", help=JSON_HELP)
    cmp.set_defaults(func=cmd_compare)


def _check_out_dir(path: str | None) -> Path | None:
    """Refuse, before any work, an ``--out`` that is a file or whose folder cannot be created or written.

    Nothing is created here; the folder is made when the first file is written.
    """
    if path is None:
        return None
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValidationError(f"--out {out} is a file; give a directory")
    probe = out.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ValidationError(f"--out {out} cannot be written ({probe} is not a writable folder); choose another")
    return out


def _formats(args: argparse.Namespace) -> list[str]:
    given = args.format if args.format != "table" or not args.out else ",".join(FORMATS)
    fmts = [f.strip() for f in given.split(",") if f.strip()]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ValidationError(f"--format {args.format!r}: expected a comma-separated list of {', '.join(FORMATS)}")
    if "png" in fmts and not args.out:
        raise ValidationError("--format png writes a file; give --out DIR")
    return fmts


def _given(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        var, sep, state = item.partition("=")
        if not sep or not var or not state:
            raise ValidationError(f"--given {item!r}: expected VAR=STATE, e.g. action=pick-up")
        out[var.strip()] = state.strip()
    return out


def _load_inputs(paths: list[str]) -> list[Any]:
    from .. import io as cio

    demos = []
    for p in paths:
        path = Path(p)
        files = sorted(path.glob("*.npz")) if path.is_dir() else [path]
        if path.is_dir() and not files:
            raise ValidationError(f"{p}: the directory holds no .npz files")
        for f in files:
            if not f.exists():
                raise ValidationError(f"{f}: no such file")
            demos += cio.load(f)
    return demos


def _consistent(streams: list[Any]) -> list[Any]:
    """Drop streams whose feature widths differ from the most common width (with a note)."""
    from collections import Counter

    keep = list(streams)
    for key in sorted({k for d in streams for k in d.features}):
        widths = Counter(d.features[key].shape[1] for d in keep if key in d.features)
        if len(widths) > 1:
            width = widths.most_common(1)[0][0]
            bad = [d for d in keep if key in d.features and d.features[key].shape[1] != width]
            print(
                f"skipped {len(bad)} stream(s) whose {key!r} has "
                f"{sorted(set(widths) - {width})} columns (most have {width})",
                file=sys.stderr,
            )
            keep = [d for d in keep if not (key in d.features and d.features[key].shape[1] != width)]
    return keep


def cmd_confusion(args: argparse.Namespace) -> int:
    """Run ``cogskills report confusion``: check the arguments, load the streams, fit or load, write."""
    from ..reports import confusion_report

    fmts = _formats(args)
    given = _confusion_arguments(args, fmts)
    streams, sources = _given_streams(args)
    memory = None
    if args.db or args.network or args.save_network or not (args.input or args.synthetic):
        memory = open_memory(args, create=bool(args.save_network), readonly=not args.save_network)
    try:
        if memory is not None and (args.db or not (args.input or args.synthetic)):
            stored = list(memory.iter_demonstrations())
            streams += stored
            sources.append(f"memory ({len(stored)} demonstrations)")
        usable = _usable(streams)
        if args.network:
            net, test = _stored_network(args, memory, usable)
        else:
            net, test = _fitted_network(args, memory, usable)
        report = confusion_report(net, test, given=given, source="; ".join(sources))
    finally:
        if memory is not None:
            memory.close()
    _show_confusion(args, fmts, report)
    return 0


def _confusion_arguments(args: argparse.Namespace, fmts: list[str]) -> dict[str, str]:
    """Refuse bad arguments and ``--out`` before any work; the ``--given`` evidence."""
    if args.out:
        _check_out(args.out, [n for f, n in _CONFUSION_FILES if f in fmts], args.force)
    given = _given(args.given)
    if not 0.0 < args.test_fraction < 1.0:
        raise ValidationError(f"--test-fraction must be in (0, 1), got {args.test_fraction}")
    if args.synthetic:
        check_count("--synthetic", args.synthetic, MAX_SYNTHETIC_STREAMS, "MAX_SYNTHETIC_STREAMS")
    check_seed("--seed", args.seed)
    _check_out_dir(args.out)
    return given


def _given_streams(args: argparse.Namespace) -> tuple[list[Any], list[str]]:
    """The streams of ``--input`` and ``--synthetic``, and the words that name their sources."""
    from ..interpretation import synthetic_model, synthetic_streams

    streams: list[Any] = []
    sources = []
    if args.input:
        streams += _load_inputs(args.input)
        sources.append(f"{len(args.input)} input path(s)")
    if args.synthetic:
        streams += synthetic_streams(args.seed, args.synthetic, model=synthetic_model(args.seed), noise=args.noise)
        sources.append(f"synthetic (seed {args.seed}, noise {args.noise:g})")
    return streams, sources


def _usable(streams: list[Any]) -> list[Any]:
    """The streams with per-sample phase and the features most of them have; refuses none."""
    usable = [d for d in streams if d.phase is not None]
    skipped = len(streams) - len(usable)
    if skipped:
        print(f"skipped {skipped} demonstration(s) without per-sample phase", file=sys.stderr)
    if not usable:
        raise ValidationError(
            "no labelled streams with per-sample phase; record or register some, or try --synthetic 30"
        )
    return _consistent(usable)


def _stored_network(args: argparse.Namespace, memory: Any, usable: list[Any]) -> tuple[Any, list[Any]]:
    """The network named ``--network`` in the memory, tested on every stream."""
    from ..interpretation import InterpretationNetwork

    if memory is None:  # pragma: no cover - opened above
        raise ValidationError("--network needs the memory; give --db URL")
    net = memory.load_named(args.network)
    if not isinstance(net, InterpretationNetwork):
        raise ValidationError(f"the model named {args.network!r} is not a network")
    return net, usable


def _fitted_network(args: argparse.Namespace, memory: Any, usable: list[Any]) -> tuple[Any, list[Any]]:
    """A network fitted on a seeded split of the streams by stream; the held-out test streams.

    With ``--save-network`` the network is stored in the memory under that name.
    """
    from ..interpretation import DEFAULT_EVIDENCE, InterpretationNetwork

    feats = [e for e in DEFAULT_EVIDENCE if all(e in d.features for d in usable)]
    if not feats:
        raise ValidationError("the streams share none of the features theta, laser, distance, current")
    rng = np.random.default_rng(args.seed)
    order = rng.permutation(len(usable))
    n_test = max(1, int(round(args.test_fraction * len(usable))))
    if len(usable) < 2:
        print("only one stream: fitting and reporting on the same stream", file=sys.stderr)
        train = test = usable
    else:
        test = [usable[i] for i in order[:n_test]]
        train = [usable[i] for i in order[n_test:]]
    states = _states(usable)
    evidence = {e: DEFAULT_EVIDENCE[e] for e in feats}
    for item in args.parents:
        name, sep, rest = item.partition("=")
        if not sep or name not in evidence:
            raise ValidationError(
                f"--parents {item!r}: expected FEATURE=VAR,VAR with FEATURE one of {', '.join(evidence)}"
            )
        evidence[name] = tuple(v.strip() for v in rest.split(",") if v.strip())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        net = InterpretationNetwork(states=states, evidence=evidence).fit(train)
    for w in caught:
        if issubclass(w.category, UserWarning):
            print(f"warning: {w.message}", file=sys.stderr)
    print(
        f"fitted the network on {len(train)} streams; reporting on {len(test)} held-out streams",
        file=sys.stderr,
    )
    if args.save_network and memory is not None:
        memory.store_named(args.save_network, net, metrics={"n_train_streams": len(train)})
        print(f"stored the network as {args.save_network!r}", file=sys.stderr)
    return net, test


def _states(usable: list[Any]) -> dict[str, list[str]]:
    """The states each variable takes in the streams, in the order of its vocabulary."""
    from ..interpretation import frame_labels
    from ..labels import vocabulary

    states: dict[str, list[str]] = {}
    for d in usable:
        for v, lab in frame_labels(d).items():
            for s in np.unique(lab).tolist():
                if s not in states.setdefault(v, []):
                    states[v].append(s)
    return {v: [s for s in vocabulary(v).values if s in ss] for v, ss in states.items()}


def _show_confusion(args: argparse.Namespace, fmts: list[str], report: Any) -> None:
    """Print the report in the asked formats, or write them into ``--out``."""
    from ..reports import save_heatmaps

    if "table" in fmts and not args.json:
        print(report.to_table())
    if args.out:
        names = [n for f, n in _CONFUSION_FILES if f in fmts]
        with staged_dir(args.out, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out") as tmp:
            if "json" in fmts:
                write_text(tmp / "report.json", report.to_json() + "\n")
            if "markdown" in fmts:
                write_text(tmp / "report.md", report.to_markdown())
            if "png" in fmts:
                save_heatmaps(report, tmp)
        for name in names:
            print(f"wrote {Path(args.out) / name}", file=sys.stderr)
    else:
        if "json" in fmts and not args.json:
            print(report.to_json())
        if "markdown" in fmts:
            print(report.to_markdown())
    if args.json:
        print_json(report.to_dict())


def _log_stems(items: list[str]) -> list[Path]:
    stems: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(f.with_suffix("") for f in p.glob("*.json") if f.with_suffix(".npz").exists())
            if not found:
                raise ValidationError(f"{p}: the directory holds no run logs (STEM.json + STEM.npz)")
            stems += found
        else:
            stem = p.with_suffix("") if p.suffix in (".npz", ".json") else p
            if not (stem.with_suffix(".json").exists() and stem.with_suffix(".npz").exists()):
                raise ValidationError(f"{item}: no run log there; expected {stem}.json and {stem}.npz")
            stems.append(stem)
    return stems


def cmd_run(args: argparse.Namespace) -> int:
    """Run ``cogskills report run``."""
    from ..execution import RunLog
    from ..reports import run_summary, write_replay

    stems = _log_stems(args.logs)
    if args.out:
        _check_out(args.out, [f"{st.name}{sfx}" for st in stems for sfx in (".md", ".png", ".html")], args.force)
    summaries = {}
    with contextlib.ExitStack() as stack:
        tmp = None
        if args.out:
            tmp = stack.enter_context(
                staged_dir(args.out, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out")
            )
        for stem in stems:
            log = RunLog.load(stem)
            s = run_summary(log)
            summaries[stem.name] = s
            if tmp is not None:
                write_replay(log, tmp, stem.name)
            if not args.json:
                print(_run_line(stem.name, s))
    if args.json:
        print_json(summaries)
    return 0


def _run_line(name: str, s: dict[str, Any]) -> str:
    o = s["outcome"]
    times = ", ".join(f"{k} {v['seconds']:.1f} s" for k, v in s["phases"].items())
    fb = sum(m["fallback"] for m in s["memory"])
    return (
        f"{name}: {o.get('reason', 'no outcome')}"
        + (f" (success {o['success']})" if "success" in o else "")
        + f"; {times}; {len(s['memory'])} memory answers ({fb} by fallback)"
    )


def cmd_compare(args: argparse.Namespace) -> int:
    """Run ``cogskills report compare``."""
    import json

    from ..reports import compare_html, compare_markdown, compare_results, compare_text, load_results

    a, b = load_results(args.a), load_results(args.b)
    names = ["compare.json", "compare.md", "compare.html"]
    if args.out:
        _check_out(args.out, names, args.force)
    cmp = compare_results(a, b)
    if args.out:
        with staged_dir(args.out, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out") as tmp:
            write_text(tmp / "compare.json", json.dumps(cmp, indent=1, allow_nan=False) + "\n")
            write_text(tmp / "compare.md", compare_markdown(cmp))
            write_text(tmp / "compare.html", compare_html(cmp))
        print(f"wrote {Path(args.out) / 'compare.html'}, compare.md and compare.json", file=sys.stderr)
    if args.json:
        print_json(cmp)
    else:
        sys.stdout.write(compare_text(cmp))
    return 0
