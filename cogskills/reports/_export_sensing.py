"""The robot's sensing in an export: its laser scans, its detections and its target estimate.

Built from the run log's sensing channels (``laser``, ``detection``,
``target``, ``target_rpy``, ``target_extent``: what the robot's observation
held and what its target filter made of it, never the world's truth) and
from the laser's description in the log's robot model.  The conventions are
those documented by :func:`~cogskills.reports.export_run`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Sensing", "box_scale"]

#: a marker's type in ``visualization_msgs/Marker``
_CUBE, _SPHERE = 1, 2
#: the diameter of the sphere drawn for a detection or an estimate without an extent, m
DOT = 0.05
#: how long an estimate's marker stays without a newer one, s (the estimate is republished each tick)
ESTIMATE_LIFETIME_S = 1.0


def box_scale(extent: NDArray[np.float64]) -> tuple[float, float, float] | None:
    """The scale ``(x, y, z)`` of the box drawn for a measured extent, None without one.

    Three values are the box's sizes along its own x, y, z axes; two are a
    height and a longer horizontal side (as the simulated detector reports
    them): a box of that side along x and y and that height; one is a cube.
    Only the leading finite values count.

    Parameters
    ----------
    extent : ndarray, shape (k,)
        The logged extent, NaN-padded, m.
    """
    e = np.asarray(extent, float).reshape(-1)
    n = int(np.argmin(np.isfinite(e))) if not np.all(np.isfinite(e)) else e.size
    if n == 0 or np.any(e[:n] <= 0):
        return None
    if n == 1:
        return (float(e[0]),) * 3
    if n == 2:
        return float(e[1]), float(e[1]), float(e[0])
    return float(e[0]), float(e[1]), float(e[2])


class Sensing:
    """The sensing messages of each tick of a log.

    Parameters
    ----------
    ticks : _Ticks
        The log's ticks (:mod:`._export_messages`): arrays, headers, poses.
    """

    def __init__(self, ticks: Any) -> None:
        self.ticks = ticks
        self.T = ticks.T
        a = ticks.a
        model = ticks.model
        self.laser = None if model is None else model.laser
        if self.laser is not None:
            self.ok_laser = np.all(np.isfinite(a["laser"][:, : self.laser.beams]), axis=1)
            if self.laser.beams > a["laser"].shape[1]:  # more beams than the log keeps: none was logged
                self.ok_laser[:] = False
        det = a["detection"]
        # a detection is captured from time 0 and not after the tick that reports it
        cap, t = det[:, 0], a["t"][:, 0]
        with np.errstate(invalid="ignore"):
            self.ok_det = np.all(np.isfinite(det[:, :7]), axis=1) & (cap >= 0) & (cap <= t)
        self.det_id = np.cumsum(self.ok_det) - 1
        self.det_q = np.full((len(det), 4), np.nan)
        if self.ok_det.any():
            from scipy.spatial.transform import Rotation

            self.det_q[self.ok_det] = Rotation.from_euler("xyz", det[self.ok_det, 4:7]).as_quat()
        rpy = a["target_rpy"]
        self.ok_rpy = np.all(np.isfinite(rpy), axis=1)
        self.ok_est = self.ok_rpy & ticks.ok_target  # the filter's pose: position and angles
        self.est_q = np.full((len(rpy), 4), np.nan)
        if self.ok_rpy.any():
            from scipy.spatial.transform import Rotation

            self.est_q[self.ok_rpy] = Rotation.from_euler("xyz", rpy[self.ok_rpy]).as_quat()

    def static(self, stamp: Any) -> list[Any]:
        """The laser's frame on ``/tf_static`` (parent link -> laser), none without a described laser."""
        if self.laser is None:
            return []
        m = self.ticks.model.laser_transform
        return [self.ticks.tf_matrix(stamp, self.laser.parent, self.laser.frame, m)]

    def tick(self, k: int) -> Iterator[tuple[str, Any]]:
        """The laser scan, the detection and the estimate of tick ``k``, when it has them."""
        T, a = self.T, self.ticks.a
        las = self.laser
        if las is not None and self.ok_laser[k]:
            inc = (las.angle_max - las.angle_min) / (las.beams - 1) if las.beams > 1 else 0.0
            yield (
                "/cogskills/laser",
                T["sensor_msgs/msg/LaserScan"](
                    header=self.ticks.header(k, las.frame),
                    angle_min=las.angle_min,
                    angle_max=las.angle_max,
                    angle_increment=inc,
                    time_increment=0.0,
                    scan_time=0.0,
                    range_min=las.range_min,
                    range_max=las.range_max,
                    ranges=a["laser"][k, : las.beams].astype(np.float32),
                    intensities=np.zeros(0, np.float32),
                ),
            )
        if self.ok_det[k]:
            d = a["detection"][k]
            sec, nsec = divmod(int(round(float(d[0]) * 1e9)), 1_000_000_000)
            stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
            marker = self.marker(
                stamp, "detections", int(self.det_id[k]), d[1:4], self.det_q[k], d[7:], (1.0, 0.55, 0.0, 0.7), 0.0
            )
            yield "/cogskills/detections", T["visualization_msgs/msg/MarkerArray"](markers=[marker])
        if self.ok_est[k]:
            stamp = self.ticks.header(k, "").stamp
            marker = self.marker(
                stamp,
                "target_estimate",
                0,
                a["target"][k],
                self.est_q[k],
                a["target_extent"][k],
                (0.1, 0.8, 0.2, 0.5),
                ESTIMATE_LIFETIME_S,
            )
            yield "/cogskills/target/estimate", T["visualization_msgs/msg/MarkerArray"](markers=[marker])

    # marker fields are many (ROS 2 Jazzy's Marker): one call fills them all
    def marker(
        self,
        stamp: Any,
        ns: str,
        ident: int,
        p: NDArray[np.float64],
        q: NDArray[np.float64],
        extent: NDArray[np.float64],
        rgba: tuple[float, float, float, float],
        lifetime: float,
    ) -> Any:
        """One marker in ``world``: a box of the measured extent, or a small sphere without one."""
        T, t = self.T, self.ticks
        scale = box_scale(extent)
        sec, nsec = divmod(int(round(lifetime * 1e9)), 1_000_000_000)
        Point = T["geometry_msgs/msg/Point"]
        return T["visualization_msgs/msg/Marker"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
            ns=ns,
            id=ident,
            type=_SPHERE if scale is None else _CUBE,
            action=0,
            pose=T["geometry_msgs/msg/Pose"](
                position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=t.quat(q)
            ),
            scale=t.vec3(*(scale or (DOT, DOT, DOT))),
            color=T["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec),
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""), format="", data=np.zeros(0, np.uint8)
            ),
            uv_coordinates=[],
            text="",
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False,
        )
