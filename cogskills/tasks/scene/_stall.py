"""A flight that no longer closes on its stance, and the stance flown to instead.

The robot's tracks do not hold every body near a stance: a wall out of the cameras' view
during the survey, a wall's end the detector measured short.  A hull or an arm caught on
one keeps the vehicle off its stance however long it pushes.  The flight sees this on its
own navigation estimate alone: its progress along the learned path, its distance to the
stance and its lag behind the path's reference all stand still for ``stall_time``
(:class:`StallWatch`; near the stance the progress asked shrinks with the distance left, so
that a vehicle still settling onto its stance is not taken as held).  The stance is then
taken as blocked and the flight goes to the freest other candidate stance of the decided
grasp (:func:`unblocked_choice`: the goal's other symmetric heading, a lateral grasp's or a
push's other side), as the teacher takes another free stance when one is taken (Carrera et
al.'s learned approach placed anew); only to one whose hull and arm are clear of every track
by :data:`LEAST_CLEARANCE`: a candidate touching a track is no better than the stance given
up, and the flight keeps to its stance instead.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...geometry import wrap_angle
from ...validation import ValidationError, check_positive
from ._decision import VehicleGeometry, freest_stance, stance_clearance
from ._stance import StancePath

__all__ = ["LEAST_CLEARANCE", "StallWatch", "same_stance", "unblocked_choice"]

#: two candidate stances of one goal are the same when their frames' headings differ by less (rad)
_SAME_HEADING = 0.5
#: the least hull and arm clearance (m) of a stance flown to in place of a blocked one: the margin
#: by which a stance chosen anew must be clearer than the planned one
LEAST_CLEARANCE = 0.1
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
    *,
    least: float = LEAST_CLEARANCE,
) -> dict[str, float] | None:
    """The features of the freest candidate stance not ``blocked`` (``scene_features``' rule:
    of those :data:`FREE` m clear the nearest, else the freest), with its ``side`` and
    ``heading``; None when every candidate is blocked or less than ``least`` clear
    (:func:`stance_clearance`: its hull or its arm that near a track, or touching one, is no
    better a stance than the one given up; the flight then keeps to its stance).

    Parameters
    ----------
    paths : sequence of StancePath
        The decided grasp's candidate stances (:meth:`StanceModel.candidates`).
    blocked : sequence of (float, float)
        The stances given up, and the one flown to, ``(frame heading, side)``.
    goal : ndarray, shape (4,)
        The goal track's pose ``(x, y, z, yaw)``.
    goal_extent : ndarray, shape (2,)
        Its measured ``(height, longer side)``, m.
    others : list of (pose4 (4,), extent (2,))
        The other confirmed tracks.
    vehicle : ndarray, shape (4,)
        The vehicle's ``(x, y, z, yaw)``.
    geometry : VehicleGeometry, optional
    least : float, default :data:`LEAST_CLEARANCE`
        The least hull and arm clearance of a stance flown to instead, m.
    """
    if not (isinstance(least, (int, float)) and np.isfinite(least) and least >= 0.0):
        raise ValidationError(f"least must be a clearance of 0 m or more, got {least!r}")

    def admit(p: StancePath, f: Mapping[str, float]) -> bool:
        # not given up, and its hull and arm clear of every track
        unblocked = not same_stance(float(p.frame[3]), float(p.side), blocked)
        return unblocked and stance_clearance(f) >= least

    seabed, tops = float(goal[2] - goal_extent[0] / 2), float(goal_extent[0])
    return freest_stance(paths, goal, seabed, tops, others, vehicle, geometry or VehicleGeometry(), admit)
