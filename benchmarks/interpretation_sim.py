#!/usr/bin/env python3
"""Benchmark: interpretation precision on held-out simulated pick streams.

Records seeded expert streams (``scenarios.expert_pick.record_pick``) for
every valid (action, object, grasp) cell of the pick world (pick-up x 3
objects x 3 grasps, push x 3 objects x {front, lateral}): ``--train``
attempts per cell from training seeds and ``--test`` attempts from disjoint
held-out seeds.  Fits the robot's own network on the training streams (the
campaign network the trainers store and the executor runs:
:func:`trainers.campaign_network_options`, with the sensed extras the streams
carry: the detected object, its measured size, the jaw opening, the F/T load)
and reports, on the held-out streams, the precision per variable (Santos
Table II): action, object and grasp per frame, phase after the forward filter.
Beside it, under ``library_default``, the same for
:class:`cogskills.interpretation.InterpretationNetwork` with the library's
defaults (Θ, F, d, c only).  Recording runs on ``--workers`` processes.  The
last line is JSON::

    {"precision": {"action":.., "object":.., "grasp":.., "phase_filtered":..},
     "precision_per_frame": {..}, "precision_filtered": {..},
     "precision_per_family": {"pick-up": {"per_frame": {..}, "filtered": {..}, "left_out": [..], "frames": ..},
                              "push": {..}},
     "network": "campaign", "n_train": .., "n_test": .., "test_seed": .., ...,
     "library_default": {"precision": .., "precision_filtered": .., ...}}

    .venv/bin/python benchmarks/interpretation_sim.py [--train 6] [--test 4] [--cache DIR]
        [--first-seed N | --dev]

The held-out worlds of a run are its own: the run claims an evaluation block
(``benchmarks/_blocks.py``: ``--first-seed``, by default the next fresh one) and
records its held-out streams from :func:`held_out_seed` of the block's first seed
(``first * 10 000``: cell i, attempt k at ``first * 10 000 + 50 i + k``, seeds that
belong to the block and that no campaign world, test or development run uses).
``--dev`` (or a ``--first-seed`` below 10 000) measures on the development held-out
seeds :data:`DEV_TEST_SEED` instead: nothing is claimed or recorded.

Beside the pooled figures, ``precision_per_family`` scores each task family
(``pick-up``, ``push``) apart, interpreted with the action given as the executor
has it; a variable whose labels show one state in the family is left out
(:func:`cogskills.reports.family_precision`).

``--cache DIR`` keeps the recorded streams as NPZ files in DIR and reuses
them on the next run (same seeds give the same streams).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

warnings.filterwarnings("ignore", category=FutureWarning)

#: every cell the pick expert can demonstrate (a push with a top grasp is refused)
CELLS = tuple(
    [("pick-up", o, g) for o in ("box", "stone", "vessel") for g in ("top", "lateral", "front")]
    + [("push", o, g) for o in ("box", "stone", "vessel") for g in ("front", "lateral")]
)
TRAIN_SEED = 100  # cell i, attempt k: world seed TRAIN_SEED + 50 i + k
#: the held-out seeds the first measurements used (50 000 + 50 i + k): pick worlds the development
#: campaigns and the pick skill's tests also ran, recorded as spent (in-sample) in
#: evaluation_blocks.json; no run measures on them any more (see :func:`held_out_seed`)
TEST_SEED = 50_000
#: held-out seeds for tuning and tests: development seeds, disjoint from the training seeds
#: while a cell has at most 25 training attempts (cell i, attempt k: DEV_TEST_SEED + 50 i + k)
DEV_TEST_SEED = TRAIN_SEED + 25
#: an evaluation block's held-out streams start at its first seed times this
HELD_OUT_FACTOR = 10_000


def held_out_seed(first: int) -> int:
    """The first held-out seed of a run whose block starts at ``first``.

    An evaluation block (``first`` >= 10 000) gives ``first * HELD_OUT_FACTOR``: worlds of
    the block alone (the campaigns' worlds lie below 10**8, every offset 50 i + k below
    10 000); a development run (``first`` < 10 000) gives :data:`DEV_TEST_SEED`.
    """
    from missions.campaigns import EVALUATION_SEED0

    return int(first) * HELD_OUT_FACTOR if int(first) >= EVALUATION_SEED0 else DEV_TEST_SEED


def _record(job: tuple[str, str, str, int, int, str]) -> list[str]:
    """Record one cell's attempts into ``out`` (NPZ per stream); return the file names."""
    from cogskills.io._npz import save_npz
    from scenarios.expert_pick import record_pick

    a, o, g, n, seed, out = job
    names = []
    for k in range(n):
        p = Path(out) / f"{a}_{o}_{g}_{seed + k}.npz"
        if not p.exists():
            (d,) = record_pick(o, g, 1, seed + k, action=a)
            save_npz(p, d)  # written beside p and renamed into place: a killed run leaves no half file
        names.append(str(p))
    return names


