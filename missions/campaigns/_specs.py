"""Episode specs of the two campaigns and the sizes of the whole loop.

Valve (Carrera et al., OCEANS 2015, §V, Table I): per seed, four valves x
three turns x three current levels (none, moderate, high) = 36 attempts, run
once with the p-DMP learnt from calm and high-current demonstrations and once
with the single-strategy baseline (one DMP from calm demonstrations only), in
the same worlds (same seeds).  Pick (Santos et al., 2013, §V): every
demonstrated (action, object, grasp) cell and cells left empty on purpose,
which the memory answers by fallback.

A spec is a JSON-able dict; the world seed of an episode is a pure function of
its place in the protocol, so any backend meets the same worlds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from cogskills._limits import MAX_SEED, MAX_SEEDS
from cogskills.labels import ACTIONS, GRASPS, OBJECTS, REGIMES
from cogskills.validation import ValidationError

__all__ = [
    "CONTEXT_MODES",
    "PICK_SWAPPED",
    "DEVELOPMENT_SEEDS",
    "EVALUATION_SEED0",
    "MAX_SEEDS",
    "PICK_DEMONSTRATED",
    "PICK_EMPTY",
    "SCALES",
    "STRATEGY_KIND",
    "VALVE_LEVELS",
    "parse_seeds",
    "pick_specs",
    "resolve_scale",
    "valve_specs",
    "valve_switching_specs",
]

VALVE_LEVELS = ("none", "moderate", "high")
#: cells (action, object, grasp) the pipeline demonstrates
PICK_DEMONSTRATED: tuple[tuple[str, str, str], ...] = (
    ("pick-up", "box", "top"),
    ("pick-up", "stone", "top"),
    ("pick-up", "vessel", "top"),
    ("pick-up", "box", "lateral"),
    ("pick-up", "stone", "lateral"),
    ("pick-up", "box", "front"),
    ("pick-up", "vessel", "front"),
    ("push", "box", "front"),
    ("push", "stone", "front"),
)
#: cells left empty on purpose: each shares action, grasp and phase with a demonstrated cell
PICK_EMPTY: tuple[tuple[str, str, str], ...] = (
    ("pick-up", "vessel", "lateral"),
    ("pick-up", "stone", "front"),
    ("push", "vessel", "front"),
)
#: swapped-object cells (action, object in the world, grasp, the object believed there): the
#: operator's belief comes from the demonstrations of the neighbourhood, the world holds another
#: object; the robot must notice it and probe the right leaf
PICK_SWAPPED: tuple[tuple[str, str, str, str], ...] = (
    ("pick-up", "stone", "top", "box"),
    ("pick-up", "box", "lateral", "stone"),
    ("push", "stone", "front", "box"),
)
#: how an episode's executor gets its context: inferred by the robot (the default) or given
#: from the spec (the ablation)
CONTEXT_MODES = ("inferred", "given")
#: valve strategies: the model kind the executor loads and its influence mode (None: the stored model's).
#: ``pdmp`` blends the calm and high-current groups (Carrera et al. eqs. 9-12), ``blend`` does so with
#: inverse-square influences, ``single`` is one DMP from calm demonstrations (the baseline)
STRATEGY_KIND: dict[str, tuple[str, str | None]] = {
    "pdmp": ("pdmp", None),
    "blend": ("pdmp", "inverse_square"),
    "single": ("dmp", None),
}
#: seeds for tuning and tests: every choice of the executor, the trainers and the worlds was made on these
DEVELOPMENT_SEEDS = range(0, 1000)
#: first evaluation seed: reported figures use seeds from here on, never used while developing
EVALUATION_SEED0 = 10_000

#: sizes of the whole loop: "full" (the README's command) and "quick" (``--quick``); ``scenes``
#: (optional in a custom scale): scene demonstrations per action, labelled scenes of the tracks'
#: classifier and open scenes run per action; ``engines`` (optional): one episode on MuJoCo
SCALES: dict[str, dict[str, Any]] = {
    "full": {
        "valve_per_level": 8,
        "pick_per_cell": 4,
        "seeds": 2,
        "turns": 3,
        "pick_attempts": 3,
        "valves": (0, 1, 2, 3),
        "held_out": 2,
        "cells": PICK_DEMONSTRATED,
        "empty": PICK_EMPTY,
        "scenes": {"demos": {"pick-up": 40, "push": 30}, "track_scenes": 20, "runs": {"pick-up": 8, "push": 4}},
        "engines": True,
    },
    "quick": {
        "valve_per_level": 5,
        "pick_per_cell": 3,
        "seeds": 1,
        "turns": 1,
        "pick_attempts": 1,
        "valves": (0, 1, 2, 3),
        "held_out": 1,
        "cells": PICK_DEMONSTRATED,
        "empty": PICK_EMPTY,
        "scenes": {"demos": {"pick-up": 12, "push": 8}, "track_scenes": 8, "runs": {"pick-up": 2, "push": 1}},
        "engines": True,
    },
}
#: keys a custom scale may leave out (no levels: all three; no scenes, no engines: not run)
_OPTIONAL_KEYS = frozenset({"levels", "scenes", "engines"})
_SCALE_KEYS = frozenset(SCALES["full"]) | _OPTIONAL_KEYS


def resolve_scale(scale: str | Mapping[str, Any]) -> dict[str, Any]:
    """The settings of a named scale (see :data:`SCALES`) or a complete custom mapping."""
    if isinstance(scale, str):
        if scale not in SCALES:
            raise ValidationError(f"unknown scale {scale!r}; expected one of {', '.join(SCALES)}")
        return dict(SCALES[scale])
    cfg = dict(scale)
    missing = sorted(set(SCALES["full"]) - set(cfg) - _OPTIONAL_KEYS)
    unknown = sorted(set(cfg) - _SCALE_KEYS)
    if missing or unknown:
        raise ValidationError(
            f"scale mapping: missing keys {missing}, unknown keys {unknown}; "
            f"give every key of SCALES['full'] (optionally without {', '.join(sorted(_OPTIONAL_KEYS))})"
        )
    return cfg


def _named(limit: int) -> str:
    return " (MAX_SEEDS)" if limit == MAX_SEEDS else ""


def parse_seeds(text: str, name: str = "--seeds", limit: int = MAX_SEEDS) -> list[int]:
    """``"0,1,2"`` or ``"0-4"`` as a list of non-negative seeds (at most ``limit`` of them)."""
    text = text.strip()
    try:
        if "-" in text and "," not in text:
            a, b = (int(v) for v in text.split("-"))
            if b < a:
                raise ValidationError(f"{name} range {text!r} is reversed; write the lower seed first, e.g. {b}-{a}")
            if b - a + 1 > limit:
                raise ValidationError(
                    f"{name} {text!r} asks for {b - a + 1} seeds; at most {limit} per run{_named(limit)}"
                )
            if a < 0 or b > MAX_SEED:
                raise ValidationError(f"{name} {text!r}: seeds go from 0 to {MAX_SEED} (MAX_SEED)")
            return list(range(a, b + 1))
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValidationError:
        raise
    except ValueError:
        raise ValidationError(f"{name} must look like 0,1,2 or 0-4, got {text!r}") from None
    if not seeds:
        raise ValidationError(f"{name} is empty; give seeds like 0,1,2 or 0-4")
    if any(s < 0 for s in seeds):
        raise ValidationError(f"{name} must be non-negative, got {text!r}")
    if max(seeds) > MAX_SEED:
        raise ValidationError(f"{name} {text!r} goes over the limit of {MAX_SEED} (MAX_SEED)")
    if len(seeds) > limit:
        raise ValidationError(f"{name} lists {len(seeds)} seeds; at most {limit} per run{_named(limit)}")
    return seeds


def valve_specs(
    seeds: Sequence[int],
    strategies: Sequence[str] = ("pdmp", "single"),
    valves: Sequence[int] = (0, 1, 2, 3),
    turns: int = 3,
    levels: Sequence[str] = VALVE_LEVELS,
    reach_mode: str = "guarded",
    context: str = "inferred",
) -> list[dict[str, Any]]:
    """The valve protocol's episodes: seed x level x valve x turn, for each strategy.

    The world seed of an attempt depends on (seed, level, valve, turn) only,
    so both strategies (and both reach modes) meet the same worlds.
    ``reach_mode`` is the executor's (:class:`~cogskills.execution.ExecutorConfig`):
    ``"guarded"`` (the default) or ``"dmp"`` (the reach DMP reproduced as the
    papers do, for the ablation).  ``context`` is how the executor gets the object and
    the grasp: ``"inferred"`` (the mission goal only, the default) or ``"given"`` (the
    ablation: the spec's valve and front grasp).
    """
    _check_context(context)
    for s in strategies:
        if s not in STRATEGY_KIND:
            raise ValidationError(f"unknown strategy {s!r}; expected one of {', '.join(STRATEGY_KIND)}")
    if reach_mode not in ("guarded", "dmp"):
        raise ValidationError(f"unknown reach_mode {reach_mode!r}; expected guarded or dmp")
    for lv in levels:
        REGIMES.check(lv)
    for v in valves:
        if not 0 <= int(v) <= 3:
            raise ValidationError(f"valve index {v!r} out of range; the panel holds valves 0-3")
    if turns < 1:
        raise ValidationError(f"Expected turns >= 1, got {turns!r}")
    out = []
    for seed in seeds:
        for li, lv in enumerate(levels):
            for v in valves:
                for k in range(turns):
                    world_seed = int(10_000 + 1000 * int(seed) + 100 * li + 10 * int(v) + k)
                    for s in strategies:
                        out.append(
                            {
                                "task": "valve",
                                "seed": int(seed),
                                "level": lv,
                                "valve": int(v),
                                "turn": k,
                                "strategy": s,
                                "world_seed": world_seed,
                                "reach_mode": reach_mode,
                                "context": context,
                            }
                        )
    return out


def _check_context(context: str) -> None:
    if context not in CONTEXT_MODES:
        raise ValidationError(f"unknown context {context!r}; expected one of {', '.join(CONTEXT_MODES)}")


def pick_specs(
    seeds: Sequence[int],
    cells: Iterable[tuple[str, str, str]] | None = None,
    attempts: int = 3,
    demonstrated: Iterable[tuple[str, str, str]] = PICK_DEMONSTRATED,
    context: str = "inferred",
    swapped: Iterable[tuple[str, str, str, str]] = (),
) -> list[dict[str, Any]]:
    """Pick episodes: every cell (demonstrated and empty ones by default) x attempts x seed.

    A cell not in ``demonstrated`` is flagged ``fallback_cell`` (the memory must answer
    it from a neighbouring leaf).  ``context``: ``"inferred"`` (the executor is given the
    action only, the default) or ``"given"`` (object and grasp from the spec, the
    ablation).  ``swapped`` adds swapped-object cells (see :data:`PICK_SWAPPED`): the
    world holds ``object``, the operator believes ``believed_object`` (what a given
    context passes), flagged ``swapped``; their world seeds are their own.
    """
    _check_context(context)
    if attempts < 1:
        raise ValidationError(f"Expected attempts >= 1, got {attempts!r}")
    grid: list[tuple[str, ...]] = [*PICK_DEMONSTRATED, *PICK_EMPTY] if cells is None else [tuple(c) for c in cells]
    for cell in grid:
        if len(cell) != 3:
            raise ValidationError(f"a pick cell is (action, object, grasp), got {cell!r}")
        ACTIONS.check(cell[0])
        OBJECTS.check(cell[1])
        GRASPS.check(cell[2])
    shown = {tuple(c) for c in demonstrated}
    out = []

    def spec(seed: int, a: str, o: str, g: str, k: int, world_seed: int) -> dict[str, Any]:
        return {
            "task": "pick",
            "seed": int(seed),
            "action": a,
            "object": o,
            "grasp": g,
            "attempt": k,
            "world_seed": int(world_seed),
            "fallback_cell": (a, o, g) not in shown,
            "context": context,
        }

    for seed in seeds:
        for ci, (a, o, g) in enumerate(grid):
            for k in range(attempts):
                out.append(spec(seed, a, o, g, k, 50_000 + 1000 * int(seed) + 10 * ci + k))
        for ci, (a, o, g, believed) in enumerate(swapped):
            OBJECTS.check(o)
            OBJECTS.check(believed)
            if o == believed:
                raise ValidationError(f"swapped cell {(a, o, g, believed)} believes the object it holds; swap it")
            for k in range(attempts):
                world_seed = 70_000 + 1000 * int(seed) + 10 * ci + k
                out.append({**spec(seed, a, o, g, k, world_seed), "swapped": True, "believed_object": believed})
    return out


#: the current switches during the attempt: none -> high and high -> none at the start of the reach
SWITCHES = ("none>high", "high>none")


def valve_switching_specs(
    seeds: Sequence[int], valves: Sequence[int] = (0, 1, 2, 3), turns: int = 1
) -> list[dict[str, Any]]:
    """The switching-current cell: the p-DMP with its parameter estimated once or followed online.

    Per seed, valve, turn and switch (``SWITCHES``) one world, run with the
    current estimated once before the attempt (``"once"``) and followed during
    it (``"online"``); the world seed depends on (seed, switch, valve, turn) only.
    """
    if turns < 1:
        raise ValidationError(f"Expected turns >= 1, got {turns!r}")
    out = []
    for seed in seeds:
        for si, sw in enumerate(SWITCHES):
            for v in valves:
                if not 0 <= int(v) <= 3:
                    raise ValidationError(f"valve index {v!r} out of range; the panel holds valves 0-3")
                for k in range(turns):
                    world_seed = int(20_000 + 1000 * int(seed) + 100 * si + 10 * int(v) + k)
                    for est in ("online", "once"):
                        out.append(
                            {
                                "task": "valve",
                                "seed": int(seed),
                                "level": sw.split(">")[0],
                                "switch": sw,
                                "estimate": est,
                                "valve": int(v),
                                "turn": k,
                                "strategy": "pdmp",
                                "world_seed": world_seed,
                                "reach_mode": "guarded",
                            }
                        )
    return out
