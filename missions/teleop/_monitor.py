"""The pilot's monitor: distance, contact and force, phase and current level, tick by tick.

After the User Monitor of Santos et al. (the pilot of a teleoperated
intervention sees the distance of the end-effector to the target and the
contacts beside the 3D view), the monitor shows

* ``d``, the sensed end-effector-to-target distance (m),
* contact (the F/T force above a threshold) and the force magnitude (N),
* the phase, as the task's distance thresholds label it (the same labelling
  function that labels the recorded demonstration, so what the pilot saw is
  what is stored),
* the current level (none / moderate / high) of the estimated current force,
* the task's progress (valve angle, lift).

In the PyBullet GUI the values are drawn as ``addUserDebugText`` overlays
in the upper-left corner of the view (placed anew from the debug camera at
each redraw, so they stay there when the pilot turns the view), with a line
from the tool to the sensed target in the phase's colour; in DIRECT mode they are only kept (:meth:`Monitor.arrays`)
and logged at DEBUG level.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.execution.robot import Observation
from cogskills.validation import ValidationError

__all__ = ["Monitor", "MonitorReading", "PHASE_COLORS"]

log = logging.getLogger(__name__)

#: overlay colour per phase (RGB in [0, 1])
PHASE_COLORS: dict[str, tuple[float, float, float]] = {
    "approach": (0.15, 0.35, 0.95),
    "reach": (0.95, 0.55, 0.05),
    "manipulation": (0.05, 0.65, 0.2),
}
_CONTACT_COLOR = (0.9, 0.05, 0.05)
_TEXT_COLOR = (0.05, 0.05, 0.05)


@dataclass(frozen=True)
class MonitorReading:
    """What the monitor shows at one tick.

    Attributes
    ----------
    t : float
        Attempt time, s.
    distance : float
        Sensed end-effector-to-target distance ``d``, m (NaN when unseen).
    force : float
        Magnitude of the F/T force, N.
    contact : bool
        ``force`` above the monitor's contact threshold.
    phase : str
        Phase of ``d`` by the task's thresholds.
    level : str
        Current level of the estimated current force.
    current : float
        Magnitude of the estimated current force, N.
    progress : str
        The task's progress in words (valve angle, lift...).
    """

    t: float
    distance: float
    force: float
    contact: bool
    phase: str
    level: str
    current: float
    progress: str = ""

    def lines(self) -> list[str]:
        """The monitor's text, one string per line."""
        d = "not seen" if not math.isfinite(self.distance) else f"{self.distance:.3f} m"
        return [
            f"t {self.t:6.1f} s   phase: {self.phase}",
            f"distance to target: {d}",
            f"contact: {'YES' if self.contact else 'no'}   force {self.force:5.1f} N",
            f"current: {self.level} ({self.current:.1f} N)",
            *([self.progress] if self.progress else []),
        ]

    def to_json(self) -> dict[str, Any]:
        """JSON-able copy (NaN distance as null)."""
        return {
            "t": self.t,
            "distance": self.distance if math.isfinite(self.distance) else None,
            "force": self.force,
            "contact": self.contact,
            "phase": self.phase,
            "level": self.level,
            "current": self.current,
            "progress": self.progress,
        }


