"""MJCF for MuJoCo generated from the shipped URDF files, so both engines read one description.

The PyBullet worlds load ``scenarios/urdf/*.urdf`` (written by
:mod:`scenarios._urdf`); the MuJoCo worlds parse the same files here and
translate them, element by element, to one MJCF model: masses, inertias and
their origins, collision and visual shapes (boxes, cylinders, spheres),
joint axes, origins and limits.  Nothing is restated, so a change of a
dimension or a mass in ``scenarios._urdf`` reaches both engines.

Translation rules (PyBullet's defaults are kept where MuJoCo's differ):

* a URDF link is a MuJoCo body; a fixed joint welds its child into the
  parent (a body without a joint), a revolute or prismatic joint becomes a
  ``hinge`` or ``slide`` joint with the URDF limits; the base of a floating
  robot gets a ``freejoint``, the base of a fixed one hangs from the world;
* link order is PyBullet's (depth first, children in file order), so a
  link's index is the same in both engines;
* collision shapes collide only with other loaded bodies (PyBullet loads
  without self-collision): the body loaded ``k``-th gets its own contact bit;
  visual shapes never collide; the ray casts of the sensors see collision
  shapes only (geom group :data:`COLLISION_GROUP`), as PyBullet's ray tests do;
* inertia always comes from the file (``URDF_USE_INERTIA_FROM_FILE``), the
  sliding friction of a contact is PyBullet's (:data:`FRICTION`) and the contacts
  are stiff (:data:`CONTACT_SOLREF`, :data:`CONTACT_SOLIMP`), near PyBullet's rigid ones;
  a link given another friction (:class:`Friction`: PyBullet's lateral, spinning and
  rolling coefficients) collides through explicit contact pairs, one with each
  collision shape of another body, each carrying Bullet's combined coefficients
  (:meth:`Friction.combine`), since MuJoCo's own rule (the larger of two geoms') is not Bullet's;
* a body described in code rather than in a file (the pick world's seabed and
  objects) is a :class:`UrdfRobot` of one link, a convex hull among its shapes as a
  ``mesh`` of its vertices;
* every movable joint carries a velocity motor as PyBullet's (a constraint that
  holds the joint's velocity at a target up to a force limit): a fixed tendon
  between the joint and a reference joint turned at the target velocity, whose
  dry friction (``frictionloss``) is the force limit (:func:`_motor`); the wrist's
  fixed joint (any fixed joint) carries a force and a torque sensor at the
  child link's centre of mass (axes of the link frame), where PyBullet reports
  a joint's reaction.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BODY_FRICTION",
    "COLLISION_GROUP",
    "DEFAULT_FRICTION",
    "FRICTION",
    "Friction",
    "UrdfJoint",
    "UrdfLink",
    "UrdfRobot",
    "PlacedRobot",
    "Shape",
    "parse_urdf",
    "mjcf",
    "rpy_to_quat",
]

#: geom group of the collision shapes (the ray casts look at this group only)
COLLISION_GROUP = 3
#: PyBullet's default lateral friction of a body
BODY_FRICTION = 0.5
#: sliding friction of every collision shape: Bullet gives a contact the product of its two
#: bodies' frictions (0.25), MuJoCo the larger of its two geoms', so each geom gets the product
FRICTION = BODY_FRICTION * BODY_FRICTION
#: contact softness (time constant s, damping ratio; impedance): stiff enough that the tool
#: sinks into the T-bar by microns, as in PyBullet's rigid contacts (measured: 0.004 mm against
#: PyBullet's 0.04 mm; MuJoCo's defaults, (0.02, 1) and (0.9, 0.95), let it sink 0.2 mm)
CONTACT_SOLREF = (0.01, 1.0)
CONTACT_SOLIMP = (0.99, 0.99, 0.001)
#: armature of a motor's reference joint (kg m² or kg): its velocity is the motor's target
REFERENCE_ARMATURE = 1e7
#: constraint softness of the motors' friction (time constant s, damping ratio; impedance)
MOTOR_SOLREF = (0.01, 1.0)
MOTOR_SOLIMP = (0.9999, 0.9999, 0.001)
#: the constraint solver's tolerance (MuJoCo's default 1e-8 stops before a motor holds its target)
SOLVER_TOLERANCE = 1e-12

_JOINT_KIND = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}


def _floats(text: str | None, n: int = 3, default: float = 0.0) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    vals = tuple(float(v) for v in text.split())
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers in a URDF attribute, got {text!r}")
    return vals


def rpy_to_quat(rpy: Sequence[float]) -> NDArray[np.float64]:
    """Quaternion ``(w, x, y, z)`` of URDF roll-pitch-yaw (fixed axes: ``Rz(y) Ry(p) Rx(r)``)."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


