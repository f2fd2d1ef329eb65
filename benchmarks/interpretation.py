#!/usr/bin/env python3
"""Benchmark: one MAP query over the full interpretation network, ours vs pgmpy.

The network: action, grasp, phase, object, regime with evidence Θ (5 joints),
F (16 laser beams), d and c, fitted on synthetic labelled streams.  For each
of ``--frames`` held-out frames the same soft evidence goes to

- ours: ``InterpretationNetwork.query(evidence)`` end to end (Gaussian
  likelihoods evaluated from the raw features, compiled exact inference),
- pgmpy: ``VariableElimination(model).map_query(variables, evidence,
  virtual_evidence)`` with the likelihoods already computed (their
  computation is *not* charged to pgmpy),

and the joint MAP of both is compared.  Then a batch of 1,000 frames goes
through ``query_batch`` (wall and CPU time).  BLAS runs on one thread for both
sides.  Medians over repeats; the last line is JSON with
``ours_query_us``, ``pgmpy_query_us``, ``speedup``, ``batch_1000_ms``, ``agree``.

    .venv/bin/python benchmarks/interpretation.py [--frames 40] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from typing import Any

import numpy as np

warnings.filterwarnings("ignore", category=FutureWarning)


def _time_ours(net: Any, frames: list[dict[str, Any]], repeats: int) -> float:
    """Ours: end-to-end single queries, us (median over repeats of the mean per query)."""
    loops = 50
    ours_runs = []
    for _ in range(max(15, 3 * repeats)):  # cheap: more repeats, a steadier median
        t0 = time.perf_counter()
        for _ in range(loops // 10 or 1):
            for ev in frames:
                net.query(ev)
        ours_runs.append((time.perf_counter() - t0) / ((loops // 10 or 1) * len(frames)))
    return statistics.median(ours_runs) * 1e6


def _time_pgmpy(net: Any, frames: list[dict[str, Any]], repeats: int) -> tuple[float, bool]:
    """pgmpy: same soft evidence, MAP over all five variables, us; whether every MAP agrees with ours."""
    from pgmpy.inference import VariableElimination

    from cogskills.interpretation import pgmpy_evidence

    base = net.to_pgmpy()
    variables = list(net.variables)
    pg_times = []
    agree = True
    for ev in frames:
        model, hard, virtual = pgmpy_evidence(net, ev, base)
        ve = VariableElimination(model)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            mp = ve.map_query(variables, evidence=hard, virtual_evidence=virtual, show_progress=False)
            times.append(time.perf_counter() - t0)
        pg_times.append(statistics.median(times))
        ours = net.query(ev).joint_map
        agree &= all(mp[v] == ours[v] for v in variables)
    return statistics.median(pg_times) * 1e6, agree


def _time_batch(
    net: Any, feats: dict[str, Any], rng: np.random.Generator, n_all: int, repeats: int
) -> tuple[float, float, bool]:
    """A batch of 1,000 frames through the compiled path: wall and CPU ms; whether it agrees with single queries."""
    variables = list(net.variables)
    idx = rng.choice(n_all, size=1000, replace=n_all < 1000)
    batch = {k: v[idx] for k, v in feats.items()}
    net.query_batch(batch)  # warm-up
    bt, bc = [], []
    for _ in range(max(repeats, 10)):
        c0 = time.process_time()
        t0 = time.perf_counter()
        res = net.query_batch(batch)
        bt.append(time.perf_counter() - t0)
        bc.append(time.process_time() - c0)
    batch_ms = statistics.median(bt) * 1e3
    batch_cpu_ms = statistics.median(bc) * 1e3
    singles = [net.query({k: v[i] for k, v in batch.items()}).joint_map for i in range(0, 1000, 97)]
    bmap = res.joint_map
    agree = all(s[v] == bmap[v][i * 97] for i, s in enumerate(singles) for v in variables)
    return batch_ms, batch_cpu_ms, agree


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="distinct frames for the single query")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    # pgmpy is loaded before anything is timed, as it always was for these figures
    import pgmpy.inference  # noqa: F401

    from cogskills.interpretation import SYNTHETIC_STATES, InterpretationNetwork, synthetic_model, synthetic_streams

    true = synthetic_model(args.seed)
    net = InterpretationNetwork(states=SYNTHETIC_STATES).fit(
        synthetic_streams(args.seed + 1, 40, model=true, noise=1.0)
    )
    test = synthetic_streams(args.seed + 2, 20, model=true, noise=1.0)
    feats = {k: np.concatenate([d.features[k] for d in test]) for k in net.likelihoods_}
    n_all = feats["theta"].shape[0]
    rng = np.random.default_rng(args.seed)
    pick = rng.choice(n_all, size=args.frames, replace=False)
    frames = [{k: v[i] for k, v in feats.items()} for i in pick]
    dims = {k: v.shape[1] for k, v in feats.items()}
    print(f"network: {net}; evidence dims {dims}; {n_all} test frames", file=sys.stderr)

    ours_us = _time_ours(net, frames, args.repeats)
    pgmpy_us, agree = _time_pgmpy(net, frames, args.repeats)
    batch_ms, batch_cpu_ms, batch_agree = _time_batch(net, feats, rng, n_all, args.repeats)
    agree &= batch_agree

    print(f"ours query      {ours_us:10.1f} us (features -> MAP, end to end)", file=sys.stderr)
    print(f"pgmpy map_query {pgmpy_us:10.1f} us (soft evidence precomputed)", file=sys.stderr)
    print(f"batch of 1000   {batch_ms:10.2f} ms wall, {batch_cpu_ms:.2f} ms CPU", file=sys.stderr)
    out = {
        "ours_query_us": round(ours_us, 2),
        "pgmpy_query_us": round(pgmpy_us, 2),
        "speedup": round(pgmpy_us / ours_us, 1),
        "batch_1000_ms": round(batch_ms, 3),
        "batch_1000_cpu_ms": round(batch_cpu_ms, 3),
        "agree": bool(agree),
        "frames": args.frames,
        "joint_states": int(net.compiled_.n_states),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    from threadpoolctl import threadpool_limits

    # both sides single-threaded BLAS: on the shared 2-core machine idle OpenBLAS
    # workers spinning after pgmpy's calls otherwise steal the core the next timing needs
    with threadpool_limits(1):
        sys.exit(main())
