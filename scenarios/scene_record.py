"""The scene of a run, as the world holds it: every body but the robot, its shapes, and its moves.

A :class:`SceneRecorder` is the world's record, never the robot's: the
campaign's episode runner attaches it to the world's robot (its control
hook), and saves it beside the run log as ``STEM.scene.json``, which
``cogskills export`` reads to draw the panel, the objects and the obstacles
(:func:`cogskills.reports.export_run`).  The executor is not handed it.

The description (schema 1) is JSON:

* ``shapes``: one entry per visual shape of every body but the robot:
  ``body`` and ``link`` (PyBullet's ids, ``-1`` the base), ``name`` (a
  URDF's link name, ``bodyN`` for a body built from shapes),
  ``type`` (``box``, ``cylinder``, ``sphere`` or ``mesh``), ``size``
  (a box's full extents; a cylinder's diameter, diameter, length along
  its z axis; a sphere's diameter, three times), ``triangles`` (a mesh's,
  ``(k, 3, 3)`` vertices in the shape's frame, wound counter-clockwise
  seen from outside), ``color`` RGBA, and ``local`` the shape's pose in
  its link's frame ``(x, y, z, qx, qy, qz, qw)``;
* ``links``: each link's world pose (``body``, ``link``, ``pose``) at
  the start (``t`` the robot's time, s), then ``moves``: every later
  control period at which a link moved by more than 1 mm or 1 mrad since
  its last recorded pose, the new poses of those links.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._pick_world import _outward_triangles

__all__ = ["SCENE_SCHEMA", "SceneRecorder", "scene_path"]

#: the version of the scene description
SCENE_SCHEMA = 1
#: a link counts as moved past this distance (m) or angle (rad) from its last recorded pose
MOVE_TOLERANCE = 1e-3
_TYPES = {3: "box", 4: "cylinder", 2: "sphere", 5: "mesh"}


def scene_path(stem: str | os.PathLike[str]) -> Path:
    """The scene file beside a run log's stem: ``STEM.scene.json``."""
    p = Path(stem)
    return p.with_name(p.name + ".scene.json")


def _pose(pos: Any, orn: Any) -> list[float]:
    return [float(v) for v in (*pos, *orn)]


class SceneRecorder:
    """The scene of a world's run: its bodies' shapes at the start, then their links' moves.

    Parameters
    ----------
    robot : scenarios.iauv.IAUV
        The world's robot: its physics client holds the scene, its body is
        left out, and its control hook samples the links' poses.
    """

    def __init__(self, robot: Any) -> None:
        self.pb = robot.pb
        self.robot_body = int(robot.body)
        self.shapes: list[dict[str, Any]] = []
        self.links: list[tuple[int, int]] = []
        for i in range(self.pb.getNumBodies()):
            body = int(self.pb.getBodyUniqueId(i))
            if body != self.robot_body:
                self._describe(body)
        self.t0 = float(robot.time)
        self.first = {key: self._link_pose(*key) for key in self.links}
        self.last = dict(self.first)
        self.moves: list[dict[str, Any]] = []
        robot.add_control_hook(self._sample)

    def _describe(self, body: int) -> None:
        """The visual shapes of ``body`` (the links' own and each shape's offset in its link)."""
        link_name, body_name = (n.decode() if isinstance(n, bytes) else str(n) for n in self.pb.getBodyInfo(body))
        base = link_name if body_name else f"body{body}"  # a URDF's base link, else the body's id
        for v in self.pb.getVisualShapeData(body):
            link, geom, dims = int(v[1]), int(v[2]), [float(d) for d in v[3]]
            kind = _TYPES.get(geom)
            if kind is None:  # a plane or a capsule: no scene of ours has one
                continue
            name = base if link < 0 else self.pb.getJointInfo(body, link)[12].decode()
            shape: dict[str, Any] = {
                "body": body,
                "link": link,
                "name": name,
                "type": kind,
                "color": [float(c) for c in v[7]],
                "local": _pose(v[5], v[6]),
            }
            if kind == "box":
                shape["size"] = dims[:3]
            elif kind == "cylinder":
                shape["size"] = [2 * dims[1], 2 * dims[1], dims[0]]
            elif kind == "sphere":
                shape["size"] = [2 * dims[0]] * 3
            else:
                shape["size"] = dims[:3]  # the mesh's scale
                shape["triangles"] = self._triangles(body, link, dims[:3])
            self.shapes.append(shape)
            if (body, link) not in self.links:
                self.links.append((body, link))

    def _triangles(self, body: int, link: int, scale: list[float]) -> list[list[list[float]]]:
        """A convex mesh's facets ``(k, 3, 3)`` in its frame (its vertices' hull, wound outward)."""
        _, verts = self.pb.getMeshData(body, link)
        pts = np.asarray(verts, float) / np.asarray(scale, float)
        tri = _outward_triangles(pts)
        out: list[list[list[float]]] = pts[tri].round(6).tolist()
        return out

    def _link_pose(self, body: int, link: int) -> list[float]:
        """The world pose of a link's own frame (the frame its visual shapes are placed in)."""
        if link >= 0:
            state = self.pb.getLinkState(body, link, computeForwardKinematics=True)
            return _pose(state[4], state[5])
        pos, orn = self.pb.getBasePositionAndOrientation(body)
        dyn = self.pb.getDynamicsInfo(body, -1)  # the base's pose is its inertial frame's
        inv = self.pb.invertTransform(dyn[3], dyn[4])
        p, q = self.pb.multiplyTransforms(pos, orn, inv[0], inv[1])
        return _pose(p, q)

    def _sample(self, robot: Any) -> None:
        moved = []
        for key in self.links:
            pose = self._link_pose(*key)
            if _moved(self.last[key], pose):
                self.last[key] = pose
                moved.append({"body": key[0], "link": key[1], "pose": pose})
        if moved:
            self.moves.append({"t": float(robot.time), "links": moved})

    def to_json(self) -> dict[str, Any]:
        """The description (schema :data:`SCENE_SCHEMA`), JSON-able."""
        first = [{"body": b, "link": k, "pose": self.first[(b, k)]} for b, k in self.links]
        return {
            "schema": SCENE_SCHEMA,
            "frame": "world",
            "shapes": self.shapes,
            "links": first,
            "t": self.t0,
            "moves": self.moves,
        }

    def save(self, stem: str | os.PathLike[str]) -> Path:
        """Write the description as ``STEM.scene.json`` (replacing one there); returns its path."""
        from cogskills._atomic import write_text
        from cogskills._destination import is_json_file

        path = scene_path(stem)
        text = json.dumps(self.to_json(), separators=(",", ":"))
        return write_text(path, text, overwrite=True, is_ours=is_json_file, what="a run's scene JSON")


def _moved(a: list[float], b: list[float]) -> bool:
    """Whether pose ``b`` is more than :data:`MOVE_TOLERANCE` (m, rad) from ``a``."""
    pa: NDArray[np.float64] = np.asarray(a, float)
    pb_: NDArray[np.float64] = np.asarray(b, float)
    if float(np.linalg.norm(pa[:3] - pb_[:3])) > MOVE_TOLERANCE:
        return True
    dot = min(1.0, abs(float(np.dot(pa[3:], pb_[3:]))))
    return 2.0 * math.acos(dot) > MOVE_TOLERANCE
