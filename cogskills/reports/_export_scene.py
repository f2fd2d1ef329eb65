"""The scene of a run in an export: the panel, the objects and the obstacles as markers.

The scene is the world's, not the robot's: the campaign's episode runner
saves it beside the run log as ``STEM.scene.json`` (the bodies' shapes and
their links' poses, then their moves; see ``scenarios.scene_record.SceneRecorder``), and
the export reads it from there.  The run log itself never holds it, so the
executor is never handed it.  The conventions are those documented by
:func:`~cogskills.reports.export_run`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError

__all__ = ["SCENE_TOPIC", "Scene", "read_scene", "scene_file"]

SCENE_TOPIC = "/cogskills/scene"
#: marker types of ``visualization_msgs/Marker`` by shape type
MARKER_TYPES = {"box": 1, "sphere": 2, "cylinder": 3, "mesh": 11}  # CUBE, SPHERE, CYLINDER, TRIANGLE_LIST
#: the largest scene file read, bytes
SCENE_MAX_BYTES = 64 * 1024**2
_MAX_TRIANGLES = 100_000


def scene_file(stem: str | os.PathLike[str]) -> Path:
    """The scene file beside a run log's stem: ``STEM.scene.json``."""
    p = Path(stem)
    return p.with_name(p.name + ".scene.json")


def _numbers(where: str, value: Any, n: int, *, positive: bool = False) -> list[float]:
    """``value`` as ``n`` finite numbers (positive ones with ``positive``), else a ValidationError."""
    ok = isinstance(value, list) and len(value) == n
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok or (positive and min(value) <= 0):
        kind = "positive" if positive else "finite"
        raise ValidationError(f"{where} must be {n} {kind} numbers, got {str(value)[:80]}")
    return [float(v) for v in value]


def _shape(where: str, s: Any) -> dict[str, Any]:
    if not isinstance(s, dict) or s.get("type") not in MARKER_TYPES:
        raise ValidationError(f"{where}.type must be one of {', '.join(MARKER_TYPES)}")
    out = {
        "key": (int(s.get("body", -1)), int(s.get("link", -1))),
        "type": s["type"],
        "size": _numbers(f"{where}.size", s.get("size"), 3, positive=True),
        "color": _numbers(f"{where}.color", s.get("color"), 4),
        "local": _numbers(f"{where}.local", s.get("local"), 7),
        "name": str(s.get("name", "")),
    }
    if s["type"] == "mesh":
        tri = np.asarray(s.get("triangles"), dtype=float) if isinstance(s.get("triangles"), list) else None
        if tri is None or tri.ndim != 3 or tri.shape[1:] != (3, 3) or not np.isfinite(tri).all():
            raise ValidationError(f"{where}.triangles must be (k, 3, 3) finite vertices")
        out["triangles"] = tri
    return out


def _poses(where: str, links: Any) -> dict[tuple[int, int], list[float]]:
    if not isinstance(links, list):
        raise ValidationError(f"{where} must be a list of link poses")
    return {
        (int(e["body"]), int(e["link"])): _numbers(f"{where}[{i}].pose", e.get("pose"), 7)
        for i, e in enumerate(links)
        if isinstance(e, dict)
    }


