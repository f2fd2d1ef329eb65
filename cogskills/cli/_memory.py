"""Command family of the skill memory: ``register``, ``query``, ``memory stats|ls|check|backup|migrate``.

Other command modules reuse :func:`add_db_argument` and :func:`open_memory`
for the shared ``--db`` option.  Commands that only read (``query``,
``memory stats``, ``memory ls``, ``memory check``, ``memory backup``) open
the database read-only: they never create, migrate or lock it for writing,
and work on read-only media.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from memory_db import describe_url

from ..validation import ValidationError

__all__ = ["add_commands", "add_db_argument", "check_db_url", "open_memory", "parse_vector", "positive_int"]

_DB_HELP = (
    "SQLAlchemy database URL (default: $COGSKILLS_DB or sqlite:///./cogskills.db), "
    "e.g. sqlite:///memory.db or postgresql+psycopg://user@host/db"
)


def positive_int(text: str) -> int:
    """An ``argparse`` type: a whole number of at least 1 (shared by every command family)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def add_db_argument(parser: argparse.ArgumentParser) -> None:
    """Add the shared ``--db URL`` option to ``parser``."""
    parser.add_argument("--db", metavar="URL", default=None, help=_DB_HELP)


def open_memory(args: argparse.Namespace, *, create: bool = True, readonly: bool = False) -> Any:
    """A :class:`cogskills.memory.SkillMemory` on ``args.db`` (see :func:`add_db_argument`).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments holding ``db`` (a URL or None).
    create : bool
        Create a new memory when the database is missing or empty.
    readonly : bool
        Open read-only (nothing created, migrated or written), for commands
        that only read.

    Raises
    ------
    ValidationError
        The URL names an in-memory SQLite database (``sqlite://``,
        ``sqlite:///``, ``sqlite:///:memory:``), which no command can use:
        what it stores is gone when the command ends, and it holds nothing
        to read.  A URL ending in ``?mode=ro`` opens the memory read-only, so
        commands that store refuse it.
    """
    from ..memory import SkillMemory

    url = check_db_url(args)
    return SkillMemory(url, create=create and not readonly, readonly=readonly)


def check_db_url(args: argparse.Namespace, *, store: bool = False) -> str | None:
    """``args.db`` after checking it can serve a command (see :func:`open_memory`); before any work.

    With ``store``, a URL that asks for read-only access (``?mode=ro``) is refused too.
    """
    url = getattr(args, "db", None)
    target = describe_url(url)
    given = "--db" if url else "the database URL (from $COGSKILLS_DB)"
    if target.transient:
        raise ValidationError(
            f"{given} {target.safe} is an in-memory SQLite database: nothing stored in it outlives the "
            f"command; pass a file, e.g. --db sqlite:///memory.db"
        )
    if store and target.readonly:
        raise ValidationError(
            f"{given} {target.safe} asks for read-only access (?mode=ro), and this command stores; "
            f"drop ?mode=ro to store into it"
        )
    return url


