"""Command ``teleop``: a person demonstrates in the PyBullet world; each attempt is stored.

``cogskills teleop valve [--input gamepad|keyboard|simulated] [--record FILE] [--current LEVEL] ...``
``cogskills teleop pick [--object box --grasp top] [--replay FILE ...] ...``

Live input (gamepad, keyboard) opens the PyBullet GUI with the monitor;
``--record FILE`` writes the input as a script that ``--replay FILE``
plays back headless (in the world named by the script's header).  Each
attempt the pilot ends with *done* (or that ends on the time limit) becomes
a labelled demonstration, registered into the skill memory in its own
transaction (``--no-register`` skips it) and, with ``--out DIR``, also
written as ``.npz`` (read back by ``cogskills register``) beside the
monitor's readings (``*_monitor.json``).  An aborted attempt is not stored.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cogskills._limits import MAX_REPEATS, check_count, check_seed
from cogskills.cli import add_global_options, verbosity
from cogskills.cli._memory import check_db_url, open_memory, positive_int
from cogskills.cli._output import print_json
from cogskills.labels import Phase
from cogskills.validation import ValidationError

__all__ = ["add_commands", "main"]

_INPUTS = ("gamepad", "keyboard", "simulated")
_WORLD_ARGS = {"valve": ("current", "valve"), "pick": ("object", "grasp", "action")}


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--input",
        choices=_INPUTS,
        default="gamepad",
        help="live input device: gamepad (pygame), keyboard (PyBullet GUI keys) or simulated "
        "(a seeded stand-in person, headless) (default gamepad)",
    )
    p.add_argument(
        "--replay",
        action="append",
        metavar="FILE",
        default=None,
        help="replay a recorded input script (one attempt per file, repeatable); the world comes "
        "from the script's header",
    )
    p.add_argument(
        "--record",
        metavar="FILE",
        default=None,
        help="write the live input as a script (.jsonl); attempt i > 0 goes to FILE_i.jsonl",
    )
    p.add_argument("--attempts", type=positive_int, default=1, help="live attempts (default 1)")
    p.add_argument("--seed", type=int, default=None, help="world seed; live attempt i uses seed+i (default 0)")
    p.add_argument("--operator", default="", help="who demonstrates (kept with each demonstration)")
    p.add_argument(
        "--time-limit", type=float, default=None, metavar="S", help="seconds per attempt (default: the world's limit)"
    )
    p.add_argument("--gui", action="store_true", help="show the GUI for a replay or the simulated operator too")
    p.add_argument(
        "--engine",
        default=None,
        help="physics engine of the world: pybullet or mujoco (headless: a replay or the simulated operator; "
        "default: a replay's recorded engine, else pybullet)",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="pace a replay or the simulated operator to the wall clock (live input always is)",
    )
    p.add_argument("--gamepad-index", type=int, default=0, help="which joystick pygame opens (default 0)")
    p.add_argument(
        "--operator-seed", type=int, default=None, help="seed of the simulated operator (default: the attempt's seed)"
    )
    p.add_argument("--operator-speed", type=float, default=1.0, help="pace of the simulated operator (default 1)")
    p.add_argument("--screenshot", metavar="PNG", default=None, help="save a screenshot of the first attempt")
    p.add_argument(
        "--screenshot-at",
        type=float,
        default=None,
        metavar="S",
        help="seconds into the attempt for the screenshot (default: at its end)",
    )
    p.add_argument(
        "--db",
        metavar="URL",
        default=None,
        help="SQLAlchemy database URL (default: $COGSKILLS_DB or sqlite:///./cogskills.db)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="also write each demonstration as .npz with its monitor readings (.json)",
    )
    p.add_argument("--no-register", action="store_true", help="do not store the demonstrations in the memory")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace existing recordings (--record) and .npz/.json files of the same names in --out",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the result as one JSON object on the last line of stdout (this command always does)",
    )


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``teleop valve`` and ``teleop pick``."""
    p = sub.add_parser(
        "teleop",
        help="demonstrate a task yourself (gamepad or keyboard) and store it",
        description="Teleoperate the I-AUV in the PyBullet world with a gamepad or the keyboard, "
        "watching the monitor (distance, contact and force, phase, current level); "
        "each attempt becomes a labelled demonstration in the skill memory.  A recorded input "
        "script replays in either engine's world (--engine mujoco: headless).",
    )
    ts = p.add_subparsers(dest="world", metavar="WORLD")
    v = ts.add_parser(
        "valve",
        help="turn a valve of the panel, under a water current",
        description="Valve turning (Carrera et al.): the current is estimated by station "
        "keeping before each attempt, then the pilot takes over.",
    )
    v.add_argument("--current", default=None, help="current level: none, moderate or high (default none)")
    v.add_argument("--valve", type=int, default=None, help="valve index 0-3 (default 1)")
    _common(v)
    v.set_defaults(func=_cmd, task="valve")
    k = ts.add_parser(
        "pick",
        help="pick up a box, stone or vessel (the vehicle held)",
        description="Pick-up or push with the jaw, the vehicle held at a fixed pose (Santos et al.).",
    )
    k.add_argument("--object", default=None, help="box, stone or vessel (default box)")
    k.add_argument("--grasp", default=None, help="top, lateral or front (default top)")
    k.add_argument("--action", default=None, help="pick-up or push (default pick-up)")
    _common(k)
    k.set_defaults(func=_cmd, task="pick")
    p.set_defaults(func=lambda args: _no_world(p))