@dataclass(frozen=True)
class Shape:
    """One URDF visual or collision: geometry type, sizes (MJCF convention), pose, colour.

    A ``mesh`` (a body made in code, not from a file) has no sizes and its
    ``vertices`` (k, 3); MuJoCo collides and draws their convex hull, as
    PyBullet does a mesh given by vertices.
    """

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, ...]
    rpy: tuple[float, ...]
    rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    vertices: tuple[tuple[float, float, float], ...] = ()


@dataclass
class UrdfLink:
    """A URDF link: inertial (mass kg, origin (3,), principal inertia (3,)) and shapes."""

    name: str
    mass: float = 0.0
    com: tuple[float, ...] = (0.0, 0.0, 0.0)
    inertia: tuple[float, ...] = (0.0, 0.0, 0.0)
    visuals: list[Shape] = field(default_factory=list)
    collisions: list[Shape] = field(default_factory=list)


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF joint: kind (``revolute``, ``prismatic``, ``fixed``), links, origin, axis, limits."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, ...]
    rpy: tuple[float, ...]
    axis: tuple[float, ...]
    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass
class UrdfRobot:
    """A parsed URDF: its links by name, its joints in PyBullet's index order, its root link."""

    name: str
    root: str
    links: dict[str, UrdfLink]
    joints: list[UrdfJoint]


def _shape(el: ET.Element, materials: dict[str, tuple[float, float, float, float]]) -> Shape:
    origin = el.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"))
    rpy = _floats(None if origin is None else origin.get("rpy"))
    geom = el.find("geometry")
    if geom is None or len(geom) != 1:
        raise ValueError("a URDF visual or collision needs exactly one geometry")
    g = geom[0]
    if g.tag == "box":
        size = tuple(0.5 * v for v in _floats(g.get("size")))
    elif g.tag == "cylinder":
        size = (float(g.get("radius", "0")), 0.5 * float(g.get("length", "0")))
    elif g.tag == "sphere":
        size = (float(g.get("radius", "0")),)
    else:
        raise ValueError(f"URDF geometry {g.tag!r} has no MJCF translation here")
    rgba = (0.5, 0.5, 0.5, 1.0)
    mat = el.find("material")
    if mat is not None:
        rgba = materials.get(mat.get("name", ""), rgba)
    return Shape(g.tag, size, xyz, rpy, rgba)


def _link(el: ET.Element, materials: dict[str, tuple[float, float, float, float]]) -> UrdfLink:
    link = UrdfLink(el.get("name", ""))
    inertial = el.find("inertial")
    if inertial is not None:
        origin, mass, inertia = inertial.find("origin"), inertial.find("mass"), inertial.find("inertia")
        link.mass = float(mass.get("value", "0")) if mass is not None else 0.0
        link.com = _floats(None if origin is None else origin.get("xyz"))
        if inertia is not None:
            link.inertia = tuple(float(inertia.get(k, "0")) for k in ("ixx", "iyy", "izz"))
    link.visuals = [_shape(v, materials) for v in el.findall("visual")]
    link.collisions = [_shape(c, materials) for c in el.findall("collision")]
    return link


