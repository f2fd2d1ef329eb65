"""Seeded layouts of the open pick scenes: objects, obstacles, the mission, the vehicle's start.

A layout is drawn before any simulation and is pure data: one to three objects
of distinct kinds (box, stone, vessel) at seeded positions and headings in a
square work area, with a minimum spacing; beside some of them a seeded
obstacle (a rock or a wall segment).  The mission names the kind of the goal
object only (and, for a push, a horizontal direction); the vehicle starts at a
seeded pose 1.5-3 m from the goal.

Each part has its own random stream derived from the seed (``[seed, 40]``
objects, ``[seed, 41]`` obstacles, ``[seed, 42]`` the goal, ``[seed, 43]`` the
push direction, ``[seed, 44]`` the vehicle's start, ``[seed, 45]`` the seabed's
depth), so the objects and obstacles never depend on the mission, and the
mission never on a grasp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from cogskills.validation import ValidationError

from ._pick_world import OBJECT_SPECS, PICK_OBJECTS, ObjectSpec

__all__ = [
    "MIN_SPACING",
    "WORK_AREA",
    "Obstacle",
    "SceneLayout",
    "SceneMission",
    "SceneObject",
    "draw_layout",
    "footprint",
    "overlaps",
    "swept_footprint",
]

#: half-width of the square work area the objects lie in, m
WORK_AREA = 1.6
#: minimum distance between two objects' centres, m
MIN_SPACING = 0.9
#: probabilities of 0, 1 and 2 obstacles beside an object
OBSTACLE_COUNTS = (0.1, 0.5, 0.4)
#: range of the gap between an object's centre and an obstacle's near side, m
OBSTACLE_DISTANCE = (0.15, 0.5)
#: probability that an obstacle is a wall segment (else a rock)
WALL_RATE = 0.6
#: smallest gap between an obstacle's footprint and an object's, m (no contact at the start)
OBSTACLE_GAP = 0.12
#: range of the vehicle's start distance from the goal object, m
START_DISTANCE = (1.5, 3.0)
#: range of the vehicle centre's start height above the seabed, m
START_HEIGHT = (1.2, 1.6)
#: length of a push's path that must be clear of scenery: the push (0.2 m) and a 0.1 m margin
PUSH_PATH = 0.30
#: half-width of the seeded seabed depth (world z of the seabed), m
SEABED_DEPTH_SPREAD = 0.5
#: the vehicle's collision box (length, width, height), m (scenarios._urdf)
VEHICLE_SIZE = (1.5, 1.0, 1.0)

_ROCK_COLOR = (0.36, 0.34, 0.30, 1.0)
_WALL_COLOR = (0.50, 0.50, 0.52, 1.0)


@dataclass(frozen=True)
class SceneObject:
    """An object on the seabed: its kind, centre ``xy (2,)`` and heading (rad), world frame."""

    kind: str
    xy: tuple[float, float]
    yaw: float

    def __post_init__(self) -> None:
        if self.kind not in OBJECT_SPECS:
            raise ValidationError(f"SceneObject.kind must be one of {', '.join(PICK_OBJECTS)}, got {self.kind!r}")
        _check_pose("SceneObject", self.xy, self.yaw)

    @property
    def spec(self) -> ObjectSpec:
        """The object's geometry and material."""
        return OBJECT_SPECS[self.kind]


@dataclass(frozen=True)
class Obstacle:
    """Static scenery beside an object: a ``rock`` (a lumpy hull) or a ``wall`` segment (a slab).

    ``spec`` carries its size (length, thickness, height), m; ``xy (2,)`` and
    ``yaw`` its footprint's centre and heading, world frame.
    """

    kind: str
    xy: tuple[float, float]
    yaw: float
    spec: ObjectSpec

    def __post_init__(self) -> None:
        if self.kind not in ("rock", "wall"):
            raise ValidationError(f"Obstacle.kind must be 'rock' or 'wall', got {self.kind!r}")
        _check_pose("Obstacle", self.xy, self.yaw)

    @property
    def height(self) -> float:
        """Height above the seabed, m."""
        return float(self.spec.size[2])


@dataclass(frozen=True)
class SceneMission:
    """What the mission asks: ``action`` (``pick-up`` or ``push``) of the ``object`` kind;
    a push's horizontal ``direction (2,)`` (world unit vector), None for a pick-up."""

    action: str
    object: str
    direction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.action not in ("pick-up", "push"):
            raise ValidationError(f"SceneMission.action must be 'pick-up' or 'push', got {self.action!r}")
        if self.object not in OBJECT_SPECS:
            raise ValidationError(f"SceneMission.object must be one of {', '.join(PICK_OBJECTS)}, got {self.object!r}")
        if (self.direction is None) != (self.action == "pick-up"):
            raise ValidationError("SceneMission.direction: give a push a direction (x, y) and a pick-up none")
        if self.direction is not None and abs(math.hypot(*self.direction) - 1.0) > 1e-6:
            raise ValidationError(f"SceneMission.direction must be a unit 2-vector, got {self.direction!r}")