def record(
    cache: Path,
    n_train: int,
    n_test: int,
    workers: int,
    cells: tuple[tuple[str, str, str], ...] = CELLS,
    test_seed: int = DEV_TEST_SEED,
) -> tuple[list, list]:
    """Train and held-out streams of ``cells`` (recorded or read from ``cache``).

    The held-out streams come from ``test_seed`` (:data:`DEV_TEST_SEED`, the development
    seeds, by default; a run's evaluation worlds from :func:`held_out_seed`).
    """
    from cogskills.io import load

    if max(n_train, n_test) > 50:
        raise SystemExit("at most 50 attempts per cell (the seed blocks are 50 wide)")
    layout = range(0, 50 * len(CELLS), 50)  # cell i's seeds start 50 i after the first
    trained = {TRAIN_SEED + c + k for c in layout for k in range(n_train)}
    if trained & {test_seed + c + k for c in layout for k in range(n_test)}:
        raise SystemExit(
            f"the held-out seeds from {test_seed} meet the training seeds ({n_train} per cell from {TRAIN_SEED}); "
            "at most 25 training attempts per cell with the development held-out seeds"
        )
    jobs = []
    for a, o, g in cells:
        i = CELLS.index((a, o, g))  # the seeds of a cell do not depend on which cells run
        jobs.append((a, o, g, n_train, TRAIN_SEED + 50 * i, str(cache / "train")))
        jobs.append((a, o, g, n_test, test_seed + 50 * i, str(cache / "test")))
    (cache / "train").mkdir(parents=True, exist_ok=True)
    (cache / "test").mkdir(parents=True, exist_ok=True)
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            files = list(ex.map(_record, jobs))
    else:
        files = [_record(j) for j in jobs]

    def _load(paths: list[str], a: str, o: str, g: str) -> list:
        out = []
        for p in paths:
            out += load(p, action=a, object=o, grasp=g)
        return out

    train, test = [], []
    for (a, o, g, _, _, out), names in zip(jobs, files):
        (train if Path(out).name == "train" else test).extend(_load(names, a, o, g))
    return train, test


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=6, help="training attempts per cell")
    ap.add_argument("--test", type=int, default=4, help="held-out attempts per cell")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=None, help="directory to keep/reuse the streams")
    ap.add_argument("--markdown", action="store_true", help="also print the confusion tables")
    ap.add_argument(
        "--first-seed",
        type=int,
        default=None,
        help="the evaluation block (default: the next fresh one); held-out seeds from first * 10 000 "
        "(below 10 000: a development run on the development held-out seeds)",
    )
    ap.add_argument(
        "--dev",
        action="store_true",
        help=f"measure on the development held-out seeds (cell i, attempt k: {DEV_TEST_SEED} + 50 i + k); "
        "nothing is claimed or recorded",
    )
    ap.add_argument(
        "--test-seed",
        type=int,
        default=None,
        help="a development run's first held-out seed (below 10 000; cell i, attempt k: this + 50 i + k)",
    )
    ap.add_argument(
        "--in-sample", action="store_true", help="measure on a block already in the record (marked in_sample)"
    )
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _blocks

    if args.test_seed is not None and args.test_seed >= _blocks.EVALUATION_SEED0:
        ap.error("--test-seed takes development seeds only; an evaluation run claims its block with --first-seed")
    dev = args.dev or args.test_seed is not None
    first = DEV_TEST_SEED if dev else args.first_seed
    block = _blocks.claim("interpretation_sim", first, in_sample=args.in_sample)
    test_seed = args.test_seed if args.test_seed is not None else held_out_seed(block.first)

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or Path(tmp)
        train, test = record(cache, args.train, args.test, args.workers, test_seed=test_seed)
    t_rec = time.perf_counter() - t0
    print(
        f"recorded {len(train)} training and {len(test)} held-out streams "
        f"({sum(d.n_samples for d in train)} / {sum(d.n_samples for d in test)} frames) "
        f"in {t_rec:.0f} s"
    )
    out, rep = evaluate(train, test, network="campaign")
    out_lib, rep_lib = evaluate(train, test)
    out_seen, rep_seen = evaluate(train, test, seen_states=True)
    for title, r in (
        ("the robot's network (campaign options, sensed extras)", rep),
        ("library defaults, states: label vocabularies", rep_lib),
        ("library defaults, states: seen in training", rep_seen),
    ):
        print(title)
        print(r.to_table())
        if args.markdown:
            print(r.to_markdown())
    out["record_s"] = round(t_rec, 1)
    out["test_seed"] = test_seed
    keep = ("precision", "precision_per_frame", "precision_filtered", "precision_per_family", "fit_s")
    out["library_default"] = {
        **{k: out_lib[k] for k in keep},
        "seen_states": {k: out_seen[k] for k in keep},
    }
    out.update(block.as_json())
    _blocks.record(block, out, argv)
    print(json.dumps(out))
    return 0