class Monitor:
    """Computes a :class:`MonitorReading` per tick, keeps them, draws them in the GUI.

    Parameters
    ----------
    label_phases : callable
        The task's labelling function: distances ``(n,)`` to phases ``(n,)``
        (``scenarios.expert.phase_from_distance`` for the valve,
        ``scenarios.expert_pick.phases_from_distance`` for the pick task).
        It is applied to the distances seen so far, so a monotone labelling
        stays monotone on the monitor too.
    current_level : callable
        Estimated current force ``(3,)`` to its level name.
    contact_force : float
        F/T force (N) above which the monitor shows a contact.
    client : BulletClient, optional
        The GUI client to draw on; without one (or in DIRECT mode) nothing is drawn.
    draw_period : float
        Seconds of attempt time between two redraws of the overlay (each
        changed line costs the GUI a frame).
    """

    def __init__(
        self,
        label_phases: Callable[..., Any],
        current_level: Callable[[NDArray[np.float64]], str],
        *,
        contact_force: float = 3.0,
        client: Any = None,
        draw_period: float = 0.5,
    ) -> None:
        if not contact_force > 0:
            raise ValidationError(f"Expected a positive contact_force in N, got {contact_force!r}")
        if not draw_period >= 0:
            raise ValidationError(f"Expected draw_period >= 0 s, got {draw_period!r}")
        self.label_phases = label_phases
        self.current_level = current_level
        self.contact_force = float(contact_force)
        self.client = client if client is not None and getattr(client, "gui", False) else None
        self.draw_period = float(draw_period)
        self.readings: list[MonitorReading] = []
        self._distances: list[float] = []
        self._items: list[int] = []
        self._texts: list[tuple[str, list[float]]] = []
        self._line: int = -1
        self._drawn_at = -math.inf

    @property
    def drawing(self) -> bool:
        """True when the overlay is drawn (GUI mode)."""
        return self.client is not None

    def reset(self) -> None:
        """Forget the readings of an earlier attempt."""
        self.readings = []
        self._distances = []
        self._drawn_at = -math.inf

    def update(self, obs: Observation, t: float, progress: str = "", distance: float | None = None) -> MonitorReading:
        """The reading of observation ``obs`` at attempt time ``t`` (drawn in the GUI).

        ``distance`` is the distance the task's recording labels the phases by
        (default ``obs.distance``), so the phase the pilot sees is the one stored.
        """
        d = float(obs.distance if distance is None else distance)
        self._distances.append(d)
        phase = str(self.label_phases(np.asarray(self._distances, float))[-1])
        force = float(np.linalg.norm(np.asarray(obs.wrench, float)[:3]))
        cur = np.zeros(3) if obs.current is None else np.asarray(obs.current, float)
        reading = MonitorReading(
            t=float(t),
            distance=d,
            force=force,
            contact=force > self.contact_force,
            phase=phase,
            level=str(self.current_level(cur)),
            current=float(np.linalg.norm(cur)),
            progress=progress,
        )
        self.readings.append(reading)
        if log.isEnabledFor(logging.DEBUG):
            log.debug("monitor %s", " | ".join(reading.lines()))
        if self.client is not None and (reading.t - self._drawn_at >= self.draw_period or reading.t < self._drawn_at):
            self._drawn_at = reading.t
            self._draw(reading, obs)
        return reading

    @staticmethod
    def _corner(pb: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World point of the view's upper-left corner (in the plane of the camera's target) and
        the step between two text lines, from the debug camera."""
        cam = pb.getDebugVisualizerCamera()
        view, proj, dist, target = cam[2], cam[3], float(cam[10]), np.asarray(cam[11], float)
        right = np.array([view[0], view[4], view[8]])  # rows of the view matrix's rotation
        up = np.array([view[1], view[5], view[9]])
        half_h, half_w = dist / float(proj[5]), dist / float(proj[0])
        corner = target - 0.92 * half_w * right + 0.86 * half_h * up
        return corner, -0.075 * half_h * up

    def notice(self, text: str) -> None:
        """Show one line in the monitor's place (e.g. while the current is estimated); GUI only."""
        pb = self.client
        if pb is None:
            return
        base, _ = self._corner(pb)
        kw: dict[str, Any] = {"textColorRGB": list(_TEXT_COLOR), "textSize": 1.3}
        if self._items:
            kw["replaceItemUniqueId"] = self._items[0]
        uid = pb.addUserDebugText(text, [float(v) for v in base], **kw)
        if not self._items:
            self._items.append(uid)
            self._texts.append((text, []))
        else:
            self._texts[0] = (text, [])
        for i in range(1, len(self._items)):  # clear the other lines
            pb.addUserDebugText("", [float(v) for v in base], replaceItemUniqueId=self._items[i])
            self._texts[i] = ("", [])

    def _draw(self, reading: MonitorReading, obs: Observation) -> None:
        pb = self.client
        if pb is None:
            return
        base, step = self._corner(pb)
        colors = [
            PHASE_COLORS.get(reading.phase, _TEXT_COLOR),
            _TEXT_COLOR,
            _CONTACT_COLOR if reading.contact else _TEXT_COLOR,
            _TEXT_COLOR,
            _TEXT_COLOR,
        ]
        for i, (text, color) in enumerate(zip(reading.lines(), colors)):
            pos = [round(float(v), 4) for v in base + i * step]
            if i < len(self._texts) and self._texts[i] == (text, pos):
                continue  # an unchanged line is not sent again (each costs the GUI a frame)
            kw: dict[str, Any] = {"textColorRGB": list(color), "textSize": 1.3}
            if i < len(self._items):
                kw["replaceItemUniqueId"] = self._items[i]
            uid = pb.addUserDebugText(text, pos, **kw)
            if i < len(self._items):
                self._texts[i] = (text, pos)
            else:
                self._items.append(uid)
                self._texts.append((text, pos))
        if obs.target_pose is not None:
            kw = {"lineColorRGB": list(PHASE_COLORS.get(reading.phase, _TEXT_COLOR)), "lineWidth": 2.0}
            if self._line >= 0:
                kw["replaceItemUniqueId"] = self._line
            self._line = pb.addUserDebugLine(
                list(map(float, obs.ee_pose[:3])), list(map(float, obs.target_pose[:3])), **kw
            )

    def arrays(self) -> dict[str, NDArray[Any]]:
        """Every reading of the attempt as arrays: t, distance, force, contact, phase, level, current."""
        r = self.readings
        return {
            "t": np.array([x.t for x in r], float),
            "distance": np.array([x.distance for x in r], float),
            "force": np.array([x.force for x in r], float),
            "contact": np.array([x.contact for x in r], bool),
            "phase": np.array([x.phase for x in r], dtype=np.str_),
            "level": np.array([x.level for x in r], dtype=np.str_),
            "current": np.array([x.current for x in r], float),
        }

    def summary(self) -> dict[str, Any]:
        """JSON-able summary: peak force, seconds in contact, seconds per phase, last level."""
        if not self.readings:
            return {}
        a = self.arrays()
        dt = np.diff(a["t"], append=a["t"][-1])
        return {
            "max_force": float(a["force"].max()),
            "contact_time": float(dt[a["contact"]].sum()),
            "phase_time": {p: float(dt[a["phase"] == p].sum()) for p in PHASE_COLORS},
            "level": str(a["level"][-1]),
            "min_distance": float(np.nanmin(a["distance"])) if np.isfinite(a["distance"]).any() else None,
        }
