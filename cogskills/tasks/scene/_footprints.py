"""Footprints and distances of the scene features, in plain floats (they run per stance and
track, many times per decision): rectangles (a hull), segments (an arm's corridor, a track's
longer side)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.validation import ValidationError, check_array

__all__ = ["Point", "check_track", "point_segment", "rect", "rect_segment", "segment", "segment_distance"]

Point = tuple[float, float]
#: a point given as a pair or as an array (2,)
PointLike = Point | NDArray[np.float64]


def rect(xy: NDArray[np.float64], yaw: float, length: float, width: float) -> list[Point]:
    """Corners of a rectangle centred at ``xy`` with its ``length`` along ``yaw``, anticlockwise."""
    c, s = math.cos(yaw), math.sin(yaw)
    ux, uy, vx, vy = c * length / 2, s * length / 2, -s * width / 2, c * width / 2
    x, y = float(xy[0]), float(xy[1])
    return [
        (x + ux + vx, y + uy + vy),
        (x - ux + vx, y - uy + vy),
        (x - ux - vx, y - uy - vy),
        (x + ux - vx, y + uy - vy),
    ]


def _cross(o: PointLike, p: PointLike, q: PointLike) -> float:
    return float((p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0]))


def point_segment(p: PointLike, q0: PointLike, q1: PointLike) -> float:
    """Distance from the point ``p`` to the segment q0-q1."""
    dx, dy = q1[0] - q0[0], q1[1] - q0[1]
    n = dx * dx + dy * dy
    t = 0.0 if n == 0.0 else min(max(((p[0] - q0[0]) * dx + (p[1] - q0[1]) * dy) / n, 0.0), 1.0)
    return math.hypot(p[0] - q0[0] - t * dx, p[1] - q0[1] - t * dy)


def segment_distance(a0: PointLike, a1: PointLike, b0: PointLike, b1: PointLike) -> float:
    """Distance between the segments a0-a1 and b0-b1."""
    d1, d2, d3, d4 = _cross(b0, b1, a0), _cross(b0, b1, a1), _cross(a0, a1, b0), _cross(a0, a1, b1)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(
        point_segment(a0, b0, b1), point_segment(a1, b0, b1), point_segment(b0, a0, a1), point_segment(b1, a0, a1)
    )


def rect_segment(rect: list[Point], b0: Point, b1: Point) -> float:
    """Distance from an anticlockwise convex quadrilateral ``rect`` to the segment b0-b1 (0 inside)."""
    for p in (b0, b1):
        if all(_cross(rect[i], rect[(i + 1) % 4], p) >= 0 for i in range(4)):
            return 0.0
    return min(segment_distance(rect[i], rect[(i + 1) % 4], b0, b1) for i in range(4))


def segment(pose: NDArray[np.float64], extent: NDArray[np.float64]) -> tuple[Point, Point]:
    """A track's footprint: the segment of its longer side along its heading."""
    hx, hy = float(extent[1]) / 2 * math.cos(pose[3]), float(extent[1]) / 2 * math.sin(pose[3])
    x, y = float(pose[0]), float(pose[1])
    return (x - hx, y - hy), (x + hx, y + hy)


def check_track(name: str, pose: ArrayLike, extent: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    p, e = check_array(f"{name} pose", pose), check_array(f"{name} extent", extent)
    if p.shape != (4,) or e.shape != (2,):
        raise ValidationError(
            f"{name} must be (pose (x, y, z, yaw) of shape (4,), extent (height, longer side) of shape (2,)), "
            f"got shapes {p.shape} and {e.shape}"
        )
    return p, e
