"""A top-down picture of one open-scene run: the bodies, the robot's tracks, the goal, the path.

Two sources, drawn in two frames that start together:

* the world's record of the run (``STEM.scene.json``, written beside the run log by
  :class:`scenarios.scene_record.SceneRecorder`): every body but the robot at its start
  pose, in its recorded colour, in the world frame; the goal's true centre comes from the
  scene's layout (``scenarios._scene_layout.draw_layout`` of the run's seed), the truth
  side, which the robot never had;
* the run log (the robot's own): the vehicle's path (its navigation estimate), the survey's
  confirmed tracks with the kind the robot gave each, the track it acted on and the stance
  it flew to, all in the navigation frame, which starts at the vehicle's first estimate of
  its pose (a few centimetres off the world's at the start, drifting with the navigation
  filter after).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["plot_scene_run"]

#: colour per kind the robot may give a track
_KIND_COLOURS = {"box": "tab:orange", "stone": "tab:gray", "vessel": "tab:purple", "obstacle": "black"}


def _footprint(shape: Mapping[str, Any], pose: NDArray[np.float64], quat: NDArray[np.float64]) -> Any:
    """A shape's outline seen from above, ``(k, 2)`` vertices (None for a shape left out)."""
    from scipy.spatial import ConvexHull
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_quat(quat)
    if shape["type"] == "mesh":
        pts = rot.apply(np.asarray(shape["triangles"], float).reshape(-1, 3) * np.asarray(shape["size"]))[:, :2]
    elif shape["type"] == "box":
        sx, sy, sz = (0.5 * v for v in shape["size"])
        corners = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
        pts = rot.apply(corners)[:, :2]
    else:  # a cylinder or a sphere: a circle of its diameter (a lying cylinder's outline is a box)
        d = np.asarray(shape["size"], float)
        if shape["type"] == "cylinder" and abs(rot.apply([0.0, 0.0, 1.0])[2]) < 0.7:
            half = np.array([0.5 * d[0], 0.5 * d[0], 0.5 * d[2]])
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
            pts = rot.apply(corners)[:, :2]
        else:
            a = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
            return pose[:2] + 0.5 * float(d[0]) * np.c_[np.cos(a), np.sin(a)]
    pts = pts + pose[:2]
    try:
        return pts[ConvexHull(pts).vertices]
    except Exception:  # a degenerate outline (a flat shape seen edge on): its points as they are
        return pts


def _bodies(scene_path: Path) -> list[tuple[NDArray[np.float64], tuple[float, ...]]]:
    """Every recorded shape's outline from above at the start and its colour."""
    from cogskills.reports._export_scene import _compose, read_scene

    scene = read_scene(scene_path)
    out = []
    for s in scene.shapes:
        p, q = _compose(scene.first[s["key"]], s["local"])
        outline = _footprint(s, np.asarray(p, float), np.asarray(q, float))
        if outline is not None:
            out.append((np.asarray(outline, float), tuple(float(c) for c in s["color"])))
    return out


def _event(events: list[dict[str, Any]], name: str) -> dict[str, Any] | None:
    return next((e for e in events if e.get("event") == name), None)


def _limits(points: list[NDArray[np.float64]], pad: float = 0.8) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square axis limits around ``points`` (each (k, 2))."""
    pts = np.vstack([p for p in points if len(p)])
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    centre, half = 0.5 * (lo + hi), 0.5 * float(max(hi - lo))
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


def plot_scene_run(
    log: Any,
    scene_path: str | os.PathLike[str] | None,
    path: str | os.PathLike[str],
    *,
    title: str,
    goal_xy: Any = None,
) -> Path:
    """Draw one open-scene run from above into ``path`` (PNG; see the module docstring).

    Parameters
    ----------
    log : cogskills.execution.RunLog
        The run's log: ``vehicle_pose`` (n, 6) and the events ``scene survey``,
        ``stance`` and ``acted track``.
    scene_path : path or None
        The world's record ``STEM.scene.json`` (None or missing: the bodies are left out
        and the picture says so).
    path : path
        The PNG written.
    title : str
    goal_xy : sequence of 2 float, optional
        The goal's true centre, world frame (the scorer's; drawn as a ring).

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    fig = Figure(figsize=(5.6, 5.6), dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    bodies = _bodies(Path(scene_path)) if scene_path is not None and Path(scene_path).exists() else []
    nav = np.asarray(log.arrays()["vehicle_pose"], float)[:, :2]
    nav = nav[np.all(np.isfinite(nav), axis=1)]
    keep: list[NDArray[np.float64]] = [nav]
    for outline, colour in bodies:
        ax.add_patch(Polygon(outline, closed=True, facecolor=colour, edgecolor="0.2", lw=0.6, alpha=0.75))
        if float(np.ptp(outline, axis=0).max()) < 3.0:  # the seabed and long walls do not set the view
            keep.append(outline)
    if len(nav):
        ax.plot(nav[:, 0], nav[:, 1], "-", color="tab:blue", lw=1.4, label="vehicle path (navigation)")
        ax.plot(*nav[0], "o", color="tab:blue", ms=6)
        ax.plot(*nav[-1], "s", color="tab:blue", ms=6)
    events = list(log.events)
    for tr in (_event(events, "scene survey") or {}).get("tracks", []):
        p = np.asarray(tr["pos"][:2], float)
        ax.plot(*p, "x", color=_KIND_COLOURS.get(str(tr["kind"]), "tab:red"), ms=8, mew=2)
        ax.annotate(
            f"{tr['id']}: {tr['kind']}",
            (float(p[0]), float(p[1])),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=7,
        )
        keep.append(p[None])
    acted = _event(events, "acted track") or {}
    goal_track = acted.get("pos") or (_event(events, "scene decision") or {}).get("track_pos")
    if goal_track is not None:
        ax.plot(
            goal_track[0],
            goal_track[1],
            "*",
            mfc="none",
            mec="darkgoldenrod",
            mew=1.5,
            ms=16,
            label="goal track (robot)",
        )
    stance = (_event(events, "stance") or {}).get("stance")
    if stance is not None:
        ax.plot(stance[0], stance[1], "D", color="tab:green", mec="k", ms=7, label="stance flown to")
        ax.arrow(stance[0], stance[1], 0.25 * np.cos(stance[3]), 0.25 * np.sin(stance[3]), color="tab:green")
    if goal_xy is not None:
        g = np.asarray(goal_xy, float)[:2]
        ax.plot(*g, "o", mfc="none", mec="red", ms=18, mew=2, label="goal (true)")
        keep.append(g[None])
    (x0, x1), (y0, y1) = _limits(keep)
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x, m", ylabel="y, m")
    ax.set_title(title, fontsize=9)
    if not bodies:
        ax.text(0.02, 0.02, "no scene record: bodies not drawn", transform=ax.transAxes, fontsize=7)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.grid(alpha=0.3)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