@dataclass(frozen=True)
class SceneLayout:
    """One open scene, before simulation.

    Attributes
    ----------
    seed : int
    seabed_z : float
        World height of the seabed, m.
    objects : tuple of SceneObject
    obstacles : tuple of Obstacle
    goal : int
        Index in ``objects`` of the object the mission names.
    mission : SceneMission
    start_pose : tuple of float, shape (4,)
        The vehicle's start ``(x, y, z, yaw)``, world frame.
    """

    seed: int
    seabed_z: float
    objects: tuple[SceneObject, ...]
    obstacles: tuple[Obstacle, ...]
    goal: int
    mission: SceneMission
    start_pose: tuple[float, float, float, float]

    @property
    def goal_object(self) -> SceneObject:
        """The object the mission names."""
        return self.objects[self.goal]


def _check_pose(owner: str, xy: tuple[float, float], yaw: float) -> None:
    if len(xy) != 2 or not all(math.isfinite(v) for v in (*xy, yaw)):
        raise ValidationError(f"{owner}: xy must be 2 finite numbers (m) and yaw finite (rad), got {xy!r}, {yaw!r}")


# ------------------------------------------------------------------ geometry
def footprint(
    xy: NDArray[np.float64] | tuple[float, float], yaw: float, length: float, width: float
) -> NDArray[np.float64]:
    """Corners (4, 2) of a rectangle centred at ``xy`` with its ``length`` along the heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = np.array([c, s]) * length / 2, np.array([-s, c]) * width / 2
    p = np.asarray(xy, float)
    return np.array([p + u + v, p - u + v, p - u - v, p + u - v])


def overlaps(a: NDArray[np.float64], b: NDArray[np.float64], gap: float = 0.0) -> bool:
    """True when convex polygons ``a (n, 2)`` and ``b (m, 2)`` come closer than ``gap`` (separating axes)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        pa, pb_ = a @ normals.T, b @ normals.T
        if np.any((pa.min(axis=0) > pb_.max(axis=0) + gap) | (pb_.min(axis=0) > pa.max(axis=0) + gap)):
            return False
    return True


def _object_footprint(obj: SceneObject | Obstacle) -> NDArray[np.float64]:
    sx, sy, _ = obj.spec.size
    return footprint(obj.xy, obj.yaw, sx, sy)


# ------------------------------------------------------------------ drawing
def _draw_objects(seed: int, n: int) -> tuple[SceneObject, ...]:
    rng = np.random.default_rng([seed, 40])
    kinds = [PICK_OBJECTS[i] for i in rng.permutation(len(PICK_OBJECTS))[:n]]
    placed: list[SceneObject] = []
    for kind in kinds:
        for _ in range(200):
            xy = rng.uniform(-WORK_AREA, WORK_AREA, 2)
            if all(math.dist(xy, o.xy) >= MIN_SPACING for o in placed):
                break
        else:  # pragma: no cover - three objects always fit in the area
            raise RuntimeError("no room for the objects")
        placed.append(SceneObject(kind, (float(xy[0]), float(xy[1])), float(rng.uniform(-math.pi, math.pi))))
    return tuple(placed)


def _obstacle_spec(kind: str, rng: np.random.Generator) -> ObjectSpec:
    if kind == "rock":
        size = (float(rng.uniform(0.25, 0.5)), float(rng.uniform(0.2, 0.4)), float(rng.uniform(0.12, 0.45)))
        return ObjectSpec("rock", "hull", size, 0.0, 0.9, _ROCK_COLOR, hull_seed=int(rng.integers(1 << 16)))
    size = (float(rng.uniform(0.8, 1.5)), 0.12, float(rng.uniform(0.5, 0.9)))
    return ObjectSpec("wall", "box", size, 0.0, 0.8, _WALL_COLOR)


def _draw_obstacles(seed: int, objects: tuple[SceneObject, ...]) -> tuple[Obstacle, ...]:
    """Beside each object 0-2 obstacles (:data:`OBSTACLE_COUNTS`): a rock or a wall segment at a
    seeded bearing, kept :data:`OBSTACLE_GAP` from every object's footprint."""
    rng = np.random.default_rng([seed, 41])
    out: list[Obstacle] = []
    for obj in objects:
        for _ in range(int(rng.choice(3, p=OBSTACLE_COUNTS))):
            ob = _place_obstacle(obj, objects, rng)
            if ob is not None:
                out.append(ob)
    return tuple(out)