def _joint(el: ET.Element) -> UrdfJoint:
    origin, axis, limit = el.find("origin"), el.find("axis"), el.find("limit")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None:
        raise ValueError(f"URDF joint {el.get('name')!r} needs a parent and a child")
    lim = {} if limit is None else limit.attrib
    return UrdfJoint(
        name=el.get("name", ""),
        kind=el.get("type", "fixed"),
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        xyz=_floats(None if origin is None else origin.get("xyz")),
        rpy=_floats(None if origin is None else origin.get("rpy")),
        axis=(1.0, 0.0, 0.0) if axis is None else _floats(axis.get("xyz")),
        lower=float(lim.get("lower", "0")),
        upper=float(lim.get("upper", "0")),
        effort=float(lim.get("effort", "0")),
        velocity=float(lim.get("velocity", "0")),
    )


def parse_urdf(text: str) -> UrdfRobot:
    """Parse URDF ``text``: links, joints in PyBullet's order (depth first, file order), the root."""
    root = ET.fromstring(text)
    materials: dict[str, tuple[float, float, float, float]] = {}
    for m in root.findall("material"):
        color = m.find("color")
        if color is not None:
            r, g, b, a = _floats(color.get("rgba"), 4)
            materials[m.get("name", "")] = (r, g, b, a)
    links = {lk.name: lk for lk in (_link(e, materials) for e in root.findall("link"))}
    joints = [_joint(e) for e in root.findall("joint")]
    children = {j.child for j in joints}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ValueError(f"a URDF needs one root link, found {roots}")
    ordered: list[UrdfJoint] = []

    def visit(link: str) -> None:
        for j in joints:
            if j.parent == link:
                ordered.append(j)
                visit(j.child)

    visit(roots[0])
    return UrdfRobot(root.get("name", "robot"), roots[0], links, ordered)


@dataclass(frozen=True)
class Friction:
    """A link's contact friction as PyBullet's ``changeDynamics`` sets it (Bullet's coefficients).

    ``lateral`` is Coulomb's coefficient; ``spinning`` and ``rolling`` are lengths, m
    (the torque per newton of normal force that resists a turn about the normal and a roll).
    """

    lateral: float = BODY_FRICTION
    spinning: float = 0.0
    rolling: float = 0.0

    def combine(self, other: Friction) -> tuple[float, float, float]:
        """Bullet's rule for a contact of two links: (sliding, torsional, rolling) coefficients.

        Sliding the product of the two lateral coefficients; spinning and rolling each
        ``a.spinning * b.lateral + a.lateral * b.spinning`` (all clamped at Bullet's 10).
        """
        a, b = self, other
        return (
            min(a.lateral * b.lateral, 10.0),
            min(a.spinning * b.lateral + a.lateral * b.spinning, 10.0),
            min(a.rolling * b.lateral + a.lateral * b.rolling, 10.0),
        )


#: PyBullet's friction of a link nobody changed
DEFAULT_FRICTION = Friction()


@dataclass(frozen=True)
class PlacedRobot:
    """A URDF robot as loaded into a world: its prefix, pose (position, quaternion w x y z), base.

    ``frictions`` maps a link's name to its :class:`Friction` where it is not PyBullet's default.
    """

    prefix: str
    robot: UrdfRobot
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    fixed_base: bool
    contact_bit: int
    frictions: dict[str, Friction] = field(default_factory=dict)

    def friction(self, link: str) -> Friction:
        """The friction of ``link`` (PyBullet's default unless changed)."""
        return self.frictions.get(link, DEFAULT_FRICTION)

    @property
    def static(self) -> bool:
        """A fixed base without joints: it never moves."""
        return self.fixed_base and not any(j.kind in _JOINT_KIND for j in self.robot.joints)


