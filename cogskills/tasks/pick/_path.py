r"""The learned tip path placed between a phase's start and its goal (the start-goal frame).

The GMR mean path of a phase, :math:`r(s)` over the phase's normalised time
:math:`s \in [0, 1]` (mirrored to the task's side and taken relative to its own
end), is played in the frame of the phase's start :math:`p_0` (the tip at the
phase's entry) and its goal :math:`g`, spatially scaled like a DMP's forcing term
(Ijspeert et al. 2013, the goal and start adaptation of a DMP):

.. math::

    p(s) = g + M\, r(s), \qquad
    M = I + \frac{(\Delta - d)\, d^\top}{d^\top d}, \quad
    d = r(0), \; \Delta = p_0 - g.

:math:`M` is the least change of the identity that maps the demonstrated start onto
the tip (:math:`M d = \Delta`; directions across :math:`d` are played as learned).
Written out, :math:`p(s) = g + r(s) + (\Delta - d)\, \lambda(s)` with the path's own
progress :math:`\lambda(s) = r(s)^\top d / d^\top d` (1 at the start, 0 at the end), and
the played velocity is the learned path's :math:`\dot r` (the model's) plus the start-goal
adaptation :math:`(\Delta - d)\, \dot\lambda` (the coupling): the adaptation moves only while
the learned path moves toward its end, in step with it, and is 0 when the tip starts where
the demonstrations did (:math:`M = I`).  A path whose start and end are closer than
:data:`FRAME_MIN` has no direction to scale along: the minimum-jerk blend
:math:`\lambda(s) = 1 - b(s)` stands in for its progress (a hand-written law).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...execution._common import _smooth
from ...validation import ValidationError

__all__ = ["FRAME_MIN", "PlacedPath"]

#: a learned path whose start and end are closer than this (m) is not placed in their frame: the
#: start-goal map's gain ``|Delta - d| / |d|`` would grow without bound; the demonstrated phases
#: of the pick cells span 0.13-0.66 m, so none comes near it
FRAME_MIN = 0.02


@dataclass(frozen=True)
class PlacedPath:
    """A learned path placed between a start and a goal (see the module's docstring).

    Attributes
    ----------
    rel : ndarray, shape (n + 1, 3)
        The learned path :math:`r` at ``n + 1`` equally spaced phase values, relative to its
        end (mirrored to the side), m.
    goal : ndarray, shape (3,)
        Where the played path ends, :math:`g`, m.
    offset : ndarray, shape (3,)
        The start's offset from the demonstrated one, :math:`\\Delta - d`, m.
    direction : ndarray, shape (3,) or None
        :math:`d / d^\\top d` (1/m); None for a path shorter than ``FRAME_MIN`` (0.02 m).
    duration : float
        The phase's duration, s (the path is played over it).
    """

    rel: NDArray[np.float64]
    goal: NDArray[np.float64]
    offset: NDArray[np.float64]
    direction: NDArray[np.float64] | None
    duration: float

    def __post_init__(self) -> None:
        if self.rel.ndim != 2 or self.rel.shape[1] != 3 or self.rel.shape[0] < 2:
            raise ValidationError(f"rel must have shape (n + 1 >= 2, 3), got {self.rel.shape}; sample the path")
        if not self.duration > 0:
            raise ValidationError(f"duration must be > 0 s, got {self.duration!r}")

    @classmethod
    def place(cls, ref: ArrayLike, mirror: ArrayLike, start: ArrayLike, goal: ArrayLike, duration: float) -> PlacedPath:
        """The learned path ``ref`` (n + 1, 3: relative to the grasp point, canonical side)
        mirrored by ``mirror`` (3,) and placed from ``start`` (3,) to ``goal`` (3,) over
        ``duration`` s."""
        r = np.asarray(mirror, float) * np.asarray(ref, float)
        rel = r - r[-1]
        d = rel[0]
        dd = float(d @ d)
        g = np.asarray(goal, float)
        off = np.asarray(start, float) - g - d
        return cls(rel, g, off, None if dd < FRAME_MIN**2 else d / dd, float(duration))

    @property
    def framed(self) -> bool:
        """The path is placed by the start-goal map (False: the blend stands in)."""
        return self.direction is not None

    def _at(self, tp: float) -> tuple[float, int, float]:
        """Phase ``s`` (clipped), the sample interval ``i`` and the fraction ``a`` into it."""
        n = self.rel.shape[0] - 1
        s = min(max(tp / self.duration, 0.0), 1.0)
        i = min(int(s * n), n - 1)
        return s, i, s * n - i

    def _lambdas(self) -> NDArray[np.float64]:
        """The progress :math:`\\lambda` at the path's samples (n + 1,)."""
        if self.direction is None:
            s = np.linspace(0.0, 1.0, self.rel.shape[0])
            return np.asarray(1.0 - s**3 * (10 - 15 * s + 6 * s * s), float)
        seg = np.linalg.norm(np.diff(self.rel, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        lam = 1.0 - arc / max(float(arc[-1]), 1e-12)
        return np.asarray(lam * lam * (3.0 - 2.0 * lam), float)

    def stretch(self, limit: float) -> float:
        """How much longer (a factor >= 1) the path must be played so that its top speed is
        no more than the learned path's or ``limit`` (m/s), whichever is larger.

        A DMP's temporal scaling: a start far off the demonstrated one makes the adaptation
        carry more than the learned path does, in step with it; played in the learned time
        the set-point would run ahead of a tip held to the skill's speed limit."""
        n = self.rel.shape[0] - 1
        p = self.rel + self._lambdas()[:, None] * self.offset
        played = float(np.linalg.norm(np.diff(p, axis=0), axis=1).max()) * n / self.duration
        learned = float(np.linalg.norm(np.diff(self.rel, axis=0), axis=1).max()) * n / self.duration
        return max(1.0, played / max(learned, float(limit)))

    def progress(self, tp: float) -> tuple[float, float]:
        """The path's progress :math:`\\lambda` toward its end ``tp`` s in and its rate, 1/s."""
        s, i, a = self._at(tp)
        if self.direction is None:
            db = (30 * s * s * (1 - s) ** 2) / self.duration if s < 1.0 else 0.0
            return 1.0 - _smooth(s), -db
        lam = self._lambdas()
        n = self.rel.shape[0] - 1
        rate = float(lam[i + 1] - lam[i]) * n / self.duration if s < 1.0 else 0.0
        return float((1 - a) * lam[i] + a * lam[i + 1]), rate

    def point(self, tp: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The played path ``tp`` s in: its point (3,), the learned path's own velocity (3,) and
        the start-goal adaptation's (3,: the blend's on a path without extent), m and m/s."""
        s, i, a = self._at(tp)
        n = self.rel.shape[0] - 1
        r = (1 - a) * self.rel[i] + a * self.rel[i + 1]
        v = (self.rel[i + 1] - self.rel[i]) * n / self.duration if s < 1.0 else np.zeros(3)
        lam, rate = self.progress(tp)
        return self.goal + r + self.offset * lam, v, self.offset * rate
