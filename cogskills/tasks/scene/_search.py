r"""The survey's search: where the vehicle looks when its first look confirms no goal track.

The scene's layout puts the goal ahead of the vehicle, within the cameras' field
of view; what hides it is mostly a body between them (a wall or a rock nearer
than the goal on the same bearing).  :class:`SceneSearch` plans, from the
vehicle's navigation estimate and its confirmed tracks only, a list of
way-points (x, y, z, yaw) for the vehicle's pose controller:

* **orbit** (a confirmed track ahead, in the cameras' horizontal field of view and
  range: the likely occluder): the vantage points reached by turning the vehicle's
  place about the nearest such track by ``+-search_angle`` (at its range, at least
  ``search_radius``), facing it, so that what lies behind it comes into view from
  the side; the side whose straight way keeps clearer of the other tracks first,
  the other one by way of the start;
* **sweep** (nothing ahead): yawing on station to ``+-search_sweep`` about the start
  heading and back, turning the cameras' field of view over the sides.

The stages run in that order when a track is ahead, else sweep first and then an
orbit about the nearest track the sweep found.  A way-point is reached within
``search_reached`` (m and rad), held ``search_dwell`` s, or given up after
``search_leg_time`` s; the search ends when its way-points are spent or after
``search_time`` s (the skill then gives up: "goal not found").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...geometry import wrap_angle
from .config import SceneConfig

__all__ = ["SceneSearch", "Waypoint", "orbit_waypoints", "sweep_waypoints"]


@dataclass(frozen=True)
class Waypoint:
    """A search way-point: the vehicle's pose ``(x, y, z, yaw)`` (4,), what it is for, and whether
    the vehicle holds there and looks (``look``) or passes it on its way (within twice the
    search's tolerance, no hold)."""

    pose: tuple[float, float, float, float]
    label: str
    look: bool = True

    def as_json(self) -> dict[str, Any]:
        return {"pose": [float(v) for v in self.pose], "label": self.label}


def _segment_clearance(a: NDArray[np.float64], b: NDArray[np.float64], pts: Sequence[NDArray[np.float64]]) -> float:
    """Smallest horizontal distance of ``pts`` (each (2,)) from the segment ``a``-``b`` (2,), m (inf: none)."""
    d = b - a
    n2 = float(d @ d)
    best = math.inf
    for p in pts:
        s = 0.0 if n2 <= 0.0 else min(1.0, max(0.0, float((p - a) @ d) / n2))
        best = min(best, float(np.linalg.norm(p - (a + s * d))))
    return best


def sweep_waypoints(pose4: NDArray[np.float64], half_angle: float) -> list[Waypoint]:
    """Yaw on station from ``pose4 (4,)`` to ``+half_angle``, ``-half_angle`` and back (3 way-points)."""
    x, y, z, yaw = (float(v) for v in pose4)
    return [
        Waypoint((x, y, z, float(wrap_angle(yaw + half_angle))), "sweep left"),
        Waypoint((x, y, z, float(wrap_angle(yaw - half_angle))), "sweep right"),
        Waypoint((x, y, z, yaw), "sweep back"),
    ]


def orbit_waypoints(
    pose4: NDArray[np.float64],
    centre: NDArray[np.float64],
    others: Sequence[NDArray[np.float64]],
    angle: float,
    radius: float,
) -> list[Waypoint]:
    """The vantage points about the track at ``centre`` (2+,) from the vehicle at ``pose4 (4,)``.

    Each is the vehicle's place turned about ``centre`` by ``+-angle`` (at the vehicle's range
    from it, at least ``radius``), its heading toward ``centre``; the side whose straight way
    keeps farther from ``others`` (each (2+,), the other tracks) first, then the start again,
    then the other side (the way between the two would cross the track).
    """
    here = np.asarray(pose4[:2], float)
    c = np.asarray(centre[:2], float)
    rng = max(float(np.linalg.norm(here - c)), radius)
    phi0 = math.atan2(here[1] - c[1], here[0] - c[0])
    pts = [np.asarray(o[:2], float) for o in others]
    sides = []
    for sign in (1.0, -1.0):
        phi = phi0 + sign * angle
        v = c + rng * np.array([math.cos(phi), math.sin(phi)])
        yaw = math.atan2(c[1] - v[1], c[0] - v[0])
        sides.append((_segment_clearance(here, v, pts), sign, v, yaw))
    sides.sort(key=lambda s: -s[0])
    z = float(pose4[2])
    (_, s1, v1, y1), (_, s2, v2, y2) = sides
    name = {1.0: "right", -1.0: "left"}  # as the vehicle sees them: a counter-clockwise turn about the track goes right
    return [
        Waypoint((float(v1[0]), float(v1[1]), z, float(y1)), f"orbit {name[s1]}"),
        Waypoint((float(here[0]), float(here[1]), z, float(pose4[3])), "orbit back", look=False),
        Waypoint((float(v2[0]), float(v2[1]), z, float(y2)), f"orbit {name[s2]}"),
    ]


class SceneSearch:
    """The search of one run (see the module docstring).

    Parameters
    ----------
    config : SceneConfig
    hfov, camera_range : float
        The cameras' horizontal field of view (rad, full aperture) and range (m) the
        robot knows of its own sensors: which tracks are "ahead".
    """

    def __init__(self, config: SceneConfig, *, hfov: float = 1.6, camera_range: float = 4.0) -> None:
        self.cfg = config
        self.hfov, self.camera_range = float(hfov), float(camera_range)
        self.t0: float | None = None
        self.stages: list[str] = []
        self.plan: list[Waypoint] = []
        self.k = 0
        self._leg_t0 = 0.0
        self._held = 0.0
        self._t_prev: float | None = None
        self.visited: list[dict[str, Any]] = []

    @property
    def started(self) -> bool:
        return self.t0 is not None

    def ahead(self, pose4: NDArray[np.float64], tracks: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
        """Of ``tracks`` (each a position (2+,)), those in the cameras' horizontal view and range,
        nearest first."""
        p = np.asarray(pose4, float)
        out = []
        for tr in tracks:
            rel = np.asarray(tr[:2], float) - p[:2]
            r = float(np.linalg.norm(rel))
            bearing = abs(float(wrap_angle(math.atan2(rel[1], rel[0]) - p[3])))
            if r <= self.camera_range and bearing <= self.hfov / 2:
                out.append((r, np.asarray(tr, float)))
        return [t for _, t in sorted(out, key=lambda rt: rt[0])]

    def start(self, t: float, pose4: NDArray[np.float64], tracks: Sequence[NDArray[np.float64]]) -> None:
        """Begin searching at ``t`` from ``pose4 (4,)`` with the confirmed tracks' positions."""
        self.t0 = float(t)
        self.stages = ["orbit", "sweep"] if self.ahead(pose4, tracks) else ["sweep", "orbit"]
        self.plan, self.k = [], 0
        self._next_stage(t, pose4, tracks)

    def _next_stage(self, t: float, pose4: NDArray[np.float64], tracks: Sequence[NDArray[np.float64]]) -> None:
        cfg = self.cfg
        while self.stages and self.k >= len(self.plan):
            stage = self.stages.pop(0)
            if stage == "sweep":
                new = sweep_waypoints(pose4, cfg.search_sweep)
            else:
                near = self.ahead(pose4, tracks) or sorted(
                    tracks, key=lambda tr: float(np.linalg.norm(np.asarray(tr[:2]) - pose4[:2]))
                )
                if not near:
                    continue
                centre = near[0]
                others = [tr for tr in tracks if float(np.linalg.norm(np.asarray(tr[:2]) - centre[:2])) > 1e-6]
                new = orbit_waypoints(pose4, centre, others, cfg.search_angle, cfg.search_radius)
            self.plan, self.k = new, 0
        self._leg_t0, self._held = float(t), 0.0

    def target(
        self, t: float, pose4: NDArray[np.float64], tracks: Sequence[NDArray[np.float64]]
    ) -> NDArray[np.float64] | None:
        """The way-point the vehicle goes to at ``t`` (4,), or None once the search is spent."""
        if self.t0 is None:
            raise ValueError("the search has not started: call start first")
        cfg = self.cfg
        dt = 0.0 if self._t_prev is None else max(0.0, float(t) - self._t_prev)
        self._t_prev = float(t)
        if t - self.t0 > cfg.search_time:
            return None
        while self.k < len(self.plan) or self.stages:
            if self.k >= len(self.plan):
                self._next_stage(t, pose4, tracks)
                if self.k >= len(self.plan):
                    return None
            wp = np.asarray(self.plan[self.k].pose, float)
            dist = float(np.linalg.norm(wp[:3] - pose4[:3]))
            dyaw = abs(float(wrap_angle(float(wp[3] - pose4[3]))))
            look = self.plan[self.k].look
            tol = cfg.search_reached if look else 2.0 * cfg.search_reached
            self._held = self._held + dt if dist < tol and dyaw < tol else 0.0
            done = self._held >= (cfg.search_dwell if look else 0.0) and (look or dist < tol)
            if not done and t - self._leg_t0 < cfg.search_leg_time:
                return wp
            self.visited.append({**self.plan[self.k].as_json(), "t": float(t), "reached": done})
            self.k += 1
            self._leg_t0, self._held = float(t), 0.0
        return None

    def summary(self) -> str:
        """What the search did, for the reason a run gives up."""
        if not self.visited:
            return "no way-point reached"
        return ", ".join(f"{v['label']} ({'reached' if v['reached'] else 'not reached'})" for v in self.visited)