def _fmt(v: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


@dataclass
class _Build:
    """What the bodies of a model add besides themselves: mesh assets, contact pairs to make."""

    asset: ET.Element
    #: collision geoms of a link with a changed friction: (geom name, its robot, its friction)
    paired: list[tuple[str, PlacedRobot, Friction]] = field(default_factory=list)
    #: every collision geom: (geom name, its robot, its friction)
    geoms: list[tuple[str, PlacedRobot, Friction]] = field(default_factory=list)


def _shape_attrs(s: Shape, name: str, build: _Build) -> dict[str, str]:
    attrs = {"type": s.kind, "pos": _fmt(s.xyz), "quat": _fmt(rpy_to_quat(s.rpy))}
    if s.kind == "mesh":
        ET.SubElement(build.asset, "mesh", name=name, vertex=" ".join(_fmt(v) for v in s.vertices))
        attrs["mesh"] = name
    else:
        attrs["size"] = _fmt(s.size)
    return attrs


def _geoms(body: ET.Element, link: UrdfLink, placed: PlacedRobot, name: str, build: _Build) -> None:
    others = 0xFFFF & ~placed.contact_bit
    friction = placed.friction(link.name)
    for k, s in enumerate(link.collisions):
        gname = f"{name}/c{k}"
        build.geoms.append((gname, placed, friction))
        # a changed friction cannot be MuJoCo's rule (the larger of the two geoms'): such a
        # geom collides through explicit pairs, each with Bullet's combined friction
        changed = friction != DEFAULT_FRICTION
        if changed:
            build.paired.append((gname, placed, friction))
        attrs = {"name": gname, **_shape_attrs(s, f"{gname}/mesh", build)}
        ET.SubElement(
            body,
            "geom",
            attrib=attrs,
            group=str(COLLISION_GROUP),
            contype="0" if changed else str(placed.contact_bit),
            conaffinity="0" if changed else str(others),
            friction=f"{FRICTION} 0.005 0.0001",
            solref=_fmt(CONTACT_SOLREF),
            solimp=_fmt(CONTACT_SOLIMP),
            rgba="0.5 0.5 0.5 0.25",
        )
    for k, s in enumerate(link.visuals):
        ET.SubElement(
            body,
            "geom",
            attrib=_shape_attrs(s, f"{name}/v{k}/mesh", build),
            group="1",
            contype="0",
            conaffinity="0",
            rgba=_fmt(s.rgba),
        )


def _pairs(contact: ET.Element, build: _Build) -> None:
    """Explicit contact pairs of every geom with a changed friction and each geom of another body.

    Two bodies that never move (fixed bases without joints) get none.
    """
    done: set[tuple[str, str]] = set()
    for g1, p1, f1 in build.paired:
        for g2, p2, f2 in build.geoms:
            if p2.prefix == p1.prefix or (p1.static and p2.static) or (g2, g1) in done:
                continue
            done.add((g1, g2))
            slide, spin, roll = f1.combine(f2)
            ET.SubElement(
                contact,
                "pair",
                geom1=g1,
                geom2=g2,
                condim="3" if spin == 0 and roll == 0 else "6",
                friction=_fmt((slide, slide, spin, roll, roll)),
                solref=_fmt(CONTACT_SOLREF),
                solimp=_fmt(CONTACT_SOLIMP),
            )


def _body(
    parent: ET.Element, placed: PlacedRobot, link_name: str, sensors: list[tuple[str, str]], build: _Build
) -> None:
    """Add the body of ``link_name`` (already created as ``parent``) and, recursively, its children."""
    robot = placed.robot
    for j in robot.joints:
        if j.parent != link_name:
            continue
        name = f"{placed.prefix}/{j.child}"
        child = ET.SubElement(parent, "body", name=name, pos=_fmt(j.xyz), quat=_fmt(rpy_to_quat(j.rpy)))
        _inertial(child, robot.links[j.child])
        if j.kind in _JOINT_KIND:
            jname = f"{placed.prefix}/{j.name}"
            attrs = {"name": jname, "type": _JOINT_KIND[j.kind], "axis": _fmt(j.axis)}
            if j.kind != "continuous":
                attrs.update(limited="true", range=f"{j.lower:.9g} {j.upper:.9g}")
            ET.SubElement(child, "joint", attrib=attrs)
        elif j.kind == "fixed":
            site = f"{placed.prefix}/{j.name}"
            # at the child link's centre of mass: the point PyBullet reports a joint's reaction about
            ET.SubElement(child, "site", name=site, pos=_fmt(robot.links[j.child].com), size="0.005")
            sensors.append((site, f"{placed.prefix}/{j.name}"))
        else:
            raise ValueError(f"URDF joint type {j.kind!r} has no MJCF translation here")
        _geoms(child, robot.links[j.child], placed, name, build)
        _body(child, placed, j.child, sensors, build)


def _inertial(body: ET.Element, link: UrdfLink) -> None:
    if link.mass > 0:
        inertia = tuple(max(v, 1e-9) for v in link.inertia)
        ET.SubElement(body, "inertial", pos=_fmt(link.com), mass=f"{link.mass:.9g}", diaginertia=_fmt(inertia))


def _motor(world: ET.Element, tendons: ET.Element, placed: PlacedRobot, joint: UrdfJoint) -> None:
    """A velocity motor of ``joint``: a reference joint and a tendon whose dry friction ties them.

    The reference joint (on a body of its own, hinged at its centre of mass so gravity
    does not turn it) has an armature of :data:`REFERENCE_ARMATURE`: its velocity,
    set to the motor's target, is not changed by the motor's bounded reaction.  The
    tendon ``q - q_ref`` has a friction loss equal to the motor's force limit, a
    constraint that holds the joint's velocity at the target up to that force.
    """
    name = f"{placed.prefix}/{joint.name}"
    ref = ET.SubElement(world, "body", name=f"{name}/ref")
    ET.SubElement(ref, "inertial", pos="0 0 0", mass="1", diaginertia="1 1 1")
    ET.SubElement(
        ref,
        "joint",
        name=f"{name}/ref",
        type=_JOINT_KIND[joint.kind],
        axis="0 0 1",
        armature=f"{REFERENCE_ARMATURE:g}",
    )
    tendon = ET.SubElement(
        tendons,
        "fixed",
        name=name,
        frictionloss=f"{joint.effort:.9g}",
        solreffriction=_fmt(MOTOR_SOLREF),
        solimpfriction=_fmt(MOTOR_SOLIMP),
    )
    ET.SubElement(tendon, "joint", joint=name, coef="1")
    ET.SubElement(tendon, "joint", joint=f"{name}/ref", coef="-1")


def mjcf(placed: Sequence[PlacedRobot], *, time_step: float, gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> str:
    """The MJCF text of a world holding the ``placed`` robots (in load order).

    Parameters
    ----------
    placed : sequence of PlacedRobot
    time_step : float
        Integration step, s (PyBullet's internal step).
    gravity : sequence of 3 float
        m/s², world frame.
    """
    root = ET.Element("mujoco", model="cogskills")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(
        root,
        "option",
        timestep=f"{time_step:.9g}",
        gravity=_fmt(gravity),
        integrator="implicitfast",
        cone="elliptic",
        # the motors' stiff friction constraints need a converged solve to hold their velocity
        tolerance=f"{SOLVER_TOLERANCE:g}",
        iterations="200",
    )
    # a white background for pictures (PyBullet's snapshots have one)
    asset = ET.SubElement(root, "asset")
    build = _Build(asset)
    ET.SubElement(asset, "texture", type="skybox", builtin="flat", rgb1="1 1 1", rgb2="1 1 1", width="8", height="8")
    world = ET.SubElement(root, "worldbody")
    # a light for pictures only, shining onto the faces turned to -x (the panel's, toward the vehicle)
    ET.SubElement(world, "light", name="sun", directional="true", pos="0 0 5", dir="1 -0.5 -2", diffuse="0.6 0.6 0.6")
    tendons = ET.SubElement(root, "tendon")
    sensor_el = ET.SubElement(root, "sensor")
    for p in placed:
        sensors: list[tuple[str, str]] = []
        name = f"{p.prefix}/{p.robot.root}"
        base = ET.SubElement(world, "body", name=name, pos=_fmt(p.position), quat=_fmt(p.quaternion))
        if not p.fixed_base:
            ET.SubElement(base, "freejoint", name=f"{p.prefix}/base")
        _inertial(base, p.robot.links[p.robot.root])
        _geoms(base, p.robot.links[p.robot.root], p, name, build)
        _body(base, p, p.robot.root, sensors, build)
        for j in p.robot.joints:
            if j.kind in _JOINT_KIND:
                _motor(world, tendons, p, j)
        for site, sname in sensors:
            ET.SubElement(sensor_el, "force", name=f"{sname}/force", site=site)
            ET.SubElement(sensor_el, "torque", name=f"{sname}/torque", site=site)
    if build.paired:
        _pairs(ET.SubElement(root, "contact"), build)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
