"""The pick world's bodies: the seabed, the three objects and their hydrostatics (Santos et al. §V).

:class:`PickWorld` lays a box, a stone and a vessel on a seabed on one PyBullet
client: the target is dynamic and receives the buoyancy force ``rho V g`` each
physics step, the two distractors are static scenery.  :class:`ObjectSpec`
holds an object's geometry and material.  The task around it (the held I-AUV,
the success checks) is :class:`scenarios.pick.PickTask`; every name here is
exported there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pybullet as pb
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from cogskills.labels import OBJECTS
from cogskills.validation import ValidationError, check_array

__all__ = ["GRAVITY", "LIFT_HEIGHT", "OBJECT_SPECS", "PICK_OBJECTS", "WATER_DENSITY", "ObjectSpec", "PickWorld"]

#: sea water density, kg / m^3
WATER_DENSITY = 1025.0
#: gravitational acceleration, m / s^2
GRAVITY = 9.81
#: minimum lift of the object's lowest point above the seabed for a pick-up, m
LIFT_HEIGHT = 0.10
#: the objects of the pick task, in canonical order
PICK_OBJECTS: tuple[str, ...] = ("box", "stone", "vessel")
#: half extents of the seabed slab, m; its friction coefficient; its colour (RGBA)
SEABED_HALF_SIZE = (3.0, 3.0, 0.05)
SEABED_FRICTION = 0.6
SEABED_COLOR = (0.76, 0.70, 0.50, 1.0)
#: the target's contact friction besides its lateral one (Bullet's spinning and rolling
#: coefficients, m) and its velocity damping (Bullet's linear and angular damping)
OBJECT_SPINNING_FRICTION = 0.002
OBJECT_ROLLING_FRICTION = 0.0005
OBJECT_DAMPING = 0.6


@dataclass(frozen=True)
class ObjectSpec:
    """Geometry and material of one pick object.

    Parameters
    ----------
    name : str
        Object label (``box``, ``stone``, ``vessel``).
    shape : {"box", "hull", "cylinder"}
        Collision primitive; ``hull`` is a convex hull of a perturbed ellipsoid.
    size : tuple of float, shape (3,)
        Full extents along the object's x, y, z axes, m (for a cylinder:
        diameter, diameter, height).
    mass : float
        Dry mass, kg.
    friction : float
        Lateral (Coulomb) friction coefficient.
    color : tuple of float, shape (4,)
        RGBA for snapshots.
    """

    name: str
    shape: str
    size: tuple[float, float, float]
    mass: float
    friction: float
    color: tuple[float, float, float, float]
    hull_seed: int = 0

    @cached_property
    def volume(self) -> float:
        """Displaced volume, m^3 (closed form per primitive; the hull's own for a hull)."""
        sx, sy, sz = self.size
        if self.shape == "box":
            return sx * sy * sz
        if self.shape == "cylinder":
            return math.pi * (sx / 2) ** 2 * sz
        return float(ConvexHull(self.hull_points()).volume)

    @property
    def apparent_weight(self) -> float:
        """Weight in water :math:`(m - \\rho V) g`, N (positive: it sinks)."""
        return (self.mass - WATER_DENSITY * self.volume) * GRAVITY

    def hull_points(self) -> NDArray[np.float64]:
        """Vertices (k, 3) of the stone's hull: a fixed, seeded lumpy ellipsoid."""
        rng = np.random.default_rng(self.hull_seed)
        u = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
        v = np.linspace(-0.42 * np.pi, 0.42 * np.pi, 6)
        uu, vv = np.meshgrid(u, v)
        dirs = np.stack([np.cos(vv) * np.cos(uu), np.cos(vv) * np.sin(uu), np.sin(vv)], axis=-1).reshape(-1, 3)
        dirs = np.vstack([dirs, [0, 0, 1], [0, 0, -1]])
        lump = 1.0 + 0.08 * rng.uniform(-1, 1, size=(dirs.shape[0], 1))
        pts = dirs * lump * (np.asarray(self.size) / 2)
        # a flattened base: stones rest on a facet, not on a point
        pts[:, 2] = np.maximum(pts[:, 2], -0.8 * self.size[2] / 2)
        vertices: NDArray[np.float64] = pts
        return vertices


#: the three objects: distinct shapes, sizes and apparent weights (2.5-6 N in water);
#: each fits the open jaw (0.10 m) across its y extent
OBJECT_SPECS: Mapping[str, ObjectSpec] = {
    "box": ObjectSpec("box", "box", (0.18, 0.06, 0.09), 1.35, 0.8, (0.85, 0.55, 0.15, 1.0)),
    "stone": ObjectSpec("stone", "hull", (0.11, 0.065, 0.05), 0.5, 0.9, (0.45, 0.45, 0.42, 1.0), hull_seed=7),
    "vessel": ObjectSpec("vessel", "cylinder", (0.065, 0.065, 0.20), 0.95, 0.7, (0.55, 0.25, 0.20, 1.0)),
}


def _check_object(name: str) -> ObjectSpec:
    OBJECTS.check(name)
    if name not in OBJECT_SPECS:
        raise ValidationError(f"object {name!r} is not in the pick world; expected one of {', '.join(PICK_OBJECTS)}")
    return OBJECT_SPECS[name]


def _outward_triangles(pts: NDArray[np.float64]) -> NDArray[np.int64]:
    """Hull facets (k, 3) wound counter-clockwise seen from outside (for rendering)."""
    hull = ConvexHull(pts)
    tri = hull.simplices.copy()
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    normal = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normal, a - pts.mean(axis=0)) < 0
    tri[inward] = tri[inward][:, ::-1]
    facets: NDArray[np.int64] = tri
    return facets


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def make_object_body(
    client: int, spec: ObjectSpec, xy: Sequence[float] | NDArray[np.float64], yaw: float, seabed_z: float, static: bool
) -> int:
    """A PyBullet body of ``spec`` resting on the seabed at ``xy (2,)``, turned by ``yaw`` (rad).

    A static body (mass 0) is scenery; a dynamic one starts 2 mm above the seabed
    and settles.  Returns the body id on ``client``.
    """
    c = client
    sx, sy, sz = spec.size
    if spec.shape == "box":
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], rgbaColor=spec.color, physicsClientId=c
        )
        z0 = sz / 2
    elif spec.shape == "cylinder":
        col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=sx / 2, height=sz, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=sx / 2, length=sz, rgbaColor=spec.color, physicsClientId=c)
        z0 = sz / 2
    else:
        pts = spec.hull_points()
        col = pb.createCollisionShape(pb.GEOM_MESH, vertices=pts.tolist(), physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=pts.tolist(),
            indices=_outward_triangles(pts).ravel().tolist(),
            rgbaColor=spec.color,
            physicsClientId=c,
        )
        z0 = -float(pts[:, 2].min())
    body = pb.createMultiBody(
        0.0 if static else spec.mass,
        col,
        vis,
        basePosition=[float(xy[0]), float(xy[1]), seabed_z + z0 + (0.0 if static else 0.002)],
        baseOrientation=_yaw_quat(yaw),
        physicsClientId=c,
    )
    pb.changeDynamics(
        body,
        -1,
        lateralFriction=spec.friction,
        spinningFriction=OBJECT_SPINNING_FRICTION,
        rollingFriction=OBJECT_ROLLING_FRICTION,
        linearDamping=OBJECT_DAMPING,
        angularDamping=OBJECT_DAMPING,
        physicsClientId=c,
    )
    return int(body)


