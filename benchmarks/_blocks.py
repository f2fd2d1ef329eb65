"""The record of evaluation blocks: each block of evaluation seeds is measured once.

An *evaluation block* is a range of world seeds at or above
``missions.campaigns.EVALUATION_SEED0`` (10 000) from which a benchmark reports
figures: a block of ``BLOCK_SIZE`` seeds starting at the benchmark's first seed
(the seeds a benchmark derives from it, such as held-out streams recorded from
``first * 10 000``, belong to the block too).  ``benchmarks/evaluation_blocks.json``
records every block measured, with the command, the commit, the date and the
figures.  A benchmark asked for a block already in the record refuses, unless
``--in-sample``, which marks its JSON ``"in_sample": true``; without
``--first-seed`` a benchmark takes the first block after every recorded one, so
each new report of figures is measured on a fresh block.  Development seeds
(below 10 000) are not blocks: a run on them is neither checked nor recorded.

The record's path is ``$COGSKILLS_EVALUATION_BLOCKS`` when set (the tests point
it at a temporary file), else the file beside this module.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: seeds per evaluation block
BLOCK_SIZE = 100
#: the first evaluation seed (``missions.campaigns.EVALUATION_SEED0``; kept here so the record
#: reads without importing the worlds)
EVALUATION_SEED0 = 10_000
_DEFAULT = Path(__file__).resolve().with_name("evaluation_blocks.json")


def record_path() -> Path:
    """Where the record lives (``$COGSKILLS_EVALUATION_BLOCKS`` or ``benchmarks/evaluation_blocks.json``)."""
    env = os.environ.get("COGSKILLS_EVALUATION_BLOCKS")
    return Path(env) if env else _DEFAULT


def load_record(path: Path | None = None) -> list[dict[str, Any]]:
    """The recorded blocks (an empty list when there is no record yet)."""
    path = record_path() if path is None else path
    if path.is_symlink():
        raise SystemExit(f"{path}: the record of evaluation blocks is a symbolic link; give the file itself")
    if not path.exists():
        return []
    data = json.loads(path.read_text(encoding="utf-8"))
    blocks = data.get("blocks") if isinstance(data, dict) else None
    if not isinstance(blocks, list) or not all(
        isinstance(b, dict) and isinstance(b.get("first"), int) and isinstance(b.get("last"), int) for b in blocks
    ):
        raise SystemExit(
            f"{path}: not a record of evaluation blocks (expected {{'blocks': [{{'first', 'last', ...}}]}})"
        )
    return blocks


def next_free(path: Path | None = None) -> int:
    """The first seed of the first block after every recorded one (``EVALUATION_SEED0`` on an empty record)."""
    last = max((int(b["last"]) for b in load_record(path)), default=EVALUATION_SEED0 - 1)
    first = max(last + 1, EVALUATION_SEED0)
    return EVALUATION_SEED0 + -(-(first - EVALUATION_SEED0) // BLOCK_SIZE) * BLOCK_SIZE


@dataclass
class Block:
    """One benchmark run's block: ``first`` to ``last`` (inclusive), and whether it was used before."""

    benchmark: str
    first: int
    last: int
    evaluation: bool
    in_sample: bool

    def as_json(self) -> dict[str, Any]:
        """What the benchmark's JSON says of its seeds."""
        return {
            "evaluation_block": [self.first, self.last] if self.evaluation else None,
            "in_sample": self.in_sample,
        }


def claim(
    benchmark: str,
    first: int | None,
    seeds: Sequence[int] = (),
    *,
    in_sample: bool = False,
    size: int = BLOCK_SIZE,
    path: Path | None = None,
) -> Block:
    """The block a run measures on; refuses (exit 2, one line) a block already recorded, unless ``in_sample``.

    Parameters
    ----------
    benchmark : str
        The benchmark's name (its script's stem).
    first : int or None
        ``--first-seed``; None takes :func:`next_free`.
    seeds : sequence of int
        Every world seed the run uses directly; all must lie in the block.
    in_sample : bool
        Measure on a block already used, and say so (``"in_sample": true``).
    size : int
        Seeds in the block (``BLOCK_SIZE``; a benchmark whose seeds are laid out
        wider, such as 50 per cell, names its own).
    """
    s0 = next_free(path) if first is None else int(first)
    if s0 < EVALUATION_SEED0:
        return Block(benchmark, s0, s0, evaluation=False, in_sample=False)
    last = s0 + size - 1
    outside = [s for s in seeds if not s0 <= s <= last]
    if outside:
        raise SystemExit(
            f"{benchmark}: seeds {outside[:3]} lie outside the evaluation block {s0}-{last}; "
            f"ask for fewer seeds (this block is {size} wide)"
        )
    used = [b for b in load_record(path) if b["first"] <= last and s0 <= b["last"]]
    if used and not in_sample:
        b = used[0]
        raise SystemExit(
            f"{benchmark}: the evaluation block {s0}-{last} was measured already "
            f"({b.get('benchmark', '?')}, {b.get('date', '?')}); leave out --first-seed for the next "
            f"fresh block ({next_free(path)}) or pass --in-sample to measure it again as in-sample"
        )
    return Block(benchmark, s0, last, evaluation=True, in_sample=bool(used))


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def record(
    block: Block, figures: Mapping[str, Any], argv: Sequence[str] | None = None, *, path: Path | None = None
) -> None:
    """Add the measured block to the record (a development run is not recorded).

    The record is written beside its place and renamed into it (never through a link).
    """
    if not block.evaluation:
        return
    from cogskills._atomic import write_text

    path = record_path() if path is None else path
    blocks = load_record(path)
    blocks.append(
        {
            "benchmark": block.benchmark,
            "first": block.first,
            "last": block.last,
            "in_sample": block.in_sample,
            "command": " ".join([Path(sys.argv[0]).name, *(sys.argv[1:] if argv is None else argv)]),
            "commit": _commit(),
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "figures": dict(figures),
        }
    )
    blocks.sort(key=lambda b: (b["first"], b.get("date", "")))
    text = json.dumps({"block_size": BLOCK_SIZE, "blocks": blocks}, indent=1, allow_nan=False, default=str) + "\n"
    write_text(path, text, overwrite=True, is_ours=lambda p: True)
