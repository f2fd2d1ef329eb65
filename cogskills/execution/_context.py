r"""The context the robot infers: object, grasp and phase from the network, with hysteresis.

The executor is given the mission goal only (the action); the rest of the
memory's key :math:`(a, o, g, p)` comes from sensing (Santos et al. §I, §V:
"on execution, the memory is constantly probed according to sensed
information"):

* the object :math:`\hat o` is the filtered MAP object of the interpretation
  network (:class:`~cogskills.interpretation.PhaseFilter`: the object is static
  over a stream, so its posterior accumulates every frame's laser, size,
  jaw and load evidence);
* the grasp is the robot's decision, taken once before the chain starts: of the
  grasps the memory has a skill for with the action (:math:`\mathcal G_a`), the one
  with the highest expected success for :math:`(a, \hat o)`,

  .. math::

      \hat g = \arg\max_{g \in \mathcal G_a}\, P(g \mid a, \hat o)
      \exp\Big(\frac{1}{T}\sum_{t=1}^{T} \log p(x^{target}_t \mid a, g)\Big),

  the network's :math:`P(G \mid A, O)` learned from the demonstrations (a grasp
  never demonstrated on an object keeps only its Dirichlet pseudo count) times
  the layout evidence: where the detected object lies horizontally in the vehicle
  frame, whose likelihood given (action, grasp) is learned across objects; the
  mean over the frames, as they all see one static layout through one fused estimate.  Without that
  evidence the filter's joint :math:`p(O, G \mid a, e_{0:t})` is used
  (:func:`decide_grasp` either way).  The memory's outcome record is not used: it
  holds the demonstrations' outcomes only, the same evidence the CPDs count, and
  no outcome of the robot's own runs;
* the phase is the filtered MAP phase (logged beside the chain's phase, whose
  switches are sensed events: the grasp point reached, F/T contact).

A MAP estimate flickers when two states are close; :class:`Hysteresis`
switches only when a rival leads the current state by ``margin`` in
posterior for ``dwell`` seconds, so the executor re-probes the memory on a
real change and not on noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError, check_positive

__all__ = ["Hysteresis", "SENSED_FEATURES", "decide_grasp", "sensed_features"]


class Hysteresis:
    """A MAP estimate that switches only on a clear, lasting lead.

    Parameters
    ----------
    margin : float
        Posterior lead (in [0, 1)) a rival needs over the current state.
    dwell : float
        Seconds the lead must last before the estimate switches.
    floor : float, default 0.0
        Posterior the rival itself needs (e.g. the confidence the first estimate needed),
        so that a switch never lands on a state the robot is not sure of.

    Attributes
    ----------
    value : str or None
        The current estimate (None before the first :meth:`update`).
    since : float
        Time of the last switch, s.

    Examples
    --------
    >>> h = Hysteresis(margin=0.2, dwell=0.5)
    >>> h.update(0.0, {"box": 0.9, "stone": 0.1})
    True
    >>> h.update(0.1, {"box": 0.45, "stone": 0.55}), h.value  # too small a lead
    (False, 'box')
    >>> h.update(0.2, {"box": 0.2, "stone": 0.8}), h.update(0.8, {"box": 0.2, "stone": 0.8})
    (False, True)
    >>> h.value
    'stone'
    """

    def __init__(self, margin: float, dwell: float, floor: float = 0.0) -> None:
        if not 0.0 <= float(margin) < 1.0:
            raise ValidationError(f"margin must be in [0, 1), got {margin!r}")
        if not 0.0 <= float(floor) <= 1.0:
            raise ValidationError(f"floor must be in [0, 1], got {floor!r}")
        check_positive("dwell", dwell, strict=False)
        self.floor = float(floor)
        self.margin = float(margin)
        self.dwell = float(dwell)
        self.value: str | None = None
        self.since = -math.inf
        self._rival: str | None = None
        self._rival_since = math.inf

    def reset(self, value: str | None = None, t: float = -math.inf) -> None:
        """Set the estimate to ``value`` (None: undecided) and forget any rival."""
        self.value = value
        self.since = t
        self._rival, self._rival_since = None, math.inf

    def update(self, t: float, posterior: Mapping[str, float]) -> bool:
        """Fold in this tick's posterior; True when the estimate changed.

        Parameters
        ----------
        t : float
            Time of the tick, s (non-decreasing).
        posterior : mapping of str to float
            The variable's posterior (its states to probabilities).

        Returns
        -------
        bool
        """
        if not posterior:
            raise ValidationError("posterior is empty; give the variable's states and their probabilities")
        best = max(posterior, key=lambda k: posterior[k])
        if self.value is None:
            self.reset(best, t)
            return True
        lead = posterior[best] - posterior.get(self.value, 0.0)
        if best == self.value or lead < self.margin or posterior[best] < self.floor:
            self._rival, self._rival_since = None, math.inf
            return False
        if best != self._rival:
            self._rival, self._rival_since = best, t
        if t - self._rival_since >= self.dwell:
            self.reset(best, t)
            return True
        return False


def decide_grasp(
    log_joint: NDArray[np.float64],
    objects: Sequence[str],
    grasps: Sequence[str],
    obj: str,
    allowed: Sequence[str] | None = None,
) -> tuple[str, dict[str, float]]:
    r"""The grasp of highest expected success for the inferred object.

    Parameters
    ----------
    log_joint : ndarray of shape (n_objects, n_grasps)
        The filtered joint log posterior ``log p(O, G | a, e_{0:t})`` (action given;
        :meth:`~cogskills.interpretation.PhaseFilter.log_joint`).
    objects, grasps : sequence of str
        The states of its two axes.
    obj : str
        The inferred object :math:`\hat o`.
    allowed : sequence of str, optional
        Grasps the action can make at all; every grasp when None.

    Returns
    -------
    grasp : str
        :math:`\arg\max_g p(g \mid a, \hat o, e_{0:t})`.
    posterior : dict of str to float
        That conditional over the grasps (sums to 1; 0 for grasps not allowed).

    Examples
    --------
    >>> import numpy as np
    >>> lj = np.log([[0.30, 0.05, 0.05], [0.01, 0.50, 0.09]])
    >>> g, p = decide_grasp(lj, ["box", "stone"], ["top", "lateral", "front"], "stone")
    >>> g, round(p["lateral"], 2)
    ('lateral', 0.83)
    """
    j = np.asarray(log_joint, float)
    if j.shape != (len(objects), len(grasps)):
        raise ValidationError(
            f"log_joint must have shape (n_objects, n_grasps) = ({len(objects)}, {len(grasps)}), got {j.shape}"
        )
    if obj not in objects:
        raise ValidationError(f"object {obj!r} is not a state of the network ({', '.join(objects)})")
    row = j[list(objects).index(obj)].copy()
    if allowed is not None:
        row[[g not in allowed for g in grasps]] = -np.inf
    top = row.max()
    if not np.isfinite(top) or np.isnan(row).any():
        raise ValidationError(f"no grasp has a finite log posterior for object {obj!r}; check the network")
    p = np.exp(row - top)
    p /= p.sum()
    post = {g: float(v) for g, v in zip(grasps, p)}
    return max(post, key=lambda g: post[g]), post


#: the extra sensed features of the pick streams (beyond Θ, F, d, c): where the detected object
#: lies in the vehicle frame, its measured size, the jaw opening and the F/T load
SENSED_FEATURES = ("target", "extent", "jaw", "load")


def sensed_features(
    obs: Any,
    n_arm: int = 4,
    target: NDArray[np.float64] | None = None,
    extent: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """The extra features of one observation, as the robot senses them.

    Parameters
    ----------
    obs : Observation
        One tick's sensed state.
    n_arm : int, default 4
        Arm joints in ``obs.joint_positions`` before the tool's opening (a jaw appends it).
    target : ndarray of shape (3,), optional
        The object's position (world) to use instead of this tick's raw detection, e.g.
        the executor's fused estimate (outliers gated).
    extent : ndarray of shape (2,), optional
        The object's size to use instead of this tick's raw measurement
        (``obs.extras["target_extent"]``), e.g. the fused mean
        (``TargetFilter.extent``).

    Returns
    -------
    dict of str to ndarray
        ``"target"`` (2,): the detected object's horizontal position in the vehicle frame
        (the navigation estimate's yaw), NaN without a detection: where the layout puts the
        object, which the grasp a layout affords depends on (its height is the object's own
        and the seabed's, not the layout's); ``"extent"`` (2,): the object's measured height
        and longer horizontal side, m, NaN without a measurement (what the object is,
        wherever it lies); ``"jaw"`` (1,): the jaw
        opening, m (absent without a jaw); ``"load"`` (1,): the F/T force magnitude, N.
    """
    out: dict[str, NDArray[np.float64]] = {}
    tp = obs.target_pose if target is None else target
    if tp is not None and np.all(np.isfinite(tp[:3])):
        pose = np.asarray(obs.vehicle_pose, float)
        c, s = math.cos(pose[5]), math.sin(pose[5])
        d = np.asarray(tp[:3], float) - pose[:3]
        out["target"] = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    else:
        out["target"] = np.full(2, np.nan)
    ext = extent
    if ext is None and obs.target_pose is not None:
        ext = getattr(obs, "extras", {}).get("target_extent")
    e = np.full(2, np.nan) if ext is None else np.asarray(ext, float).reshape(-1)
    out["extent"] = e.copy() if e.shape == (2,) else np.full(2, np.nan)
    q = np.asarray(obs.joint_positions, float)
    if q.size > n_arm:
        out["jaw"] = np.array([q[n_arm]])
    out["load"] = np.array([float(np.linalg.norm(np.asarray(obs.wrench, float)[:3]))])
    return out