def parse_vector(text: str | None, name: str = "--regime") -> list[float] | None:
    """``"x,y,z"`` as a list of floats (None stays None)."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValidationError(f"{name} must be comma-separated numbers like 0,8.5,0; got {text!r}") from None
    if not values:
        raise ValidationError(f"{name} is empty; give comma-separated numbers like 0,8.5,0")
    return values


def _labels(parser: argparse.ArgumentParser, *, required: bool, phase: bool) -> None:
    parser.add_argument("--action", required=required, help="action label (e.g. pick-up, push, valve-turn)")
    parser.add_argument("--object", required=required, help="object label (e.g. box, stone, vessel, valve)")
    parser.add_argument("--grasp", required=required, help="grasp label (top, lateral, front)")
    if phase:
        parser.add_argument("--phase", required=required, help="phase label (approach, reach, manipulation)")


# long by declaration only: one parser and its options per command, in the order of --help
def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``register``, ``query`` and ``memory {stats,ls,check,backup,migrate}``."""
    p = sub.add_parser(
        "register",
        help="store labelled demonstrations from files in the skill memory",
        description="Load demonstrations (CSV, NPZ, ROS 1/2 bags, LeRobot datasets, LASA shapes), validate all of "
        "them, then store them in one transaction: all or nothing. A demonstration "
        "already stored (same content hash) is not stored again.",
    )
    p.add_argument(
        "paths",
        nargs="+",
        metavar="PATH",
        help="files (.csv, .npz, .bag, ROS 2 bag directories, LeRobot dataset folders) or LASA shape names",
    )
    _labels(p, required=False, phase=False)
    p.add_argument("--regime", metavar="X,Y,Z", help="regime vector of every demonstration (e.g. current force, N)")
    p.add_argument("--regime-level", choices=("none", "moderate", "high"), help="current regime label")
    p.add_argument(
        "--format",
        choices=("auto", "csv", "npz", "rosbag", "lasa", "lerobot"),
        default="auto",
        help="input format (default: from the file name)",
    )
    p.add_argument("--angular", default="", metavar="NAMES", help="comma-separated DoF names that are angles (rad)")
    p.add_argument("--topic", action="append", default=None, help="bag topic to read (repeatable)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_db_argument(p)
    p.set_defaults(func=cmd_register)

    p = sub.add_parser(
        "query",
        help="find the skill for a context (with fallback to a neighbouring leaf)",
        description="Look up the skill stored for (action, object, grasp, phase). An empty leaf "
        "falls back to the best leaf sharing 3 of the 4 labels (ranking: a differing "
        "object first, then grasp, then phase, then action).",
    )
    _labels(p, required=True, phase=True)
    p.add_argument("--kind", help="model kind (gmm, dmp, pdmp, ...)")
    p.add_argument("--regime", metavar="X,Y,Z", help="regime vector: also print the p-DMP group influences")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_db_argument(p)
    p.set_defaults(func=cmd_query)

    mem = sub.add_parser(
        "memory",
        help="inspect, check and back up the skill memory",
        description="Inspect, check and back up the skill memory database.",
    )
    msub = mem.add_subparsers(dest="memory_command", metavar="SUBCOMMAND")

    def _memory_help(_args: argparse.Namespace) -> int:
        mem.print_usage(sys.stderr)
        print("cogskills memory: error: give a subcommand: stats, ls, check, backup or migrate", file=sys.stderr)
        return 2

    mem.set_defaults(func=_memory_help)
    s = msub.add_parser(
        "stats",
        help="counts of demonstrations, samples, skills, recorded outcomes",
        description="Counts of demonstrations, samples, skills per kind and leaves, and the "
        "recorded outcomes per cell (successes and failures of each action/object/grasp), "
        "after SQLite's quick check (a damaged file exits 2).",
    )
    s.add_argument("--json", action="store_true", help="print as JSON")
    add_db_argument(s)
    s.set_defaults(func=cmd_stats)
    s = msub.add_parser(
        "ls",
        help="list stored skills (or demonstrations) in key order",
        description="List stored skills in index order, filtered by labels; "
        "--demos lists demonstrations instead (their rows only: no "
        "array is read).",
    )
    _labels(s, required=False, phase=True)
    s.add_argument("--kind", help="only this model kind")
    s.add_argument("--demos", action="store_true", help="list demonstrations instead of skills")
    s.add_argument("--json", action="store_true", help="print as JSON lines")
    add_db_argument(s)
    s.set_defaults(func=cmd_ls)
    s = msub.add_parser(
        "check",
        help="verify the database: pages, rows, hashes, the index",
        description="Verify the whole memory without writing: SQLite's integrity_check "
        "(PostgreSQL: amcheck when installed), every row's columns, every array's "
        "SHA-256 and .npy header, every demonstration's content hash, every skill "
        "rebuilt, and the index against the SQL rows. Problems go to stdout, one "
        "per line; exit 0 when sound, 2 when not.",
    )
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    add_db_argument(s)
    s.set_defaults(func=cmd_check)
    s = msub.add_parser(
        "backup",
        help="copy the memory to a new SQLite file (online backup)",
        description="Copy a SQLite memory to DEST with SQLite's online backup API: one "
        "consistent snapshot (the write-ahead log included) while other processes "
        "keep working; DEST is complete or absent. For PostgreSQL use pg_dump.",
    )
    s.add_argument("dest", metavar="DEST", help="path of the copy (must not exist)")
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    add_db_argument(s)
    s.set_defaults(func=cmd_backup)
    s = msub.add_parser(
        "migrate",
        help="upgrade an existing memory to this cogskills' layout",
        description="Apply the layout upgrades this cogskills ships to an existing memory "
        "(commands that store do it too; read-only commands never do).",
    )
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    add_db_argument(s)
    s.set_defaults(func=cmd_migrate)


def _load_all(args: argparse.Namespace) -> list[Any]:
    from ..io import load
    from ..progress import bar

    regime = parse_vector(args.regime)
    angular = [a.strip() for a in args.angular.split(",") if a.strip()]
    demos = []
    enabled = False if (args.no_progress or len(args.paths) < 5) else None
    for path in bar(args.paths, desc="loading", unit="file", enabled=enabled, leave=True):
        if args.format == "lerobot" or (args.format == "auto" and Path(path, "meta", "info.json").is_file()):
            from ..reports import read_lerobot

            demos += read_lerobot(
                path,
                action=args.action,
                object=args.object,
                grasp=args.grasp,
                regime=regime,
                regime_level=args.regime_level,
                angular=angular,
            )
            continue
        demos += load(
            path,
            format=None if args.format == "auto" else args.format,
            action=args.action,
            object=args.object,
            grasp=args.grasp,
            regime=regime,
            regime_level=args.regime_level,
            angular=angular,
            topics=args.topic,
        )
    return demos


def cmd_register(args: argparse.Namespace) -> int:
    """Check the URL, load and validate every file; then one all-or-nothing transaction."""
    check_db_url(args, store=True)
    demos = _load_all(args)
    with open_memory(args) as mem:
        res = mem.register(demos)
    if args.json:
        print(_json({"ids": list(res.ids), "new": list(res.new), "duplicates": list(res.duplicates)}))
    else:
        print(
            f"registered {len(demos)} demonstration(s) from {len(args.paths)} input(s): "
            f"{len(res.new)} new, {len(res.duplicates)} already stored; ids {_ranges(res.ids)}"
        )
    return 0


def cmd_query(args: argparse.Namespace) -> int:
    """Print the skill found for the context (exit 2 with the nearest keys when none)."""
    from ..data import Context

    ctx = Context(args.action, args.object, args.grasp, args.phase)
    with open_memory(args, readonly=True) as mem:
        if args.regime is not None:
            rr = mem.query_regime(ctx, parse_vector(args.regime), kind=args.kind or "pdmp")
            out = rr.result.to_json()
            out["influences"] = [float(v) if math.isfinite(v) else None for v in rr.influences]
            out["groups"] = [{"regime": g.regime.tolist(), "demo_ids": list(g.demo_ids)} for g in rr.groups]
        else:
            out = mem.query(ctx, kind=args.kind).to_json()
    if args.json:
        print(_json(out))
    else:
        key = "/".join(out["key"])
        how = f"fallback (differs in {', '.join(out['differs'])})" if out["fallback"] else "exact"
        print(f"{out['kind']} skill {out['skill_id']} at {key}: {how}")
        if "influences" in out:
            print("influences: " + ", ".join("n/a" if w is None else f"{w:.3f}" for w in out["influences"]))
    return 0


def cmd_stats(args: argparse.Namespace) -> int:
    """Print the memory's counts."""
    from memory_db import SALVAGE

    from ..memory import DamagedDatabaseError

    with open_memory(args, readonly=True) as mem:
        st = mem.stats()
        cells = mem.outcome_cells()
        problems = mem.quick_check()
    if problems:
        raise DamagedDatabaseError(
            f"database {st['url']} fails SQLite's quick check ({problems[0]}): it is damaged; "
            f"`cogskills memory check` lists every problem, then {SALVAGE}"
        )
    st["quick_check"] = "ok" if st["backend"] == "sqlite" else "not available"
    st["outcome_cells"] = [
        {"action": a, "object": o, "grasp": g, "successes": n_ok, "failures": n_bad}
        for (a, o, g), (n_ok, n_bad) in cells.items()
    ]
    if args.json:
        print(_json(st))
    else:
        kinds = ", ".join(f"{k}: {v}" for k, v in st["skills_by_kind"].items()) or "none"
        check = "SQLite quick check ok" if st["backend"] == "sqlite" else "see cogskills memory check"
        print(
            f"database: {st['url']} ({st['backend']}, schema {st['schema_version']}; {check})\n"
            f"demonstrations: {st['demonstrations']} ({st['samples']} samples)\n"
            f"skills: {st['skills']} ({kinds}) at {st['leaves']} leaves; named models: {st['named']}\n"
            f"outcomes: {st['outcomes']} recorded"
            + "".join(
                f"\n  {a}/{o}/{g}: {n_ok} succeeded, {n_bad} failed" for (a, o, g), (n_ok, n_bad) in cells.items()
            )
        )
    return 0


def cmd_ls(args: argparse.Namespace) -> int:
    """List skills (index order) or demonstrations (registration order)."""
    if args.demos and (args.phase or args.kind):
        raise ValidationError("--phase and --kind filter skills; drop them with --demos")
    with open_memory(args, readonly=True) as mem:
        if args.demos:
            for d in mem.list_demonstrations(args.action, args.object, args.grasp):
                row = {
                    "id": d.id,
                    "action": d.action,
                    "object": d.object,
                    "grasp": d.grasp,
                    "samples": d.n_samples,
                    "dofs": list(d.dof_names),
                    "source": d.source,
                }
                print(
                    _json(row)
                    if args.json
                    else f"{d.id}\t{d.action}/{d.object}/{d.grasp}\t{d.n_samples}x{len(d.dof_names)}\t{d.source}"
                )
            return 0
        entries = mem.skills(args.action, args.object, args.grasp, args.phase, kind=args.kind)
        for e in entries:
            print(
                _json({"id": e.skill_id, "kind": e.kind, "key": list(e.key)})
                if args.json
                else f"{e.skill_id}\t{e.kind}\t{e.key}"
            )
        if not args.action and not args.object and not args.grasp and not args.phase and not args.kind:
            for name, kind, sid in mem.named():
                print(_json({"id": sid, "kind": kind, "name": name}) if args.json else f"{sid}\t{kind}\tname={name}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """Verify the memory; problems to stdout, exit 2 when there is any.

    A file too damaged to be opened as a memory still gets SQLite's page
    check (read-only), so the report lists the damage.
    """
    from memory_db import check_sqlite_file

    from ..memory import DamagedDatabaseError

    try:
        mem = open_memory(args, readonly=True)
    except DamagedDatabaseError as exc:
        target = describe_url(args.db)
        if target.path is None:
            raise
        url = target.safe
        rep = check_sqlite_file(target.path, url)
        if not rep.problems:
            rep.problems.append(str(exc))
            rep.damaged = True
    else:
        with mem:
            url = mem.url
            rep = mem.check()
    if args.json:
        print(_json({"url": url, **rep.to_json()}))
    else:
        counts = ", ".join(f"{k}: {v}" for k, v in rep.counts.items()) or "nothing"
        print(f"database: {url}\nchecked: {counts}")
        for note in rep.notes:
            print(f"note: {note}")
        for problem in rep.problems:
            print(f"problem: {problem}")
    if not rep.ok:
        first = rep.problems[0]
        fix = f"; {rep.fix}" if rep.fix and rep.fix not in first else ""
        raise ValidationError(f"{len(rep.problems)} problem(s) in {url}, first: {first}{fix}")
    if not args.json:
        print("ok")
    return 0


def cmd_backup(args: argparse.Namespace) -> int:
    """Copy the memory to DEST with SQLite's online backup API."""
    with open_memory(args, readonly=True) as mem:
        out = mem.backup(args.dest)
    if args.json:
        print(_json(out))
    else:
        print(
            f"backed up {out['source']} to {out['dest']} ({out['bytes']} bytes, "
            f"{out['pages']} pages; the copy passed SQLite's quick check)"
        )
    return 0


def cmd_migrate(args: argparse.Namespace) -> int:
    """Upgrade an existing memory in place (never creates one)."""
    with open_memory(args, create=False) as mem:
        out = {"url": mem.url, "schema_version": mem.stats()["schema_version"]}
    if args.json:
        print(_json(out))
    else:
        print(f"database {out['url']} has the current layout (schema version {out['schema_version']})")
    return 0


def _json(data: Any) -> str:
    """``data`` as strict JSON (never ``NaN`` or ``Infinity``, which JSON does not have)."""
    return json.dumps(data, allow_nan=False)


def _ranges(ids: tuple[int, ...]) -> str:
    if not ids:
        return "-"
    s = sorted(set(ids))
    out, start, prev = [], s[0], s[0]
    for i in [*s[1:], None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        out.append(str(start) if start == prev else f"{start}-{prev}")
        if i is not None:
            start = prev = i
    return ",".join(out)
