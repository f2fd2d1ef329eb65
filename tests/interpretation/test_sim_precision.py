"""Interpretation precision on held-out simulated pick streams (benchmarks/interpretation_sim.py).

The reduced test records a few seeded expert streams of three cells (one
train and one held-out attempt each); the slow one is the benchmark's full
campaign and checks the targets it reaches.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("pybullet")

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "interpretation_sim.py"


def _bench():
    spec = importlib.util.spec_from_file_location("interpretation_sim", _PATH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("interpretation_sim", mod)  # its worker function must pickle by name
    spec.loader.exec_module(mod)
    return sys.modules["interpretation_sim"]


def test_held_out_worlds_are_the_runs_own(tmp_path):
    from missions.campaigns import PICK_SWAPPED, pick_specs, valve_specs

    b = _bench()
    # an evaluation block's held-out worlds: first * 10 000 + 50 cell + k; a development run's: the dev seeds
    assert b.held_out_seed(10_000) == 10**8 and b.held_out_seed(10_100) == 101 * 10**6
    assert b.held_out_seed(700) == b.DEV_TEST_SEED
    held = {b.held_out_seed(f) + 50 * i + k for f in (10_000, 10_100) for i in range(len(b.CELLS)) for k in range(50)}
    # no campaign world of a development or an evaluation seed is one of them
    seeds = [0, 1, 700, 999, 10_000, 10_099, 10_100]
    worlds = {s["world_seed"] for s in pick_specs(seeds, swapped=PICK_SWAPPED) + valve_specs(seeds)}
    assert not held & worlds and not held & set(range(b.TEST_SEED, b.TEST_SEED + 50 * len(b.CELLS)))
    # held-out seeds that meet the training seeds are refused
    with pytest.raises(SystemExit, match="meet the training seeds"):
        b.record(tmp_path, 26, 1, workers=1, cells=(), test_seed=b.DEV_TEST_SEED)
    with pytest.raises(SystemExit, match="meet the training seeds"):
        b.record(tmp_path, 2, 2, workers=1, cells=(), test_seed=b.TRAIN_SEED + 51)


def test_reduced_sim_streams(tmp_path):
    from trainers import NETWORK_OPTIONS

    b = _bench()
    cells = (("pick-up", "box", "top"), ("push", "stone", "front"))
    # development held-out seeds (the benchmark reports on the evaluation seeds)
    train, test = b.record(tmp_path, 2, 3, workers=1, cells=cells, test_seed=b.DEV_TEST_SEED)
    assert len(train) == 4 and len(test) == 6
    assert {(d.action, d.object, d.grasp) for d in test} == set(cells)
    assert not {Path(d.source).stem for d in train} & {Path(d.source).stem for d in test}  # seeds
    # two streams per cell: the campaign networks' options, made for so few streams
    out, rep = b.evaluate(train, test, options=NETWORK_OPTIONS)
    assert out["n_train"] == 4 and out["frames_test"] == sum(d.n_samples for d in test)
    # two streams per cell are enough for the distance histogram to place the phase; the
    # static variables need the full campaign (many (action, grasp) cells stay unseen here)
    assert out["precision_per_frame"]["phase"] >= 0.88
    assert out["precision"]["phase_filtered"] >= 0.8
    assert set(out["precision"]) == {"action", "object", "grasp", "phase_filtered"}
    # per family, the action given: a push is only ever shown on a stone here, and a pick on a box top
    fam = out["precision_per_family"]
    assert set(fam) == {"pick-up", "push"}
    for f in fam.values():
        assert {"action", "object", "grasp"} <= set(f["left_out"]) and set(f["per_frame"]) == {"phase"}
    assert fam["pick-up"]["frames"] + fam["push"]["frames"] == out["frames_test"]


@pytest.mark.slow
def test_full_sim_campaign(tmp_path):
    b = _bench()
    train, test = b.record(tmp_path, 8, 4, workers=2, test_seed=b.DEV_TEST_SEED)
    assert len(train) == 8 * len(b.CELLS) and len(test) == 4 * len(b.CELLS)
    # the robot's own network (the campaign's, with the sensed extras): every target
    out, _ = b.evaluate(train, test, network="campaign")
    p = out["precision"]
    assert p["action"] >= 0.97
    assert p["grasp"] >= 0.97
    assert p["phase_filtered"] >= 0.95
    assert p["object"] >= 0.8
    assert out["precision_filtered"]["object"] >= 0.95
    # the library's default network (laser, posture, distance only): phase, action and grasp
    # reach their targets too; its object estimate does not (no measured size under honest
    # detection, docs/interpretation.md), guarded at the level reached
    lib, _ = b.evaluate(train, test)
    q = lib["precision"]
    assert q["action"] >= 0.97
    assert q["grasp"] >= 0.97
    assert q["phase_filtered"] >= 0.95
    assert q["object"] >= 0.8
    assert lib["precision_filtered"]["object"] >= 0.88
    seen, _ = b.evaluate(train, test, seen_states=True)
    assert seen["precision_filtered"]["object"] >= 0.9