def _place_obstacle(obj: SceneObject, objects: tuple[SceneObject, ...], rng: np.random.Generator) -> Obstacle | None:
    """One obstacle beside ``obj`` clear of every object (None: no room in 50 draws)."""
    kind = "wall" if rng.uniform() < WALL_RATE else "rock"
    spec = _obstacle_spec(kind, rng)
    if True:
        for _ in range(50):
            bearing = float(rng.uniform(-math.pi, math.pi))
            dist = float(rng.uniform(*OBSTACLE_DISTANCE)) + spec.size[1] / 2
            xy = np.asarray(obj.xy) + dist * np.array([math.cos(bearing), math.sin(bearing)])
            # a wall runs roughly across the bearing (it stands beside the object), a rock at any heading
            yaw = (
                bearing + math.pi / 2 + float(rng.uniform(-0.5, 0.5))
                if kind == "wall"
                else float(rng.uniform(-math.pi, math.pi))
            )
            ob = Obstacle(kind, (float(xy[0]), float(xy[1])), float(yaw), spec)
            if not any(overlaps(_object_footprint(ob), _object_footprint(o), OBSTACLE_GAP) for o in objects):
                return ob
    return None


def _draw_start(seed: int, goal: SceneObject, scenery: list[NDArray[np.float64]]) -> tuple[float, float, float, float]:
    """The vehicle's start: 1.5-3 m from the goal at a seeded bearing, heading toward it
    within 0.6 rad, its hull clear of every footprint (x, y, height above the seabed, yaw)."""
    rng = np.random.default_rng([seed, 44])
    length, width, _ = VEHICLE_SIZE
    for _ in range(200):
        dist = float(rng.uniform(*START_DISTANCE))
        bearing = float(rng.uniform(-math.pi, math.pi))
        xy = np.asarray(goal.xy) + dist * np.array([math.cos(bearing), math.sin(bearing)])
        yaw = bearing + math.pi + float(rng.uniform(-0.6, 0.6))
        hull = footprint(xy, yaw, length, width)
        if not any(overlaps(hull, f, 0.1) for f in scenery):
            return (
                float(xy[0]),
                float(xy[1]),
                float(rng.uniform(*START_HEIGHT)),
                float(math.remainder(yaw, 2 * math.pi)),
            )
    raise RuntimeError("no free start pose")  # pragma: no cover - the area is sparse


def swept_footprint(obj: SceneObject, direction: NDArray[np.float64], travel: float) -> NDArray[np.float64]:
    """Footprint (n, 2) ``obj`` sweeps when moved ``travel`` m along ``direction (2,)`` (a convex hull)."""
    a = _object_footprint(obj)
    pts = np.vstack([a, a + np.asarray(direction, float) * travel])
    swept: NDArray[np.float64] = pts[ConvexHull(pts).vertices]
    return swept


def _draw_direction(seed: int, goal: SceneObject, scenery: list[NDArray[np.float64]]) -> tuple[float, float]:
    """A push's direction: the first of up to 8 seeded headings whose path (:data:`PUSH_PATH`) is clear
    of the other footprints (a mission asks for a push that can be made), else the last drawn."""
    rng = np.random.default_rng([seed, 43])
    for _ in range(8):
        a = float(rng.uniform(-math.pi, math.pi))
        d = np.array([math.cos(a), math.sin(a)])
        if not any(overlaps(swept_footprint(goal, d, PUSH_PATH), f) for f in scenery):
            break
    return float(d[0]), float(d[1])


def draw_layout(seed: int, *, objects: int | None = None, action: str = "pick-up") -> SceneLayout:
    """The open scene of ``seed`` (see the module docstring).

    Parameters
    ----------
    seed : int
    objects : int, optional
        How many objects (1-3); seeded when None.
    action : {"pick-up", "push"}
        The mission's action; the objects and obstacles are the same for both.
    """
    if objects is not None and (not isinstance(objects, (int, np.integer)) or not 1 <= int(objects) <= 3):
        raise ValidationError(f"objects must be 1, 2 or 3 (or None: seeded), got {objects!r}")
    if action not in ("pick-up", "push"):
        raise ValidationError(f"action must be 'pick-up' or 'push', got {action!r}")
    seed = int(seed)
    n = int(objects) if objects is not None else int(np.random.default_rng([seed, 39]).integers(1, 4))
    objs = _draw_objects(seed, n)
    obstacles = _draw_obstacles(seed, objs)
    goal = int(np.random.default_rng([seed, 42]).integers(n))
    scenery = [_object_footprint(o) for o in objs] + [_object_footprint(o) for o in obstacles]
    direction = (
        _draw_direction(seed, objs[goal], [f for k, f in enumerate(scenery) if k != goal]) if action == "push" else None
    )
    mission = SceneMission(action, objs[goal].kind, direction)
    seabed_z = float(np.random.default_rng([seed, 45]).uniform(-SEABED_DEPTH_SPREAD, SEABED_DEPTH_SPREAD))
    x, y, h, yaw = _draw_start(seed, objs[goal], scenery)
    return SceneLayout(seed, seabed_z, objs, obstacles, goal, mission, (x, y, seabed_z + h, yaw))
