"""Synthetic labelled demonstrations for the trainers and the executor (no simulator needed).

Pick demos: the tip follows min-jerk segments start -> pre-grasp (15 cm above the
grasp point) -> grasp point -> lift, with seeded jitter.  Valve demos: the
vehicle approaches the panel in the valve frame, the tip reaches the bar, the
roll turns a quarter turn; the ``high`` group approaches at a yaw of 0.5 rad.
"""
from __future__ import annotations

import numpy as np

from cogskills.data import Demonstration

DT = 0.05


def _mj(p0, p1, n):
    tau = np.linspace(0.0, 1.0, n)[:, None]
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    return p0 + (p1 - p0) * s


def _phases(d, far, near):
    idx = np.where(d > far, 0, np.where(d > near, 1, 2))
    idx = np.maximum.accumulate(idx)
    return np.array(["approach", "reach", "manipulation"])[idx]


def pick_demo(rng, *, obj="box", grasp="top", action="pick-up", g=(0.6, 0.0, -0.4), side=1.0):
    g = np.asarray(g, float) + rng.normal(0, 0.01, 3)
    start = np.array([0.55, 0.0, 0.0]) + rng.normal(0, 0.01, 3)
    pre = g + np.array([0.0, 0.0, 0.15])
    n1, n2, n3, n4 = (int(rng.integers(50, 70)), int(rng.integers(35, 45)), 10, int(rng.integers(35, 45)))
    ee = np.vstack([_mj(start, pre, n1), _mj(pre, g, n2)[1:], np.repeat(g[None], n3, 0),
                    _mj(g, g + [0, 0, 0.2], n4)[1:]])
    n = ee.shape[0]
    tgt = np.vstack([np.repeat(g[None], n1 + n2 - 1 + n3, 0), ee[n1 + n2 - 1 + n3:]])
    d = np.linalg.norm(ee - tgt, axis=1)
    theta = np.column_stack([ee[:, 1], ee[:, 2] * 0.5, -ee[:, 0], np.zeros(n)])
    lasers = {"box": 1.0, "stone": 2.0, "vessel": 3.0}
    laser = lasers[obj] + rng.normal(0, 0.05, (n, 8))
    x = np.hstack([theta, ee])
    return Demonstration(
        np.arange(n) * DT, x, action=action, object=obj, grasp=grasp,
        dof_names=("slew", "elevation", "elbow", "roll", "ee_x", "ee_y", "ee_z"),
        angular=(True, True, True, True, False, False, False), phase=_phases(d, 0.15, 0.025),
        features={"theta": theta, "laser": laser, "distance": d[:, None], "current": np.zeros((n, 3))},
        source="synthetic", meta={"success": True, "side": side, "regime_level": "none"},
    )


def valve_demo(rng, level="none"):
    yaw = 0.5 if level == "high" else 0.0
    force = np.array([0.0, -8.5, 0.0]) if level == "high" else np.array([0.0, 0.0, 0.0])
    force = force + rng.normal(0, 0.2, 3)
    offset = np.array([0.6, 0.0, 0.0])  # tip ahead of the vehicle (the test robot's arm)
    bar = np.array([-0.0125, 0.0, 0.0])  # bar face in the valve frame
    v0 = np.array([-2.4 + rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05)])
    stand = bar - [0.12, 0, 0] - offset
    n1, n2, n3 = int(rng.integers(120, 150)), 100, 130
    veh = np.vstack([_mj(v0, stand, n1), np.repeat(stand[None], n2 + n3, 0)])
    vyaw = np.concatenate([np.linspace(0.0, yaw, n1), np.full(n2 + n3, yaw)])
    ee_rel = np.vstack([np.repeat(offset[None], n1, 0), _mj(offset, offset + [0.135, 0, 0], n2),
                        np.repeat((offset + [0.135, 0, 0])[None], n3, 0)])
    ee = veh + ee_rel
    roll = np.concatenate([np.zeros(n1 + n2), np.linspace(0.0, 1.56, n3)])
    n = n1 + n2 + n3
    x = np.column_stack([veh, vyaw, ee, roll])
    d = np.linalg.norm(ee - bar, axis=1)
    theta = np.column_stack([np.full(n, -yaw), np.ones(n), -np.ones(n), roll])
    laser = 1.5 + rng.normal(0, 0.05, (n, 6))
    return Demonstration(
        np.arange(n) * DT, x, action="valve-turn", object="valve", grasp="front",
        dof_names=("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll"),
        angular=(False, False, False, True, False, False, False, True),
        phase=_phases(d, 0.20, 0.025), regime=force,
        features={"theta": theta, "laser": laser, "distance": d[:, None], "current": np.repeat(force[None], n, 0)},
        source="synthetic", meta={"success": True, "regime_level": level},
    )


def demo_set(seed=0, n=4):
    rng = np.random.default_rng(seed)
    out = [pick_demo(rng) for _ in range(n)]
    out += [pick_demo(rng, obj="stone", g=(0.6, 0.0, -0.42)) for _ in range(n)]
    out += [valve_demo(rng, "none") for _ in range(n)] + [valve_demo(rng, "high") for _ in range(n)]
    return out
