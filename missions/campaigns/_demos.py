"""Expert demonstrations for the loop and the interpretation networks' precision on held-out streams."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cogskills.execution import MemoryProbe
from cogskills.progress import bar
from cogskills.reports import confusion_report, family_confusions, family_precision
from scenarios.expert import record_valve
from scenarios.expert_pick import record_pick

from ._specs import PICK_DEMONSTRATED

__all__ = ["interpretation_precision", "record_demonstrations"]


def record_demonstrations(
    *,
    valve_per_level: int = 8,
    pick_per_cell: int = 4,
    seed: int = 0,
    valve_levels: Sequence[str] = ("none", "high"),
    cells: Sequence[tuple[str, str, str]] = PICK_DEMONSTRATED,
    progress: bool | None = False,
    desc: str = "record demos",
    engine: str = "pybullet",
) -> list[Any]:
    """Expert demonstrations for the pipeline: the valve task per level and every pick cell.

    Parameters
    ----------
    valve_per_level : int, default=8
        Valve attempts per current level in ``valve_levels``.
    pick_per_cell : int, default=4
        Attempts per pick cell.
    seed : int, default=0
        Base seed; every job's seed is derived from it and its place in the list.
    valve_levels : sequence of str, default=("none", "high")
    cells : sequence of (action, object, grasp), default=PICK_DEMONSTRATED
    progress : bool or None, default=False
        Progress bar over the jobs.
    desc : str, default="record demos"
        Its label.
    engine : {"pybullet", "mujoco"}, default="pybullet"
        Physics engine of the teachers' worlds.

    Returns
    -------
    list of Demonstration
    """
    jobs: list[tuple[str, Any]] = []
    for li, lv in enumerate(valve_levels):
        jobs.append(("valve", (valve_per_level, lv, 1000 + 100 * li + seed * 10_000)))
    for ci, cell in enumerate(cells):
        jobs.append(("pick", (cell, pick_per_cell, 3000 + 20 * ci + seed * 10_000)))
    demos: list[Any] = []
    for kind, args in bar(jobs, desc=desc, enabled=progress):
        if kind == "valve":
            n, lv, s = args
            demos += record_valve(n, current=lv, seed=s, engine=engine)
        else:
            (a, o, g), n, s = args
            demos += record_pick(o, g, n, s, action=a, engine=engine)
    return demos


def _per_action(by_net: dict[str, list[Any]], nets: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Precision per task family (the streams' action), the action given, single-state variables left out."""
    by_action: dict[str, dict[str, Any]] = {}
    for name, ds in by_net.items():
        conf, frames = family_confusions(nets[name], ds)
        for action, res in family_precision(conf).items():
            by_action[action] = {**res, "frames": frames[action]}
    return dict(sorted(by_action.items()))


def interpretation_precision(memory: Any, streams: Sequence[Any]) -> dict[str, Any]:
    """Precision of the stored networks on held-out labelled streams, per frame and filtered.

    Each stream goes to the network of its family; precisions (the fraction
    of frames estimated right, Santos et al. Table II) are pooled over
    families weighted by frame count.

    Returns
    -------
    dict
        ``precision``: the headline figures, action, object and grasp per
        frame and the phase filtered; ``precision_per_frame`` and
        ``precision_filtered``: every variable (action, phase, grasp, object,
        regime) frame by frame and after the forward filter (the estimate the
        executor uses; static variables accumulate evidence over the stream);
        ``per_family``: the same two maps and the frame count per network;
        ``precision_per_family``: per task family (the streams' action: ``valve-turn``,
        ``pick-up``, ``push``) the precision with the action given, as the executor
        has it, and without the variables whose labels show one state in the family
        (:func:`cogskills.reports.family_precision`: ``per_frame``, ``filtered``,
        ``counts``, ``left_out``, ``frames``);
        ``precision_counts``: per mode (``per_frame``, ``filtered``) and
        variable the frames estimated right (``successes``), the frames
        (``trials``), the fraction and the streams they came from; no
        interval (``ci95`` is ``None``): the frames of one stream are not
        independent trials;
        ``reports``: the :class:`~cogskills.reports.ConfusionReport` per network.
    """
    probe = MemoryProbe(memory)
    by_net: dict[str, list[Any]] = {}
    nets: dict[str, Any] = {}
    for d in streams:
        for name in probe.manifest.named if probe.manifest else {}:
            if name.startswith("network:") and d.action in name.split(":", 1)[1].split("+"):
                by_net.setdefault(name, []).append(d)
                if name not in nets:
                    nets[name] = probe.named(name)
    pooled: dict[str, dict[str, list[tuple[float, int]]]] = {"per_frame": {}, "filtered": {}}
    tally: dict[str, dict[str, list[int]]] = {"per_frame": {}, "filtered": {}}
    reports, per_family = {}, {}
    for name, ds in by_net.items():
        rep = confusion_report(nets[name], ds, source=f"held-out expert streams ({name})")
        reports[name] = rep
        n = sum(d.n_samples for d in ds)
        fam: dict[str, Any] = {"frames": int(n)}
        for mode in ("per_frame", "filtered"):
            vals = {k: float(v) for k, v in rep.precision(mode).items() if v is not None and np.isfinite(v)}
            fam[mode] = vals
            for var, val in vals.items():
                pooled[mode].setdefault(var, []).append((val, n))
                counts = rep.variables[var][mode].counts
                t = tally[mode].setdefault(var, [0, 0, 0])
                t[0] += int(np.trace(counts))
                t[1] += int(counts.sum())
                t[2] += len(ds)
        per_family[name] = fam

    def _mean(vs: list[tuple[float, int]]) -> float:  # frames of every family pooled
        return float(np.average([v for v, _ in vs], weights=[w for _, w in vs]))

    per_frame = {var: _mean(vs) for var, vs in pooled["per_frame"].items()}
    filtered = {var: _mean(vs) for var, vs in pooled["filtered"].items()}
    headline = {
        var: src[var]
        for var, src in (("action", per_frame), ("object", per_frame), ("grasp", per_frame), ("phase", filtered))
        if var in src
    }
    return {
        "precision": headline,
        "precision_per_frame": per_frame,
        "precision_filtered": filtered,
        "per_family": per_family,
        "precision_per_family": _per_action(by_net, nets),
        "precision_counts": {
            mode: {
                var: {"successes": k, "trials": n, "rate": k / n, "ci95": None, "streams": ns}
                for var, (k, n, ns) in sorted(vs.items())
                if n
            }
            for mode, vs in tally.items()
        },
        "reports": reports,
    }