def evaluate(
    train: list,
    test: list,
    seen_states: bool = False,
    options: dict | None = None,
    network: str = "library",
) -> tuple[dict, object]:
    """Fit a network on ``train``; precision on ``test`` (the JSON dict) and the report.

    ``network="campaign"`` fits the robot's own network
    (:func:`trainers.campaign_network_options` of the training streams: the
    campaign's likelihood kinds, the states the streams show, the sensed extras
    they carry); ``"library"`` fits :class:`InterpretationNetwork` with
    ``options`` (the library defaults when omitted; ``trainers.NETWORK_OPTIONS``
    are the campaign networks' likelihood kinds, made for a few streams per cell).

    The network's states are the label vocabularies (the library default,
    what the trainers fit), or with ``seen_states`` those seen in the
    training streams (as ``cogskills report confusion`` does): a vocabulary
    state the pick world never shows (object "valve", action "valve-turn")
    otherwise gets the pooled likelihood and competes with the real ones.
    """
    import numpy as np

    from cogskills.interpretation import InterpretationNetwork, frame_labels
    from cogskills.labels import vocabulary
    from cogskills.reports import confusion_report, family_confusions, family_precision

    seen: dict[str, set] = {}
    for d in train:
        for v, lab in frame_labels(d).items():
            seen.setdefault(v, set()).update(np.unique(lab).tolist())
    states = {v: [s for s in vocabulary(v).values if s in ss] for v, ss in seen.items()}
    if network == "campaign":
        from trainers import campaign_network_options

        kwargs = campaign_network_options(train)
    elif network == "library":
        kwargs = {"states": states if seen_states else None, **(options or {})}
    else:
        raise ValueError(f"network must be 'campaign' or 'library', got {network!r}")
    t1 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        net = InterpretationNetwork(**kwargs).fit(train)
    t_fit = time.perf_counter() - t1
    rep = confusion_report(net, test, source="held-out simulated pick streams")
    pf, fl = rep.precision("per_frame"), rep.precision("filtered")
    conf, frames = family_confusions(net, test)
    per_family = {
        fam: {
            "per_frame": {k: round(v, 4) for k, v in r["per_frame"].items()},
            "filtered": {k: round(v, 4) for k, v in r["filtered"].items()},
            "left_out": r["left_out"],
            "frames": frames[fam],
        }
        for fam, r in family_precision(conf).items()
    }
    out = {
        "precision": {
            "action": round(pf["action"], 4),
            "object": round(pf["object"], 4),
            "grasp": round(pf["grasp"], 4),
            "phase_filtered": round(fl["phase"], 4),
        },
        "precision_per_frame": {k: round(v, 4) for k, v in pf.items()},
        "precision_filtered": {k: round(v, 4) for k, v in fl.items()},
        "precision_per_family": per_family,
        "network": network,
        "n_train": len(train),
        "n_test": len(test),
        "frames_test": int(sum(d.n_samples for d in test)),
        "fit_s": round(t_fit, 2),
    }
    return out, rep


if __name__ == "__main__":
    sys.exit(main())
