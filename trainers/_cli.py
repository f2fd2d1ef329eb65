"""``cogskills train``: fit and store every model the executor needs (entry point of ``cogskills.commands``)."""

from __future__ import annotations

import argparse

from cogskills.cli._memory import add_db_argument, open_memory
from cogskills.cli._output import JSON_HELP, print_json
from cogskills.progress import bar

__all__ = ["add_commands"]


def _cmd_train(args: argparse.Namespace) -> int:
    from . import train

    enabled = False if args.no_progress else None
    with open_memory(args, create=False) as memory:
        rep = train(memory, random_state=args.seed, progress=lambda jobs: bar(jobs, desc="train", enabled=enabled))
    kinds: dict[str, int] = {}
    for m in rep.models:
        kinds[m["kind"]] = kinds.get(m["kind"], 0) + 1
    if args.json:
        print_json(rep.to_json())
    else:
        print(
            f"trained generation {rep.generation} from {rep.n_demos} demonstrations: "
            + ", ".join(f"{v} {k}" for k, v in sorted(kinds.items()))
            + (f"; skipped {len(rep.skipped)} leaves" if rep.skipped else "")
        )
    return 0


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``cogskills train``."""
    p = sub.add_parser(
        "train",
        help="fit and store every model the executor needs",
        description="From the demonstrations in the memory: interpretation networks, one GMM "
        "per leaf, the valve p-DMP and single-strategy DMP; metrics beside each model.",
    )
    add_db_argument(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the EM initialisations (default 0)")
    p.add_argument("--json", action="store_true", help=JSON_HELP)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_cmd_train)
