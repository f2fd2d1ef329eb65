"""A flight that no longer closes on its stance, and the stance flown to instead.

The robot's tracks do not hold every body near a stance: a wall out of the cameras' view
during the survey, a wall's end the detector measured short.  A hull or an arm caught on
one keeps the vehicle off its stance however long it pushes.  The flight sees this on its
own navigation estimate alone: its progress along the learned path, its distance to the
stance and its lag behind the path's reference all stand still for ``stall_time``
(:class:`StallWatch`).  The stance is then taken as blocked and the flight goes to the
freest other candidate stance of the decided grasp (:func:`unblocked_choice`: the goal's
other symmetric heading, a lateral grasp's or a push's other side), as the teacher takes
another free stance when one is taken (Carrera et al.'s learned approach placed anew).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...geometry import wrap_angle
from ...validation import ValidationError, check_positive
from ._decision import VehicleGeometry, freest_stance
from ._stance import StancePath

__all__ = ["StallWatch", "same_stance", "unblocked_choice"]

#: two candidate stances of one goal are the same when their frames' headings differ by less (rad)
_SAME_HEADING = 0.5
#: progress along the learned path (its phase, 0-1) over the window that counts as the flight moving on
_PHASE_STEP = 0.02


class StallWatch:
    """Whether a flight still closes on its stance.

    The progress asked of the flight over a window scales with its distance to the stance at
    the window's start: ``share`` of it, at least ``floor`` and at most ``progress``.  Far off,
    a vehicle held by a body no track holds makes no way and a free one makes ``progress`` m
    in the window easily; near the stance a free vehicle settles ever more slowly (its pose
    controller asks less as the error shrinks), so a fixed ``progress`` would give up a stance
    the vehicle is still settling onto, while a vehicle held there gains no more than its
    navigation estimate's jitter.

    Parameters
    ----------
    window : float
        The flight is stalled when, over the last ``window`` s, its phase advanced less than
        0.02 and neither its distance to the stance nor its lag behind the reference came
        down by the progress asked, s.  A flight that creeps along a wall it scrapes stalls too.
    progress : float
        The most progress asked: the least decrease of the distance to the stance, or of the
        lag behind the reference, over ``window`` that counts as progress however far the
        stance, m.
    share : float, optional
        The progress asked as a share of the distance to the stance at the window's start;
        None asks ``progress`` at every distance (the rule without scaling).
    floor : float, default 0.0
        The least progress asked, m, at most ``progress``: nearer than ``floor / share`` this
        is asked.
    """

    def __init__(self, window: float, progress: float, share: float | None = None, floor: float = 0.0) -> None:
        check_positive("window", window)
        check_positive("progress", progress)
        if share is not None:
            check_positive("share", share)
        if not (isinstance(floor, (int, float)) and np.isfinite(floor) and 0.0 <= floor <= progress):
            raise ValidationError(f"floor must be a number of m from 0 to progress ({progress!r}), got {floor!r}")
        self.window, self.progress = float(window), float(progress)
        self.share, self.floor = (None if share is None else float(share)), float(floor)
        self._past: deque[tuple[float, NDArray[np.float64]]] = deque()

    def start(self, t: float) -> None:
        """A new flight from time ``t`` (s): nothing measured yet."""
        self._past.clear()

    def asked(self, dist: float) -> float:
        """The progress (m) asked over a window that starts ``dist`` m off the stance:
        ``share * dist`` within ``[floor, progress]`` (``progress`` without a ``share``)."""
        if self.share is None:
            return self.progress
        return min(self.progress, max(self.floor, self.share * float(dist)))

    def stalled(self, t: float, s: float, dist: float, lag: float) -> bool:
        """Record the flight's phase ``s``, its distance ``dist`` to the stance and its ``lag``
        behind the reference (m) at time ``t`` (s); True when the flight was measured ``window``
        s ago and none of them improved since (the phase by 0.02, the distances by
        :meth:`asked` of the distance then)."""
        now = np.array([float(s), float(dist), float(lag)])
        if not np.all(np.isfinite(now)):
            raise ValidationError(f"StallWatch.stalled: s, dist and lag must be finite, got {now.tolist()}")
        past = self._past
        past.append((float(t), now))
        while len(past) > 1 and past[1][0] <= float(t) - self.window:
            past.popleft()
        t0, then = past[0]
        if float(t) - t0 < self.window:
            return False
        need = self.asked(float(then[1]))
        moved = now[0] - then[0] >= _PHASE_STEP or then[1] - now[1] >= need or then[2] - now[2] >= need
        return not moved


def same_stance(heading: float, side: float, blocked: Sequence[tuple[float, float]]) -> bool:
    """True when the stance of frame ``heading`` (rad) and ``side`` is one of the ``blocked``
    ones, each ``(frame heading, side)``: the same side and a heading within 0.5 rad (the goal's
    track drifts a little)."""
    return any(
        float(side) == float(sd) and abs(wrap_angle(float(heading) - float(h))) < _SAME_HEADING for h, sd in blocked
    )


def unblocked_choice(
    paths: Sequence[StancePath],
    blocked: Sequence[tuple[float, float]],
    goal: NDArray[np.float64],
    goal_extent: NDArray[np.float64],
    others: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    vehicle: NDArray[np.float64],
    geometry: VehicleGeometry | None = None,
) -> dict[str, float] | None:
    """The features of the freest candidate stance not ``blocked`` (``scene_features``' rule:
    of those :data:`FREE` m clear the nearest, else the freest), with its ``side`` and
    ``heading``; None when every candidate is blocked or has a track taller than the hull's
    clearance under the hull (its ``under_margin`` negative: the tracks already block it).

    Parameters
    ----------
    paths : sequence of StancePath
        The decided grasp's candidate stances (:meth:`StanceModel.candidates`).
    blocked : sequence of (float, float)
        The stances given up, ``(frame heading, side)``.
    goal : ndarray, shape (4,)
        The goal track's pose ``(x, y, z, yaw)``.
    goal_extent : ndarray, shape (2,)
        Its measured ``(height, longer side)``, m.
    others : list of (pose4 (4,), extent (2,))
        The other confirmed tracks.
    vehicle : ndarray, shape (4,)
        The vehicle's ``(x, y, z, yaw)``.
    geometry : VehicleGeometry, optional
    """

    def admit(p: StancePath, f: Mapping[str, float]) -> bool:
        # not given up, and no track taller than the hull's clearance standing under the hull there
        unblocked = not same_stance(float(p.frame[3]), float(p.side), blocked)
        return unblocked and not (f["hull_clearance"] <= 0.0 and f["under_margin"] < 0.0)

    seabed, tops = float(goal[2] - goal_extent[0] / 2), float(goal_extent[0])
    return freest_stance(paths, goal, seabed, tops, others, vehicle, geometry or VehicleGeometry(), admit)