@dataclass
class PickWorld:
    """Seabed, target object and two distractors (static scenery) on one PyBullet client.

    Parameters
    ----------
    client : int
        PyBullet physics client id; every call goes to it.
    target : str
        The object to pick or push (``box``, ``stone``, ``vessel``).
    centre : array-like, shape (2,)
        Nominal target position (x, y) on the seabed, world frame, m.
    seabed_z : float
        Height of the seabed surface, m.
    rng : numpy.random.Generator
        Source of the seeded placement jitter.
    jitter : float
        Half-width of the uniform position jitter, m.
    yaw : float
        Nominal heading of the target, rad.
    yaw_jitter : float
        Half-width of the uniform heading jitter, rad.

    Attributes
    ----------
    body_ids : dict
        Body id per object name.
    start_positions : dict
        Resting position (3,) per object after settling.
    """

    client: int
    target: str
    centre: Sequence[float] | NDArray[np.float64]
    seabed_z: float
    rng: np.random.Generator
    jitter: float = 0.03
    yaw: float = 0.0
    yaw_jitter: float = 0.15
    body_ids: dict[str, int] = field(default_factory=dict, init=False)
    start_positions: dict[str, NDArray[np.float64]] = field(default_factory=dict, init=False)
    seabed_id: int = field(default=-1, init=False)

    def __post_init__(self) -> None:
        self.spec = _check_object(self.target)
        centre = check_array("centre", self.centre, shape=(2,))
        self.seabed_id = self._make_seabed(centre)
        xy = centre + self.rng.uniform(-self.jitter, self.jitter, size=2)
        yaw = self.yaw + float(self.rng.uniform(-self.yaw_jitter, self.yaw_jitter))
        self.target_yaw = yaw
        # distractors aside, out of the arm's path and the laser fan
        others = [n for n in PICK_OBJECTS if n != self.target]
        placements = {self.target: (xy, yaw)}
        for k, name in enumerate(others):
            off = np.array([0.25, (-1.0) ** k * 0.9])
            placements[name] = (centre + off, float(self.rng.uniform(-np.pi, np.pi)))
        for name in PICK_OBJECTS:
            pos_xy, heading = placements[name]
            self.body_ids[name] = self._make_body(OBJECT_SPECS[name], pos_xy, heading, static=name != self.target)
        self.target_id = self.body_ids[self.target]
        # only the target is dynamic: the distractors are scenery (static bodies halve
        # the physics cost of a step)
        self._buoyancy = [(self.target_id, [0.0, 0.0, WATER_DENSITY * self.spec.volume * GRAVITY])]
        self.settle()

    # ---------------------------------------------------------------- bodies
    def _make_seabed(self, centre: NDArray[np.float64]) -> int:
        """The seabed: a static slab :data:`SEABED_HALF_SIZE` whose top is at :attr:`seabed_z`, under ``centre``."""
        c = self.client
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(SEABED_HALF_SIZE), physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=list(SEABED_HALF_SIZE), rgbaColor=list(SEABED_COLOR), physicsClientId=c
        )
        body = pb.createMultiBody(
            0.0,
            col,
            vis,
            basePosition=[centre[0], centre[1], self.seabed_z - SEABED_HALF_SIZE[2]],
            physicsClientId=c,
        )
        pb.changeDynamics(body, -1, lateralFriction=SEABED_FRICTION, physicsClientId=c)
        return int(body)

    def _make_body(self, spec: ObjectSpec, xy: NDArray[np.float64], yaw: float, static: bool = False) -> int:
        return make_object_body(self.client, spec, xy, yaw, self.seabed_z, static)

    def apply_hydrostatics(self) -> None:
        """Buoyancy ``rho V g`` upwards at the target's centre; call before every step."""
        c = self.client
        for body, lift in self._buoyancy:
            pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=c)
            pb.applyExternalForce(body, -1, lift, pos, pb.WORLD_FRAME, physicsClientId=c)

    def settle(self, steps: int = 120) -> None:
        """Let the objects come to rest on the seabed; record their start positions."""
        for _ in range(steps):
            self.apply_hydrostatics()
            pb.stepSimulation(physicsClientId=self.client)
        self._start_poses = {}
        for name, body in self.body_ids.items():
            self.start_positions[name] = self.position(name)
            self._start_poses[name] = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)

    def reset(self) -> None:
        """Put every object back where it came to rest, at rest."""
        for name, body in self.body_ids.items():
            pos, orn = self._start_poses[name]
            pb.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.client)
            pb.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.client)

    # ---------------------------------------------------------------- state
    def position(self, name: str | None = None) -> NDArray[np.float64]:
        """Centre of mass (3,) of an object (the target by default), world frame, m."""
        body = self.body_ids[name or self.target]
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return np.asarray(pos, dtype=float)

    def pose(self, name: str | None = None) -> tuple[NDArray[np.float64], float]:
        """Position (3,) and heading (rad) of an object (the target by default)."""
        body = self.body_ids[name or self.target]
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        return np.asarray(pos, dtype=float), float(yaw)

    def lowest_point(self, name: str | None = None) -> float:
        """Height of the object's lowest point above the seabed, m (its AABB's bottom)."""
        body = self.body_ids[name or self.target]
        lo, _ = pb.getAABB(body, physicsClientId=self.client)
        return float(lo[2] - self.seabed_z)

    def top_height(self, name: str | None = None) -> float:
        """Height of the object's top above the seabed, m."""
        body = self.body_ids[name or self.target]
        _, hi = pb.getAABB(body, physicsClientId=self.client)
        return float(hi[2] - self.seabed_z)

    def touching(self, body: int, link: int) -> bool:
        """True when the target touches ``link`` of ``body``."""
        pts = pb.getContactPoints(self.target_id, body, -1, link, physicsClientId=self.client)
        return len(pts) > 0

    def held(self, body: int, finger_links: Sequence[int]) -> bool:
        """True when the target touches every finger link of the jaw."""
        return all(self.touching(body, link) for link in finger_links)

    def lifted(self, height: float = LIFT_HEIGHT) -> bool:
        """True when the target's lowest point is at least ``height`` above the seabed."""
        return self.lowest_point() >= height

    def displacement_along(self, direction: Sequence[float] | NDArray[np.float64]) -> float:
        """Horizontal displacement of the target since the start along ``direction``, m."""
        d = check_array("direction", direction, shape=(2,))
        norm = float(np.linalg.norm(d))
        if norm == 0:
            raise ValidationError("direction must be a non-zero 2-vector (x, y)")
        moved = self.position()[:2] - self.start_positions[self.target][:2]
        return float(moved @ (d / norm))
