r"""The survey's search: where the vehicle looks when its first look confirms no goal track.

The scene's layout puts the goal ahead of the vehicle, within the cameras' field
of view; what hides it is mostly a body between them (a wall or a rock nearer
than the goal on the same bearing).  :class:`SceneSearch` plans, from the
vehicle's navigation estimate and its confirmed tracks only (position, heading
and sensed extent, :class:`SeenTrack`), a list of way-points (x, y, z, yaw) for
the vehicle's pose controller:

* **around** (a track ahead large enough to hide a body, in the cameras'
  horizontal field of view and range: the likely occluder; the one of widest
  shadow first, its sensed length across the line of sight over its range): a
  body it hides is expected ``search_behind`` behind its middle (along its
  normal, away from the vehicle); each vantage (:func:`around_waypoints`) is
  ``search_standoff`` from that point on a line of sight that passes
  ``search_margin`` outside one of the track's sensed ends (its length along
  its heading), turned farther about the point while the hull would come within
  ``search_clearance`` of another track or the line of sight would cross one;
  the side of the shorter way first, the other one straight when that way keeps
  clear of the tracks, else by way of the start;
* **sweep**: yawing on station to ``+-search_sweep`` about the heading and
  back, turning the cameras' field of view over the sides;
* **orbit** (:func:`orbit_waypoints`, when no track is large enough to hide a
  body): the vehicle's place turned about the nearest track by
  ``+-search_angle``, facing it.

With a likely occluder ahead the stages run around it, around the next one and
sweep; with only smaller tracks ahead, orbit, sweep and around; with no track
ahead, sweep first, then around (or orbit about) the tracks the sweep found.
When more tracks are confirmed on the way, the stage's sides not yet looked from
are planned anew.  A goal track found while searching is taken once it has been
in clear view for ``search_dwell`` (:meth:`SceneSearch.confirm`,
:func:`view_clear`) and is in the cameras' sight (detected within ``search_sight``);
a goal track out of their sight is looked at first (:meth:`SceneSearch.look_at`:
a way-point ``search_standoff`` from it, facing it, once per track).  A way-point is reached within ``search_reached`` (m and rad), held
``search_dwell`` s, or given up after ``search_leg_time`` s; the search ends
when its way-points are spent or after ``search_time`` s (the skill then gives
up: "goal not found").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...geometry import wrap_angle
from ._footprints import point_segment, segment_distance
from .config import SceneConfig

__all__ = [
    "SceneSearch",
    "SeenTrack",
    "Waypoint",
    "around_waypoints",
    "occluders",
    "orbit_waypoints",
    "sweep_waypoints",
    "view_clear",
]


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
    return min((point_segment(p, a, b) for p in pts), default=math.inf)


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


#: a track's half footprint when its extent is not measured, m (an object's)
_UNSIZED = 0.15
#: a track hides a body when its sensed longer side or its height reaches these, m (a stone, a
#: box or a vessel lying in view hides none of the scene's objects)
_HIDES_LENGTH, _HIDES_HEIGHT = 0.25, 0.2
#: the further turns of a vantage about the hidden point, rad, while it is blocked
_TURN_STEP, _TURN_STEPS = 0.15, 8
#: a line of sight passes at least this far from another track's footprint axis, m
_SIGHT_CLEAR = 0.1
#: a way between vantages passes in front of the occluder when it comes this near a track's
#: footprint axis, m (the hull's half width and a margin)
_PASS_CLEAR = 0.6
#: two occluders closer than this are one, m
_SAME_TRACK = 0.3
#: a body is in clear view when the line of sight to its near side keeps this far from every
#: track large enough to hide it, m: seen past a wall's end or over its top, a body shows
#: part of itself and measures smaller (a box then looks like a vessel)
_VIEW_CLEAR = 0.15


@dataclass(frozen=True)
class SeenTrack:
    """A confirmed track as the search reads it: ``pos`` (3,) in the navigation frame, heading
    ``yaw`` (rad; a wall's runs along its length) and sensed ``extent`` (height, longer
    horizontal side), m, or None when not measured."""

    pos: tuple[float, float, float]
    yaw: float = 0.0
    extent: tuple[float, float] | None = None

    @classmethod
    def of(cls, track: Any) -> SeenTrack:
        """From a tracker's track (``pos``, ``yaw``, ``extent``), a SeenTrack or a position (2+,)."""
        if isinstance(track, SeenTrack):
            return track
        if hasattr(track, "pos"):
            raw = getattr(track, "extent", None)
            ext = None if raw is None else np.asarray(raw, float)
            ok = ext is not None and ext.size >= 2 and bool(np.all(np.isfinite(ext)))
            pos = np.asarray(track.pos, float)
            return cls(
                (float(pos[0]), float(pos[1]), float(pos[2]) if pos.size > 2 else 0.0),
                float(getattr(track, "yaw", 0.0)),
                (float(ext[0]), float(ext[1])) if ext is not None and ok else None,
            )
        p = np.asarray(track, float)
        return cls((float(p[0]), float(p[1]), float(p[2]) if p.size > 2 else 0.0))

    @property
    def xy(self) -> NDArray[np.float64]:
        return np.asarray(self.pos[:2], float)

    @property
    def half_length(self) -> float:
        """Half the sensed longer horizontal side, m (:data:`_UNSIZED` when not measured)."""
        return _UNSIZED if self.extent is None else max(0.5 * self.extent[1], 0.05)

    @property
    def hides(self) -> bool:
        """Large enough to hide one of the scene's objects (its sensed extent)."""
        return self.extent is not None and (self.extent[1] >= _HIDES_LENGTH or self.extent[0] >= _HIDES_HEIGHT)

    def segment(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Its footprint's axis: the two ends (2,) each, along its heading."""
        a = np.array([math.cos(self.yaw), math.sin(self.yaw)]) * self.half_length
        return self.xy - a, self.xy + a


def _other_tracks(tracks: Sequence[SeenTrack], track: SeenTrack) -> list[SeenTrack]:
    """The ``tracks`` other than ``track`` (not at its place)."""
    return [tr for tr in tracks if float(np.linalg.norm(tr.xy - track.xy)) > 1e-6]


def _way_clearance(a: NDArray[np.float64], b: NDArray[np.float64], tracks: Sequence[SeenTrack]) -> float:
    """Smallest distance of the way ``a``-``b`` (2,) from the tracks' footprint axes, each less its
    half width (m; inf: no track)."""
    best = math.inf
    for tr in tracks:
        e0, e1 = tr.segment()
        best = min(best, segment_distance(a, b, e0, e1))
    return best


def view_clear(pose4: NDArray[np.float64], target: SeenTrack, tracks: Sequence[SeenTrack]) -> bool:
    """Whether the vehicle at ``pose4`` (4,) sees ``target`` clear of the other ``tracks``: the
    line of sight to its near side (its sensed half length short of its centre) passes at least
    :data:`_VIEW_CLEAR` from the footprint axis of every track large enough to hide it."""
    here = np.asarray(pose4[:2], float)
    rel = target.xy - here
    r = float(np.linalg.norm(rel))
    if r <= target.half_length:
        return True
    near = here + rel * ((r - target.half_length) / r)
    occ = [tr for tr in _other_tracks(tracks, target) if tr.hides]
    return _way_clearance(here, near, occ) >= _VIEW_CLEAR


def occluders(
    pose4: NDArray[np.float64], tracks: Sequence[SeenTrack], hfov: float, camera_range: float
) -> list[SeenTrack]:
    """The tracks ahead of ``pose4`` (4,) (in the horizontal view ``hfov`` rad and ``camera_range``
    m) large enough to hide a body (:attr:`SeenTrack.hides`), the most likely to hide the goal
    first: the widest shadow (the sensed length across the line of sight over the range), per
    metre of range (a nearer body leaves more of the view's depth behind it)."""
    p = np.asarray(pose4, float)
    scored = []
    for tr in tracks:
        rel = tr.xy - p[:2]
        r = float(np.linalg.norm(rel))
        bearing = abs(float(wrap_angle(math.atan2(rel[1], rel[0]) - p[3])))
        if not tr.hides or r > camera_range or r < 1e-6 or bearing > hfov / 2:
            continue
        across = 2.0 * tr.half_length * abs(math.sin(tr.yaw - math.atan2(rel[1], rel[0])))
        scored.append((2.0 * math.atan2(0.5 * max(across, 2.0 * _UNSIZED), r) / r, tr))
    return [tr for _, tr in sorted(scored, key=lambda st: -st[0])]


def _vantage(
    q: NDArray[np.float64],
    end: NDArray[np.float64],
    outward: NDArray[np.float64],
    occ: SeenTrack,
    others: Sequence[SeenTrack],
    cfg: SceneConfig,
) -> tuple[NDArray[np.float64], bool]:
    """The vantage (2,) on the line of sight from ``q`` (2,) passing ``search_margin`` outside the
    occluder's ``end`` (2,) (``outward`` (2,): along its axis, away from its middle), turned
    farther outward while blocked; and whether it is clear (hull and line of sight)."""
    g = end - q
    re = max(float(np.linalg.norm(g)), 1e-6)
    base = math.atan2(g[1], g[0])
    sign = 1.0 if (g[0] * outward[1] - g[1] * outward[0]) > 0 else -1.0  # the turn toward outward
    d0 = math.asin(min(1.0, cfg.search_margin / re))
    tried = []
    for k in range(_TURN_STEPS):
        ang = base + sign * (d0 + _TURN_STEP * k)
        v = q + cfg.search_standoff * np.array([math.cos(ang), math.sin(ang)])
        tried.append(v)
        hull = _way_clearance(v, v, [occ, *others]) >= cfg.search_clearance
        if hull and _way_clearance(v, q, others) >= _SIGHT_CLEAR:
            return v, True
    return tried[0], False


def _side_vantage(
    view: NDArray[np.float64], occ: SeenTrack, side: float, others: Sequence[SeenTrack], cfg: SceneConfig
) -> tuple[NDArray[np.float64], bool, NDArray[np.float64], str]:
    """One side's vantage (2,) behind ``occ`` as seen from ``view`` (2,), whether it is clear, the
    hidden point ``q`` (2,) it looks at and the side's name (as the vehicle at ``view`` sees it)."""
    c = occ.xy
    u = c - view
    u = u / max(float(np.linalg.norm(u)), 1e-6)
    axis = np.array([math.cos(occ.yaw), math.sin(occ.yaw)])
    if occ.half_length < 0.15:  # a short body: its shadow lies along the line of sight
        axis = np.array([-u[1], u[0]])
    normal = np.array([-axis[1], axis[0]])
    normal = normal if float(normal @ u) >= 0.0 else -normal
    q = c + cfg.search_behind * normal
    end = c + side * occ.half_length * axis
    v, ok = _vantage(q, end, side * axis, occ, others, cfg)
    left = float(u[0] * (end - c)[1] - u[1] * (end - c)[0]) > 0
    return v, ok, q, "left" if left else "right"


def _pass_point(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    view: NDArray[np.float64],
    occ: SeenTrack,
    tracks: Sequence[SeenTrack],
) -> NDArray[np.float64] | None:
    """Where the way from ``a`` to ``b`` (2,) passes when the straight one comes within
    :data:`_PASS_CLEAR` of a track (None: it does not): the nearest point in front of ``occ``,
    on its line to ``view`` (2,), from which both legs keep clear; else ``view`` itself."""
    if _way_clearance(a, b, tracks) >= _PASS_CLEAR:
        return None
    c = occ.xy
    back = view - c
    r = float(np.linalg.norm(back))
    for d in np.arange(_PASS_CLEAR + 0.3, r, 0.3):
        m: NDArray[np.float64] = c + back * (d / r)
        if min(_way_clearance(a, m, tracks), _way_clearance(m, b, tracks)) >= _PASS_CLEAR:
            return m
    return np.asarray(view, float)


def around_waypoints(
    pose4: NDArray[np.float64],
    occluder: SeenTrack,
    others: Sequence[SeenTrack],
    cfg: SceneConfig,
    at: NDArray[np.float64] | None = None,
    skip: Sequence[str] = (),
) -> list[Waypoint]:
    """The vantage points that look behind ``occluder`` as seen from ``pose4`` (4,), the pose of
    the first look; the vehicle now at ``at`` (2+,; default ``pose4``).

    The hidden point ``q`` lies ``search_behind`` behind the track's middle along its normal
    (away from the vehicle; a track under 0.3 m long: along the line of sight).  Per end of
    the track's sensed axis a vantage ``search_standoff`` from ``q`` whose line of sight to
    ``q`` passes ``search_margin`` outside that end (:func:`_vantage`), heading at ``q``; the
    sides named in ``skip`` (``"around left"``, ``"around right"``: looked from already) left
    out.  The clear one (hull and line of sight clear of ``others``) of the shorter way from
    ``at`` first, straight (both its ends keep clear of the tracks); the way on to the second,
    when it comes within :data:`_PASS_CLEAR` of a track, passes in front of the occluder
    (:func:`_pass_point`).
    """
    view = np.asarray(pose4[:2], float)
    now = view if at is None else np.asarray(at[:2], float)
    z = float(pose4[2])
    sides = []
    for s in (1.0, -1.0):
        v, ok, q, name = _side_vantage(view, occluder, s, others, cfg)
        if f"around {name}" not in skip:
            sides.append((not ok, float(np.linalg.norm(v - now)), v, q, name))
    sides.sort(key=lambda sd: (sd[0], sd[1]))
    out: list[Waypoint] = []
    prev = now
    for _, _, v, q, name in sides:
        m = _pass_point(prev, v, view, occluder, [occluder, *others]) if out else None  # the first way straight
        if m is not None and float(np.linalg.norm(m - prev)) > cfg.search_reached:
            yaw = math.atan2(occluder.xy[1] - m[1], occluder.xy[0] - m[0])
            out.append(Waypoint((float(m[0]), float(m[1]), z, float(yaw)), "around pass", look=False))
        yaw = math.atan2(q[1] - v[1], q[0] - v[0])
        out.append(Waypoint((float(v[0]), float(v[1]), z, float(yaw)), f"around {name}"))
        prev = v
    return out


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
        self.origin: NDArray[np.float64] | None = None  # the pose (4,) of the first look
        self._used: list[NDArray[np.float64]] = []  # the occluders looked behind (2,) each
        self._occ: SeenTrack | None = None  # the occluder of the stage running
        self._n_seen = 0  # how many tracks its vantages were placed among
        self._done: set[str] = set()  # the labels of the stage's way-points looked from
        self._clear: dict[int, float] = {}  # per candidate track id: since when it is in clear view
        self._looked: set[int] = set()  # the goal tracks looked at (once each)
        self._look: Waypoint | None = None  # the look at a goal track while it is pending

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

    def start(self, t: float, pose4: NDArray[np.float64], tracks: Sequence[Any]) -> None:
        """Begin searching at ``t`` from ``pose4 (4,)`` with the confirmed tracks (each a
        ``SeenTrack``, a tracker's track or a position (2+,))."""
        self.t0 = float(t)
        self.origin = np.asarray(pose4, float).copy()
        seen = [SeenTrack.of(tr) for tr in tracks]
        if occluders(pose4, seen, self.hfov, self.camera_range):
            self.stages = ["around", "around", "sweep"]
        elif self.ahead(pose4, [tr.xy for tr in seen]):
            self.stages = ["orbit", "sweep", "around"]
        else:
            self.stages = ["sweep", "around", "orbit"]
        self.plan, self.k = [], 0
        self._next_stage(t, pose4, tracks)

    def _around(self, pose4: NDArray[np.float64], seen: list[SeenTrack]) -> list[Waypoint]:
        """The vantages about the widest occluder not yet looked behind: ahead of the first look,
        else any track within range (none: empty)."""
        view = self.origin if self.origin is not None else np.asarray(pose4, float)
        cands = occluders(view, seen, self.hfov, self.camera_range) or occluders(
            view, seen, 2.0 * math.pi, self.camera_range
        )
        fresh = [c for c in cands if all(float(np.linalg.norm(c.xy - u)) > _SAME_TRACK for u in self._used)]
        if not fresh:
            return []
        occ = fresh[0]
        self._used.append(occ.xy)
        self._occ, self._n_seen = occ, len(seen)
        return around_waypoints(view, occ, _other_tracks(seen, occ), self.cfg, at=pose4)

    def _next_stage(self, t: float, pose4: NDArray[np.float64], tracks: Sequence[Any]) -> None:
        cfg = self.cfg
        seen = [SeenTrack.of(tr) for tr in tracks]
        while self.stages and self.k >= len(self.plan):
            stage = self.stages.pop(0)
            self._occ, self._done = None, set()
            if stage == "sweep":
                new = sweep_waypoints(pose4, cfg.search_sweep)
            elif stage == "around":
                new = self._around(pose4, seen)
            else:
                xys = [tr.xy for tr in seen]
                near = self.ahead(pose4, xys) or sorted(xys, key=lambda p: float(np.linalg.norm(p - pose4[:2])))
                if not near:
                    continue
                centre = near[0]
                others = [p for p in xys if float(np.linalg.norm(p - centre)) > 1e-6]
                new = orbit_waypoints(pose4, centre, others, cfg.search_angle, cfg.search_radius)
            self.plan, self.k = new, 0
        self._leg_t0, self._held = float(t), 0.0

    def target(self, t: float, pose4: NDArray[np.float64], tracks: Sequence[Any]) -> NDArray[np.float64] | None:
        """The way-point the vehicle goes to at ``t`` (4,), or None once the search is spent."""
        if self.t0 is None:
            raise ValueError("the search has not started: call start first")
        cfg = self.cfg
        dt = 0.0 if self._t_prev is None else max(0.0, float(t) - self._t_prev)
        self._t_prev = float(t)
        if t - self.t0 > cfg.search_time:
            return None
        if self._occ is not None and len(tracks) > self._n_seen:
            self._replace_vantages(pose4, [SeenTrack.of(tr) for tr in tracks])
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
            if look:
                self._done.add(self.plan[self.k].label)
            if self.plan[self.k] is self._look:
                self._look = None
            self.k += 1
            self._leg_t0, self._held = float(t), 0.0
        return None

    def look_at(self, t: float, pose4: NDArray[np.float64], candidate: Any, tracks: Sequence[Any]) -> Waypoint | None:
        """Look at the goal track ``candidate`` (a tracker's track, with ``id``), out of the cameras'
        sight at ``t``: a way-point ahead of the plan's next, ``search_standoff`` from it on its line
        to the vehicle at ``pose4`` (4,) (turned about it in steps of 0.15 rad, up to 1.05 rad each
        way, while the hull would come within ``search_clearance`` of another of the confirmed
        ``tracks`` or the line of sight within 0.1 m of one large enough to hide it), at the first
        look's height, facing it.  Once per track; the way-point added (None: none).  O(tracks)."""
        key = int(candidate.id)
        if self.t0 is None or key in self._looked:
            return None
        self._looked.add(key)
        goal = SeenTrack.of(candidate)
        others = _other_tracks([SeenTrack.of(tr) for tr in tracks], goal)
        hiders = [tr for tr in others if tr.hides]
        rel = np.asarray(pose4[:2], float) - goal.xy
        base = math.atan2(rel[1], rel[0]) if float(np.linalg.norm(rel)) > 1e-6 else float(pose4[3]) + math.pi
        angles = [base] + [base + s * _TURN_STEP * k for k in range(1, _TURN_STEPS) for s in (1.0, -1.0)]
        spots = [goal.xy + self.cfg.search_standoff * np.array([math.cos(a), math.sin(a)]) for a in angles]
        clear = [
            v
            for v in spots
            if _way_clearance(v, v, others) >= self.cfg.search_clearance
            and _way_clearance(v, goal.xy, hiders) >= _SIGHT_CLEAR
        ]
        v = clear[0] if clear else spots[0]
        z = float((self.origin if self.origin is not None else pose4)[2])
        yaw = math.atan2(float(goal.xy[1] - v[1]), float(goal.xy[0] - v[0]))
        self._look = Waypoint((float(v[0]), float(v[1]), z, float(yaw)), "look at goal")
        self.plan.insert(self.k, self._look)
        self._leg_t0, self._held = float(t), 0.0
        return self._look

    def confirm(self, t: float, pose4: NDArray[np.float64], candidate: Any, tracks: Sequence[Any]) -> bool:
        """Whether the goal track ``candidate`` (a tracker's track, with ``id``) taken while
        searching may be locked at ``t``: it has been in clear view (``view_clear``, among
        the confirmed ``tracks``) for ``search_dwell`` s on end.  A body glimpsed past an
        occluder's end measures part of itself, and its kind with it; the vehicle goes on to its
        vantage meanwhile."""
        key = int(candidate.id)
        seen = [SeenTrack.of(tr) for tr in tracks]
        if not view_clear(pose4, SeenTrack.of(candidate), seen):
            self._clear.pop(key, None)
            return False
        since = self._clear.setdefault(key, float(t))
        return float(t) - since >= self.cfg.search_dwell

    def _replace_vantages(self, pose4: NDArray[np.float64], seen: list[SeenTrack]) -> None:
        """The stage's sides not yet looked from planned anew among the tracks confirmed since
        (a body that came into view may block a vantage, its line of sight or the way)."""
        was = self._occ
        if was is None or self.origin is None:
            return
        self._n_seen = len(seen)
        near = [tr for tr in seen if float(np.linalg.norm(tr.xy - was.xy)) <= _SAME_TRACK]
        occ = min(near, key=lambda tr: float(np.linalg.norm(tr.xy - was.xy))) if near else was
        self.plan = around_waypoints(
            self.origin, occ, _other_tracks(seen, occ), self.cfg, at=pose4, skip=sorted(self._done)
        )
        if self._look is not None:  # a pending look at a goal track goes first still
            self.plan.insert(0, self._look)
        self.k = 0
        self._occ = occ

    def summary(self) -> str:
        """What the search did, for the reason a run gives up."""
        if not self.visited:
            return "no way-point reached"
        return ", ".join(f"{v['label']} ({'reached' if v['reached'] else 'not reached'})" for v in self.visited)
