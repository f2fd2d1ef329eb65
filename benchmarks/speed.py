"""Speed: closed-loop p-DMP step and full rollout against movement_primitives, plus GMR.

One command::

    .venv/bin/python benchmarks/speed.py [--repeats 15]

(a) one closed-loop :meth:`cogskills.skills.ParametricDMP.step` for 8 DoF,
    15 Gaussians per group, 2 groups (regimes 0 N and 8 N), against
    ``movement_primitives.dmp.DMP.step`` for 8 DoF (15 weights per DoF), in
    the same process, calls interleaved repeat by repeat; each repeat times a
    batch of steps, the medians over repeats are reported in microseconds;
    (``pdmp_step_angular_us``: the same with yaw and roll flagged as angles);
(b) a full 110 s rollout at 100 Hz (11,001 samples) of the same p-DMP,
    median seconds over repeats;
(c) GMR for 1,000 points, 6 outputs, 10 components against ``gmr.GMM``:
    :func:`run` of ``benchmarks/gmr_speed.py``, whose keys are merged.

The last line is one JSON object with ``pdmp_step_us``, ``mp_dmp_step_us``,
``step_speedup``, ``rollout_11000_s``, ``gmr_ms``, ``peer_gmr_ms``,
``gmr_speedup`` (and a few extra diagnostics).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

D = 8
DURATION = 110.0
DT = 0.01
N_STEPS = 2000  # steps per timing batch


def _demos(seed: int = 0) -> list:
    """Six smooth 8-DoF demonstrations, 3 per regime, about 110 s long."""
    from cogskills import Demonstration

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, DURATION, 1101)
    demos = []
    for g, regime in enumerate(([0.0, 0.0, 0.0], [0.0, 8.0, 0.0])):
        for _ in range(3):
            amp = rng.uniform(0.5, 1.5, size=D)
            ph = rng.uniform(0, np.pi, size=D)
            x = amp * np.sin(t[:, None] * (2 * np.pi / DURATION) * (1 + 0.3 * g) + ph)
            x += 0.01 * np.cumsum(rng.normal(size=x.shape), axis=0) / np.sqrt(t.size)
            demos.append(
                Demonstration(t * (1.0 + 0.1 * g), x, action="valve-turn", object="valve", grasp="front", regime=regime)
            )
    return demos


def run(repeats: int = 15, seed: int = 0) -> dict[str, float]:
    """Time (a) and (b); return their JSON keys."""
    from movement_primitives.dmp import DMP

    from cogskills import Demonstration
    from cogskills.skills import AttractorDMP, ParametricDMP

    demos = _demos(seed)
    pdmp = ParametricDMP(dmp=AttractorDMP(n_gaussians=15)).fit(demos)
    # the valve task's DoFs: vehicle yaw and end-effector roll are angles
    ang = [False, False, False, True, False, False, False, True]
    pdmp_ang = ParametricDMP(dmp=AttractorDMP(n_gaussians=15)).fit(
        [
            Demonstration(d.t, d.x, action=d.action, object=d.object, grasp=d.grasp, regime=d.regime, angular=ang)
            for d in demos
        ]
    )
    q = np.array([0.0, 3.0, 0.0])
    x0 = demos[0].x[0].copy()

    mp = DMP(n_dims=D, execution_time=DURATION, dt=DT, n_weights_per_dim=15)
    mean = np.mean([d.x for d in demos[:3]], axis=0)
    mp.imitate(demos[0].t, mean)
    mp.configure(start_y=x0, goal_y=mean[-1])

    def time_ours(model: ParametricDMP = pdmp) -> float:
        model.reset(q)
        x, xd = x0.copy(), np.zeros(D)
        x, xd = model.step(x, xd, DT)  # start adaptation happens on the first step
        step = model.step
        t0 = time.perf_counter()
        for _ in range(N_STEPS):
            x, xd = step(x, xd, DT)
        return (time.perf_counter() - t0) / N_STEPS

    def time_mp() -> float:
        mp.reset()
        x, xd = x0.copy(), np.zeros(D)
        step = mp.step
        t0 = time.perf_counter()
        for _ in range(N_STEPS):
            x, xd = step(x, xd)
        return (time.perf_counter() - t0) / N_STEPS

    ours, peer, roll, ours_ang = [], [], [], []
    for _ in range(repeats):
        ours.append(time_ours())
        peer.append(time_mp())
        ours_ang.append(time_ours(pdmp_ang))
    for _ in range(max(3, repeats // 3)):
        t0 = time.perf_counter()
        y = pdmp.rollout(x0, q, duration=DURATION, dt=DT)
        roll.append(time.perf_counter() - t0)
    # the closed loop fed back with its own commands equals the rollout
    pdmp.reset(q, duration=DURATION)
    x, xd = x0.copy(), np.zeros(D)
    worst = 0.0
    for k in range(1, 501):
        x, xd = pdmp.step(x, xd, DT)
        worst = max(worst, float(np.abs(x - y[k]).max()))
    ours_us = float(np.median(ours)) * 1e6
    mp_us = float(np.median(peer)) * 1e6
    return {
        "pdmp_step_us": round(ours_us, 3),
        "mp_dmp_step_us": round(mp_us, 3),
        "step_speedup": round(mp_us / ours_us, 2),
        "rollout_11000_s": round(float(np.median(roll)), 4),
        "rollout_samples": int(y.shape[0]),
        "pdmp_step_angular_us": round(float(np.median(ours_ang)) * 1e6, 3),
        "step_vs_rollout_max_abs_diff": worst,
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args(argv)
    out = run(args.repeats)
    print(
        f"(a) p-DMP step {out['pdmp_step_us']:.2f} us, movement_primitives DMP.step "
        f"{out['mp_dmp_step_us']:.2f} us, speed-up {out['step_speedup']:.1f}x"
    )
    print(f"(b) 110 s rollout at 100 Hz: {out['rollout_11000_s']:.4f} s")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from gmr_speed import run as gmr_run

    g = gmr_run(repeats=args.repeats)
    print(f"(c) GMR {g['gmr_ms']:.3f} ms, gmr.GMM.predict {g['peer_gmr_ms']:.3f} ms, speed-up {g['gmr_speedup']:.1f}x")
    out.update(g)
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
