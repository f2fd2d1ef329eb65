"""Command ``export``: ``cogskills export RUN_LOG --format mcap|rosbag2 OUT``.

``RUN_LOG`` may also be a folder of logs: each becomes ``OUT/STEM.mcap``;
``cogskills export --demos MEMORY_OR_NPZ OUT`` writes demonstrations, one
MCAP file each (:func:`cogskills.reports.export_demos`), or with
``--format lerobot`` as LeRobot datasets (:func:`cogskills.reports.export_lerobot`).

Writes a saved executor run log (the ``STEM.npz`` + ``STEM.json`` pair that
``cogskills run --logs DIR`` keeps) as an MCAP file, which Foxglove and
PlotJuggler open, or as a rosbag2 bag that ``ros2 bag play`` replays; see
:func:`cogskills.reports.export_run` for the topics.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..validation import ValidationError
from ._output import JSON_HELP, print_json

__all__ = ["add_commands", "cmd_export"]


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``export``."""
    p = sub.add_parser(
        "export",
        help="write a run log as MCAP (Foxglove, PlotJuggler) or a rosbag2 bag (ROS 2)",
        description="Write a saved run log (or a folder of them, one MCAP file each) as MCAP or "
        "rosbag2 with standard ROS 2 messages: the URDF, /tf and /tf_static, vehicle and "
        "end-effector poses, target, wrench, joint states, distance, the commands, the phase, "
        "its posterior and the current estimate, the laser scans, detections and target estimate as "
        "markers, and the context, events and outcome as JSON; or (--demos) the demonstrations of a "
        "memory or an NPZ file, one MCAP file each, or (--demos --format lerobot) as LeRobot datasets.",
    )
    p.add_argument(
        "log",
        metavar="RUN_LOG",
        nargs="?",
        help="a run log: its stem (path without .npz/.json) or one of its two files; or a folder of logs",
    )
    p.add_argument(
        "out",
        metavar="OUT",
        nargs="?",
        help="the MCAP file or the rosbag2 directory to create; for a folder of logs or --demos, "
        "the folder of MCAP files",
    )
    p.add_argument(
        "--demos",
        metavar="MEMORY_OR_NPZ",
        help="export demonstrations instead of a run log: a memory (database URL or SQLite file) or an "
        ".npz file of demonstrations; give only OUT, the folder to write one MCAP file per demonstration into",
    )
    p.add_argument(
        "--format",
        dest="export_format",
        metavar="FORMAT",
        help="mcap or rosbag2 (default: mcap when OUT ends in .mcap); with --demos, mcap or lerobot "
        "(LeRobot's dataset format v3.0: OUT/ACTION per task layout)",
    )
    p.add_argument(
        "--joint-names",
        metavar="A,B,C,D",
        help="names of the four logged arm joints (default: the log's URDF's, else joint_1..joint_4)",
    )
    p.add_argument(
        "--force", action="store_true", help="replace OUT if it is an MCAP file or rosbag2 bag that cogskills wrote"
    )
    p.add_argument("--json", action="store_true", help=JSON_HELP)
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """Run ``cogskills export``."""
    from ..reports import export_run, export_runs

    if args.demos is not None:
        return _export_demos(args)
    if args.log is None or args.out is None:
        raise ValidationError("RUN_LOG and OUT are required; give both, or --demos MEMORY_OR_NPZ and OUT")
    if Path(args.log).is_dir():  # a folder of logs: one MCAP file each
        if args.joint_names is not None:
            raise ValidationError("--joint-names names the joints of one log; export a folder without it")
        done = export_runs(args.log, args.out, args.export_format or "mcap", overwrite=args.force)
        for res in done:
            secs = (res.end_ns - res.start_ns) * 1e-9
            print(
                f"wrote {res.path} ({res.total} messages on {len(res.messages)} topics, {secs:.1f} s)", file=sys.stderr
            )
        print(f"wrote {len(done)} MCAP files to {args.out}", file=sys.stderr)
        return 0
    fmt = args.export_format
    if fmt is None:
        if Path(args.out).suffix.lower() != ".mcap":
            raise ValidationError("--format is missing; give --format mcap or --format rosbag2")
        fmt = "mcap"
    names = None
    if args.joint_names is not None:
        names = [s.strip() for s in args.joint_names.split(",")]
    res = export_run(args.log, args.out, fmt, joint_names=names, overwrite=args.force)
    secs = (res.end_ns - res.start_ns) * 1e-9
    print(
        f"wrote {res.path} ({res.format}: {res.total} messages on {len(res.messages)} topics, {secs:.1f} s)",
        file=sys.stderr,
    )
    if args.json:
        print_json(
            {
                "path": str(res.path),
                "format": res.format,
                "total": res.total,
                "messages": res.messages,
                "start_ns": res.start_ns,
                "end_ns": res.end_ns,
                "seconds": secs,
            }
        )
    return 0


def _export_demos(args: argparse.Namespace) -> int:
    """``cogskills export --demos MEMORY_OR_NPZ OUT``."""
    from ..reports import export_demos

    if args.out is not None or args.log is None:
        raise ValidationError("--demos takes one OUT, the folder to write into: cogskills export --demos SRC OUT")
    fmt = (args.export_format or "mcap").strip().lower()
    if args.joint_names is not None or fmt not in ("mcap", "lerobot"):
        raise ValidationError(
            "--demos writes MCAP files or LeRobot datasets; give --format mcap or lerobot, no --joint-names"
        )
    if fmt == "lerobot":
        return _export_lerobot(args)
    done = export_demos(args.demos, args.log, overwrite=args.force)
    for res in done:
        secs = (res.end_ns - res.start_ns) * 1e-9
        print(f"wrote {res.path} ({res.total} messages on {len(res.messages)} topics, {secs:.1f} s)", file=sys.stderr)
    print(f"wrote {len(done)} MCAP files to {args.log}", file=sys.stderr)
    if args.json:
        print_json([{"path": str(r.path), "total": r.total, "messages": r.messages} for r in done])
    return 0


def _export_lerobot(args: argparse.Namespace) -> int:
    """``cogskills export --demos MEMORY_OR_NPZ --format lerobot OUT``."""
    from ..reports import export_lerobot

    done = export_lerobot(args.demos, args.log, overwrite=args.force)
    for res in done:
        print(
            f"wrote {res.path} ({res.episodes} episodes, {res.frames} frames at {res.fps} fps)",
            file=sys.stderr,
        )
    print(f"wrote {len(done)} LeRobot datasets to {args.log}", file=sys.stderr)
    if args.json:
        print_json(
            [
                {"path": str(r.path), "episodes": r.episodes, "frames": r.frames, "fps": r.fps, "tasks": list(r.tasks)}
                for r in done
            ]
        )
    return 0