def _no_world(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


# --------------------------------------------------------------------------- worlds
def _world_options(args: argparse.Namespace, header: dict[str, Any] | None, where: str) -> tuple[int, dict[str, Any]]:
    """World seed and options: the script's header, the command line where it is silent."""
    given = {k: getattr(args, k) for k in _WORLD_ARGS[args.task] if getattr(args, k) is not None}
    if args.seed is not None:
        given["seed"] = args.seed
    world = dict((header or {}).get("world", {}))
    if header is not None:
        if header.get("task") not in (None, args.task):
            raise ValidationError(
                f"{where} was recorded in the {header.get('task')} world; replay it with "
                f"cogskills teleop {header.get('task')}"
            )
        for k, v in given.items():
            if k in world and world[k] != v:
                raise ValidationError(
                    f"--{k.replace('_', '-')} {v} differs from the recording's {k} {world[k]!r} "
                    f"({where}); leave it out to replay the recorded world"
                )
    world = {**given, **world} if header is not None else given
    seed = _seed(world.pop("seed", 0), "the world seed", where)
    if args.task == "valve":
        from cogskills.labels import REGIMES

        REGIMES.check(world.setdefault("current", "none"))
        valve = world.setdefault("valve", 1)
        if isinstance(valve, bool) or not isinstance(valve, int) or not 0 <= valve <= 3:
            raise ValidationError(f"Expected --valve between 0 and 3, got {valve!r}")
    else:
        from cogskills.labels import ACTIONS, GRASPS, OBJECTS

        OBJECTS.check(world.setdefault("object", "box"))
        GRASPS.check(world.setdefault("grasp", "top"))
        action = world.setdefault("action", "pick-up")
        if action not in ("pick-up", "push"):
            ACTIONS.check(action)
            raise ValidationError(f"teleop pick does actions pick-up or push, got {action!r}")
    return seed, world


def _display() -> bool:
    from scenarios._bullet import display_available

    return bool(display_available())


def _engine(args: argparse.Namespace, engine: Any, where: str) -> str:
    """The world's physics engine for ``args.task``, checked (from ``--engine`` or a script's header)."""
    from ._cli import _check_engine

    engine = _check_engine(engine, args.task, where)
    if args.gui and engine != "pybullet":
        raise ValidationError(f"--gui: the {engine} {args.task} world is headless; leave out --gui")
    return str(engine)


def _seed(value: Any, what: str, where: str) -> int:
    """``value`` as a world seed, or a ValidationError naming it and where it came from."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValidationError(f"{what} must be an integer, got {value!r} ({where})")
    return check_seed(f"{what} ({where})", value)


def _device(args: argparse.Namespace, seed: int) -> Any:
    from .teleop import Gamepad, Keyboard, SimulatedOperator

    if args.input == "gamepad":
        return Gamepad(args.gamepad_index)
    if args.input == "keyboard":
        return Keyboard()
    return SimulatedOperator(seed if args.operator_seed is None else args.operator_seed, speed=args.operator_speed)


def _record_path(base: str, i: int) -> Path:
    p = Path(base)
    return p if i == 0 else p.with_name(f"{p.stem}_{i}{p.suffix or '.jsonl'}")


# --------------------------------------------------------------------------- command
def _jobs(args: argparse.Namespace) -> tuple[list[tuple[int, int, dict[str, Any], Any, Path | None]], bool]:
    """The attempts to run and whether the GUI opens (every replayed script and seed is checked here).

    Each job is ``(world seed, attempt seed, world options, device or None, record path)``.
    """
    from .teleop import ScriptedInput

    jobs: list[tuple[int, int, dict[str, Any], Any, Path | None]] = []
    if args.replay:
        for path in args.replay:
            dev = ScriptedInput.from_file(path)
            seed, world = _world_options(args, dev.header, path)
            world["engine"] = _engine(args, args.engine or dev.header.get("engine") or "pybullet", path)
            attempt_seed = _seed(dev.header.get("attempt_seed", seed), "the header's attempt_seed", path)
            jobs.append((seed, attempt_seed, world, dev, None))
        gui = args.gui
    else:
        if args.engine not in (None, "pybullet") and args.input in ("gamepad", "keyboard"):
            raise ValidationError(
                f"--input {args.input} drives the PyBullet GUI; the {args.engine} world is headless: use "
                f"--replay FILE or --input simulated with --engine {args.engine}, or leave out --engine"
            )
        if args.input in ("gamepad", "keyboard"):
            from scenarios._bullet import display_available

            if not display_available():
                raise ValidationError(
                    f"--input {args.input} needs a display for the PyBullet GUI and none was found; set DISPLAY "
                    f"(or run under Xvfb), or use --replay FILE or --input simulated"
                )
        seed, world = _world_options(args, None, "the command line")
        world["engine"] = _engine(args, args.engine or "pybullet", "the command line")
        _seed(seed + args.attempts - 1, "--seed plus --attempts - 1", "the command line")
        if args.operator_seed is not None:
            _seed(args.operator_seed, "--operator-seed", "the command line")
        for i in range(args.attempts):
            jobs.append((seed, seed + i, world, None, _record_path(args.record, i) if args.record else None))
        gui = args.gui or args.input in ("gamepad", "keyboard")
    return jobs, gui


def _cmd(args: argparse.Namespace) -> int:
    from .teleop import InputRecorder, TeleopSession

    if args.time_limit is not None and not args.time_limit > 0:
        raise ValidationError(f"Expected a positive --time-limit in s, got {args.time_limit}")
    if args.replay and args.record:
        raise ValidationError("--record writes a live input; a replay already is a recording (leave one out)")
    check_count("--attempts", args.attempts, MAX_REPEATS, "MAX_REPEATS")
    if args.seed is not None:
        check_seed("--seed", args.seed, span=args.attempts)
    if not args.no_register:
        check_db_url(args, store=True)  # an in-memory or read-only URL would keep nothing
    # every input is checked before any world is built: bad input stores nothing
    jobs, gui = _jobs(args)
    _check_outputs(args, jobs)
    if args.screenshot and jobs[0][2]["engine"] != "pybullet" and not (os.environ.get("MUJOCO_GL") or _display()):
        raise ValidationError(
            "--screenshot: the mujoco world draws with MuJoCo's renderer, which needs an OpenGL context "
            "on a machine without a display: set MUJOCO_GL=egl (or osmesa)"
        )
    results: list[dict[str, Any]] = []
    done: list[tuple[Any, int, int, Path | None]] = []
    memory = None
    if not args.no_register:
        memory = open_memory(args)
    session: Any = None
    session_key: Any = None
    try:
        for n, (seed, attempt_seed, world, dev, record) in enumerate(jobs):
            key = (seed, sorted(world.items()))
            if session is None or session_key != key:
                if session is not None:
                    session.close()
                session = TeleopSession(
                    args.task, seed=seed, gui=gui, operator=args.operator, time_limit=args.time_limit, **world
                )
                session_key = key
            device = dev if dev is not None else _device(args, attempt_seed)
            if record is not None:
                header = {**session.header(), "attempt_seed": attempt_seed}
                device = InputRecorder(device, record, header, overwrite=args.force)
            realtime = args.realtime or (dev is None and args.input in ("gamepad", "keyboard"))
            attempt = session.run(
                device,
                seed=attempt_seed,
                realtime=realtime,
                screenshot=args.screenshot if n == 0 else None,
                screenshot_at=args.screenshot_at,
            )
            if args.replay:  # a batch of replays is stored whole, after the last one ran
                done.append((attempt, n, attempt_seed, record))
            else:  # a person's attempt is kept as soon as it ends
                results.append(_store(args, attempt, memory, n, attempt_seed, record))
        for attempt, n, attempt_seed, record in done:
            results.append(_store(args, attempt, memory, n, attempt_seed, record))
    finally:
        if session is not None:
            session.close()
        if memory is not None:
            memory.close()
    out = {
        "attempts": len(results),
        "kept": sum(r["kept"] for r in results),
        "successes": sum(r["success"] for r in results),
        "results": results,
    }
    print_json(out)
    return 0


def _store(
    args: argparse.Namespace, attempt: Any, memory: Any, n: int, seed: int, record: Path | None
) -> dict[str, Any]:
    demo = attempt.demonstration
    res: dict[str, Any] = {
        "seed": seed,
        "reason": attempt.reason,
        "success": bool(attempt.success),
        "kept": attempt.kept,
        "samples": demo.n_samples,
        "duration": demo.duration,
        "phases": [p for p in (ph.value for ph in Phase) if (demo.phase == p).any()],
        "monitor": attempt.summary,
    }
    if record is not None:
        res["recording"] = str(record)
    if attempt.screenshot is not None:
        res["screenshot"] = str(attempt.screenshot)
    if not attempt.kept:
        return res
    if args.out:
        from cogskills._atomic import looks_like_output, staged_dir, write_text
        from cogskills.io import save_npz

        folder = Path(args.out)
        names = _out_names(args.task, seed, n)
        readings = {k: v.tolist() for k, v in attempt.monitor.items()}
        with staged_dir(folder, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out") as tmp:
            save_npz(tmp / names[0], demo)
            write_text(tmp / names[1], json.dumps(_nan_free(readings), allow_nan=False))
        res["files"] = [str(folder / name) for name in names]
    if memory is not None:
        reg = memory.register([demo])
        res["registered"] = {"ids": list(reg.ids), "new": len(reg.new), "duplicates": len(reg.duplicates)}
    return res


def _out_names(task: str, seed: int, n: int) -> tuple[str, str]:
    stem = f"teleop_{task}_{seed:04d}_{n:02d}"
    return f"{stem}.npz", f"{stem}_monitor.json"


def _check_outputs(args: argparse.Namespace, jobs: Sequence[tuple[int, int, dict[str, Any], Any, Path | None]]) -> None:
    """Refuse every recording and --out file that may not be written, before any world is built."""
    from cogskills._atomic import check_destination, is_png_file, looks_like_output

    from .teleop import is_script_file

    if args.screenshot:
        check_destination(
            args.screenshot, overwrite=args.force, is_ours=is_png_file, flag="--screenshot", what="a PNG image"
        )
    for n, (_, attempt_seed, _, _, record) in enumerate(jobs):
        if record is not None:
            check_destination(
                record, overwrite=args.force, is_ours=is_script_file, flag="--record", what="an input script"
            )
        if args.out:
            folder = check_destination(args.out, kind="folder", merge=True, flag="--out")
            for name in _out_names(args.task, attempt_seed, n):
                check_destination(folder / name, overwrite=args.force, is_ours=looks_like_output, flag="--out")


def _nan_free(d: dict[str, list[Any]]) -> dict[str, list[Any]]:
    return {k: [None if isinstance(x, float) and x != x else x for x in v] for k, v in d.items()}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m missions._teleop_cli teleop ...``: the command on its own (exit 2 on bad input)."""
    parser = argparse.ArgumentParser(prog="cogskills")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_commands(sub)
    add_global_options(parser)
    args = parser.parse_args(argv)
    args.verbose = verbosity(args)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2), format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except ValidationError as exc:
        print(f"cogskills {args.command}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
