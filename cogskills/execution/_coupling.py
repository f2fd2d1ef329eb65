r"""General extensions of a learned movement primitive, shared by every skill.

Two extensions of the DMP literature change how a learned model is run,
never what it learned:

* **Phase stopping** (:class:`PhaseStopping`).  The canonical system is
  slowed while the robot does not follow the movement and let go again when
  it catches up (Ijspeert, Nakanishi, Hoffmann, Pastor, Schaal, "Dynamical
  movement primitives: learning attractor models for motor behaviors",
  Neural Computation 25(2), 2013, §3.3, doi:10.1162/NECO_a_00393):

  .. math::

      \tau \dot s = -\frac{\alpha s}{1 + \alpha_e \lVert W (\tilde x - x) \rVert^2}

  with :math:`\tilde x` the position the primitive commanded one tick
  earlier, :math:`x` the sensed one and :math:`W` a diagonal of inverse
  error scales (one per DoF, so metres and radians add up).  The pace
  :math:`1 / (1 + \alpha_e e^2)` is 1 when the robot tracks the movement and
  tends to 0 as the error grows: the attractors wait for the robot instead
  of running ahead (a current pushing the vehicle, an arm at the edge of its
  workspace).

* **Goal adaptation** (:func:`goal_shift`).  A primitive learned in the
  frame of its target reaches the target wherever it is perceived: the state
  the primitive sees is expressed in the perceived target frame every tick,
  so the attractors' goal moves with the estimate.  An angular DoF whose
  goal is a sensed angle (a valve bar's) is shifted by that angle.

Both act on any :class:`~cogskills.skills.AttractorDMP` or
:class:`~cogskills.skills.ParametricDMP` (``step(..., phase_rate=...)``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import wrap_angle
from ..validation import ValidationError, check_array, check_positive

__all__ = ["PhaseStopping", "goal_shift"]


class PhaseStopping:
    r"""Pace of the canonical system from the tracking error (Ijspeert et al. 2013, §3.3).

    Parameters
    ----------
    scale : array-like, shape (D,)
        Error (in the DoF's unit) that counts as one: the weights :math:`W` are
        ``1 / scale``.  ``inf`` leaves a DoF out.
    gain : float, default 1.0
        :math:`\alpha_e`: the pace is ``1 / (1 + gain * e**2)`` for the
        weighted error norm ``e``.
    smoothing : float, default 0.0
        Time constant (s) of a first-order filter on the pace (0: none), so
        sensor noise on the error does not make the phase jitter.
    angular : array-like of bool, shape (D,), optional
        DoFs that are angles: their error is the wrapped difference.

    Attributes
    ----------
    rate : float
        The last pace, in ``(0, 1]``.
    """

    def __init__(
        self, scale: ArrayLike, gain: float = 1.0, smoothing: float = 0.0, angular: ArrayLike | None = None
    ) -> None:
        sc = np.asarray(scale, float)
        if sc.ndim != 1 or sc.size == 0 or np.any(np.isnan(sc)) or np.any(sc <= 0):
            raise ValidationError(
                "scale must be a 1-D array of positive errors per DoF (inf leaves a DoF out), e.g. 0.02 m, 0.1 rad"
            )
        self.weights = 1.0 / sc
        if angular is None:
            self.angular = np.zeros(sc.size, bool)
        else:
            ang = np.asarray(angular, bool)
            if ang.shape != sc.shape:
                raise ValidationError(f"angular must flag each of the {sc.size} DoFs of scale, got shape {ang.shape}")
            self.angular = ang
        self.gain = check_positive("gain", gain)
        self.smoothing = check_positive("smoothing", smoothing, strict=False)
        self.rate = 1.0

    def reset(self) -> None:
        """Back to the learned pace (1)."""
        self.rate = 1.0

    def error(self, desired: ArrayLike, sensed: ArrayLike) -> float:
        """The weighted tracking error ``e = ||W (desired - sensed)||``."""
        d = check_array("desired", desired, shape=self.weights.shape)
        x = check_array("sensed", sensed, shape=self.weights.shape)
        diff = d - x
        if self.angular.any():
            diff[self.angular] = wrap_angle(diff[self.angular])
        return float(np.linalg.norm(self.weights * diff))

    def update(self, desired: ArrayLike | None, sensed: ArrayLike, dt: float) -> float:
        """The pace for this tick from the commanded and the sensed position.

        Parameters
        ----------
        desired : array-like, shape (D,) or None
            Position the primitive commanded one tick earlier (None at the first tick: pace 1).
        sensed : array-like, shape (D,)
            Sensed position now.
        dt : float
            Control period, s.

        Returns
        -------
        float
            The pace in ``(0, 1]`` to pass as ``phase_rate``.
        """
        check_positive("dt", dt)
        target = 1.0 if desired is None else 1.0 / (1.0 + self.gain * self.error(desired, sensed) ** 2)
        if self.smoothing > 0:
            a = 1.0 - math.exp(-dt / self.smoothing)
            self.rate += a * (target - self.rate)
        else:
            self.rate = target
        return self.rate


def goal_shift(x: ArrayLike, index: int, sensed_goal: float, learned_goal: float) -> NDArray[np.float64]:
    """The state ``x (D,)`` seen by a primitive whose DoF ``index`` must end at ``sensed_goal``.

    The primitive learned to end that DoF at ``learned_goal``; shifting the
    sensed state by ``learned_goal - sensed_goal`` moves the whole movement
    (every attractor) so it ends on the sensed goal, and leaves velocities
    unchanged.

    Returns
    -------
    ndarray, shape (D,)
    """
    out = np.array(check_array("x", x, ndim=1), float)
    if not 0 <= index < out.size:
        raise ValidationError(f"index must address a DoF of x (0..{out.size - 1}), got {index!r}")
    out[index] += float(learned_goal) - float(sensed_goal)
    return out