def read_scene(path: str | os.PathLike[str]) -> Scene:
    """Load and check a run's scene file (``STEM.scene.json``).

    Raises
    ------
    ValidationError
        Naming the file: too large, not JSON, another schema, or a shape,
        pose or move that is malformed.
    """
    p = Path(path)
    if p.stat().st_size > SCENE_MAX_BYTES:
        raise ValidationError(f"scene {p}: over {SCENE_MAX_BYTES // 1024**2} MiB; not a run's scene")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(doc, dict) or doc.get("schema") != 1:
            raise ValidationError("not a scene of schema 1 (a JSON object with schema 1)")
        shapes = [_shape(f"shapes[{i}]", s) for i, s in enumerate(doc.get("shapes") or [])]
        if sum(len(s.get("triangles", ())) for s in shapes) > _MAX_TRIANGLES:
            raise ValidationError(f"more than {_MAX_TRIANGLES} triangles")
        first = _poses("links", doc.get("links"))
        moves = []
        for i, m in enumerate(doc.get("moves") or []):
            t = m.get("t") if isinstance(m, dict) else None
            if not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
                raise ValidationError(f"moves[{i}].t must be a time >= 0, s")
            moves.append((float(t), _poses(f"moves[{i}].links", m.get("links"))))
        t0 = doc.get("t", 0.0)
    except ValidationError as exc:  # before ValueError, which it is
        raise ValidationError(f"scene {p}: {exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, TypeError, KeyError, ValueError) as exc:
        raise ValidationError(f"scene {p}: cannot read it ({type(exc).__name__}); not a run's scene") from None
    missing = [s["name"] for s in shapes if s["key"] not in first]
    if missing:
        raise ValidationError(f"scene {p}: no start pose for the links of {', '.join(missing)}")
    return Scene(shapes, first, moves, float(t0))


def _compose(a: list[float], b: list[float]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pose ``a * b`` (each ``(x, y, z, qx, qy, qz, qw)``) as position (3,) and quaternion (4,)."""
    from scipy.spatial.transform import Rotation

    ra = Rotation.from_quat(a[3:])
    p = np.asarray(a[:3]) + ra.apply(b[:3])
    return p, (ra * Rotation.from_quat(b[3:])).as_quat()


class Scene:
    """A checked scene: its shapes, its links' start poses and their moves (see :func:`read_scene`)."""

    def __init__(
        self,
        shapes: list[dict[str, Any]],
        first: Mapping[tuple[int, int], list[float]],
        moves: Sequence[tuple[float, Mapping[tuple[int, int], list[float]]]],
        t0: float,
    ) -> None:
        self.shapes = shapes
        self.first = first
        self.moves = moves
        self.t0 = t0

    def messages(self, T: Any, start_ns: int) -> list[tuple[int, Any]]:
        """``(stamp_ns, MarkerArray)``: every shape at ``start_ns``, then the shapes of each move's links."""
        out = [(start_ns, self._array(T, start_ns, dict(self.first), None))]
        for t, links in self.moves:
            ns = max(start_ns, int(round(t * 1e9)))
            out.append((ns, self._array(T, ns, links, set(links))))
        return out

    def _array(self, T: Any, ns: int, poses: Mapping[tuple[int, int], list[float]], only: set[Any] | None) -> Any:
        sec, nsec = divmod(ns, 1_000_000_000)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        markers = [
            _marker(T, stamp, i, s, *_compose(poses[s["key"]], s["local"]))
            for i, s in enumerate(self.shapes)
            if only is None or s["key"] in only
        ]
        return T["visualization_msgs/msg/MarkerArray"](markers=markers)


# marker fields are many (ROS 2 Jazzy's Marker): one call fills them all
def _marker(T: Any, stamp: Any, ident: int, shape: dict[str, Any], p: NDArray[Any], q: NDArray[Any]) -> Any:
    """One shape's marker in ``world``, namespace ``scene``, no lifetime."""
    Point = T["geometry_msgs/msg/Point"]
    mesh = shape["type"] == "mesh"
    sx, sy, sz = shape["size"]
    points = (
        [Point(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in shape["triangles"].reshape(-1, 3)] if mesh else []
    )
    r, g, b, a = shape["color"]
    return T["visualization_msgs/msg/Marker"](
        header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
        ns="scene",
        id=ident,
        type=MARKER_TYPES[shape["type"]],
        action=0,
        pose=T["geometry_msgs/msg/Pose"](
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
        scale=T["geometry_msgs/msg/Vector3"](x=float(sx), y=float(sy), z=float(sz)),
        color=T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False,
        points=points,
        colors=[],
        texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""), format="", data=np.zeros(0, np.uint8)
        ),
        uv_coordinates=[],
        text=shape["name"],
        mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )
