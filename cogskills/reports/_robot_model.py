"""The robot model a run log carries (``meta["robot_description"]``), checked and posed.

:func:`robot_model` reads the URDF stored by the executor (see
:class:`~cogskills.execution.RobotDescription`), refuses one that is not a
plain URDF tree, and answers the transforms ``/tf`` and ``/tf_static`` carry:
one per URDF joint, parent link to child link, posed with ``yourdfpy``.
"""

from __future__ import annotations

import hashlib
import io
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..execution.robot import LaserDescription
from ..validation import ValidationError

__all__ = ["RobotModel", "robot_model"]

#: markup a plain URDF never needs and that could make the parser read other files
_UNSAFE = re.compile(r"<!\s*(DOCTYPE|ENTITY)|<\?xml-stylesheet|xi:include", re.IGNORECASE)
_FIELDS = ("urdf", "base_link", "tool_link", "wrench_link", "joint_names")


@dataclass(frozen=True)
class RobotModel:
    """A checked URDF and the links the log's channels are in.

    Attributes
    ----------
    urdf : str
        The URDF text, as stored.
    name : str
        Its name (the shipped file's), or ``""``.
    sha256 : str
        SHA-256 of ``urdf``.
    base_link, tool_link, wrench_link : str
        The links of the vehicle pose, the end-effector pose and the wrench.
    joint_names : tuple of str
        The URDF joints of the logged joint positions, in order.
    fixed : tuple of (str, str, ndarray (4, 4))
        ``(parent, child, transform)`` of every fixed joint.
    moving : tuple of (str, str, str)
        ``(joint, parent, child)`` of every other joint, in the URDF's order.
    laser : LaserDescription or None
        The laser's frame and fan (``robot_description["laser"]``), None without one.
    laser_transform : ndarray, shape (4, 4), or None
        The laser's frame in its parent link.
    """

    urdf: str
    name: str
    sha256: str
    base_link: str
    tool_link: str
    wrench_link: str
    joint_names: tuple[str, ...]
    fixed: tuple[tuple[str, str, NDArray[np.float64]], ...]
    moving: tuple[tuple[str, str, str], ...]
    _model: Any
    laser: LaserDescription | None = None
    laser_transform: NDArray[np.float64] | None = None

    def moving_transforms(self, q: Sequence[float]) -> list[tuple[str, str, NDArray[np.float64]]]:
        """``(parent, child, transform)`` of every moving joint with the logged joints at ``q``.

        Joints of the URDF that the log does not hold (a jaw's fingers) are at 0.
        """
        u = self._model
        u.update_cfg(dict(zip(self.joint_names, (float(v) for v in q))))
        return [(p, c, np.asarray(u.get_transform(c, p), dtype=np.float64)) for _, p, c in self.moving]


def _refuse(why: str) -> ValidationError:
    return ValidationError(f"meta.robot_description: {why}")


def robot_model(meta: Mapping[str, Any], width: int) -> RobotModel | None:
    """The checked model of a log's ``meta["robot_description"]``, or None when the log has none.

    Parameters
    ----------
    meta : mapping
        The run log's meta data.
    width : int
        Number of logged joints (the width of the ``joints`` channel).

    Raises
    ------
    ValidationError
        Naming the field, when the description is not an object with the
        URDF text, its links and joint names; when the text's hash is not
        the stored one; when it holds a DOCTYPE, an entity or an include;
        when it does not parse as a URDF tree rooted at ``base_link``; or
        when a named link or joint is not in it.
    """
    desc = meta.get("robot_description")
    if desc is None:
        return None
    if not isinstance(desc, Mapping):
        raise _refuse(f"must be an object (the executor's RobotDescription), got {type(desc).__name__}")
    urdf, digest, links, names = _fields(desc, width)
    model = _parsed(urdf)
    _check_tree(model, links, names)
    fixed, moving = [], []
    for j in model.robot.joints:
        if j.type == "fixed":
            fixed.append((j.parent, j.child, np.asarray(model.get_transform(j.child, j.parent), dtype=np.float64)))
        else:
            moving.append((j.name, j.parent, j.child))
    laser = _laser(desc.get("laser"), set(model.link_map))
    return RobotModel(
        urdf=urdf,
        name=str(desc.get("name") or ""),
        sha256=digest,
        base_link=links["base_link"],
        tool_link=links["tool_link"],
        wrench_link=links["wrench_link"],
        joint_names=tuple(names),
        fixed=tuple(fixed),
        moving=tuple(moving),
        _model=model,
        laser=laser,
        laser_transform=None if laser is None else _transform(laser.xyz, laser.rpy),
    )


def _transform(xyz: Sequence[float], rpy: Sequence[float]) -> NDArray[np.float64]:
    """The homogeneous transform of a URDF-style origin (``Rz(yaw) Ry(pitch) Rx(roll)``)."""
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    m[:3, 3] = xyz
    return m


def _laser(desc: Any, links: set[str]) -> LaserDescription | None:
    """The checked laser of a description: a frame fixed to one of its links, not a link itself."""
    if desc is None:
        return None
    keys = ("frame", "parent", "xyz", "rpy", "angle_min", "angle_max", "beams", "range_min", "range_max")
    if not isinstance(desc, Mapping) or sorted(desc) != sorted(keys):
        raise _refuse(f"laser must be an object with exactly {', '.join(keys)}; save the log again or drop it")
    try:
        laser = LaserDescription(**{k: desc[k] for k in keys})
    except (ValidationError, TypeError) as exc:
        raise _refuse(f"laser: {exc}") from None
    if laser.parent not in links:
        raise _refuse(f"laser.parent {laser.parent!r} is not a link of the URDF (it has {', '.join(sorted(links))})")
    if laser.frame in links or laser.frame == "world":
        raise _refuse(f"laser.frame {laser.frame!r} is already a frame of the tree; name the laser's own frame")
    return laser


def _fields(desc: Mapping[str, Any], width: int) -> tuple[str, str, dict[str, str], list[str]]:
    """``(urdf, its sha256, the named links, the joint names)`` of a description, each checked."""
    missing = [k for k in _FIELDS if k not in desc]
    if missing:
        raise _refuse(f"missing {', '.join(missing)}; export a log written by `cogskills run`, or drop the field")
    urdf = desc["urdf"]
    if not isinstance(urdf, str) or not urdf.strip():
        raise _refuse("urdf must be the URDF text")
    digest = hashlib.sha256(urdf.encode("utf-8")).hexdigest()
    if desc.get("sha256") is not None and desc["sha256"] != digest:
        raise _refuse("urdf does not hash to the stored sha256; the log was changed, save it again")
    if _UNSAFE.search(urdf):
        raise _refuse("urdf holds a DOCTYPE, an entity or an include; give a plain URDF")
    links = {}
    for k in ("base_link", "tool_link", "wrench_link"):
        v = desc[k]
        if not isinstance(v, str) or not v:
            raise _refuse(f"{k} must be a link name, got {v!r}")
        links[k] = v
    names = desc["joint_names"]
    if not isinstance(names, list) or len(names) != width or not all(isinstance(s, str) and s for s in names):
        raise _refuse(f"joint_names must be {width} joint names (one per logged joint), got {names!r}")
    return urdf, digest, links, names


def _parsed(urdf: str) -> Any:
    """The ``yourdfpy.URDF`` of the text, after a strict XML parse (no entities, no network)."""
    from lxml import etree

    try:  # a strict parse first: yourdfpy would fall back to recovering a broken file
        etree.fromstring(urdf.encode("utf-8"), etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise _refuse(f"urdf is not well-formed XML ({exc})") from None
    import yourdfpy

    try:
        return yourdfpy.URDF.load(
            io.StringIO(urdf), build_scene_graph=True, load_meshes=False, build_collision_scene_graph=False
        )
    except Exception as exc:  # yourdfpy raises what its parser meets: any of it is a bad URDF
        why = str(exc).splitlines()[0] if str(exc) else "unreadable"
        raise _refuse(f"urdf is not a URDF ({type(exc).__name__}: {why})") from None


def _check_tree(model: Any, links: dict[str, str], names: list[str]) -> None:
    """Refuse a URDF that is not one tree from the base link, or does not hold the named links and joints."""
    have_links = set(model.link_map)
    for k, v in links.items():
        if v not in have_links:
            raise _refuse(f"{k} {v!r} is not a link of the URDF (it has {', '.join(sorted(have_links))})")
    if model.base_link != links["base_link"]:
        raise _refuse(f"base_link {links['base_link']!r} is not the URDF's root link ({model.base_link!r})")
    children = [j.child for j in model.robot.joints]
    reached, todo = {links["base_link"]}, [links["base_link"]]
    while todo:
        here = todo.pop()
        for j in model.robot.joints:
            if j.parent == here and j.child not in reached:
                reached.add(j.child)
                todo.append(j.child)
    if len(children) != len(set(children)) or reached != have_links:
        raise _refuse(
            f"urdf is not one tree of links from {links['base_link']!r}; give a URDF whose links all reach it"
        )
    movable = [j.name for j in model.robot.joints if j.type in ("revolute", "continuous", "prismatic")]
    bad = [n for n in names if n not in movable]
    if bad or len(set(names)) != len(names):
        raise _refuse(
            f"joint_names {names} must be distinct moving joints of the URDF (it has {', '.join(movable) or 'none'})"
        )
    others = [j.name for j in model.robot.joints if j.type in ("floating", "planar")]
    if others:
        raise _refuse(f"joints {', '.join(others)} are floating or planar; the log cannot pose them")
