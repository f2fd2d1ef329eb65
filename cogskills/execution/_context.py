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

:class:`ContextInference` holds all of it for one run: the executor hands it
each tick's observation and asks it whether the context is clear enough to
start, to switch phase or to keep the object, and what changed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..labels import PHASES
from ..validation import ValidationError, check_positive
from ._common import SafetyAbort
from ._config import ExecutorConfig
from ._log import RunLog

if TYPE_CHECKING:
    from ..interpretation import PhaseFilter
    from ._target import TargetFilter

__all__ = ["ContextInference", "Hysteresis", "SENSED_FEATURES", "decide_grasp", "sensed_features"]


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
        (the newest ``obs.detections[-1].extent``), e.g. the fused mean
        (``TargetFilter.extent``).

    Returns
    -------
    dict of str to ndarray
        ``"target"`` (2,): the detected object's horizontal position in the vehicle frame
        (the navigation estimate's yaw) as (ahead, |to the side|), NaN without a detection:
        where the layout puts the object, which the grasp a layout affords depends on (its
        height is the object's own and the seabed's, not the layout's).  The side enters by its
        magnitude: the vehicle and the arm are symmetric about the vehicle's x-z plane, so an
        object on the port side affords what its mirror image on the starboard side does (a
        lateral grasp from either side is one grasp), and a layout demonstrated on one side is
        recognised on the other; ``"extent"`` (2,): the object's measured height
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
        out["target"] = np.array([c * d[0] + s * d[1], abs(-s * d[0] + c * d[1])])
    else:
        out["target"] = np.full(2, np.nan)
    ext = extent
    if ext is None and obs.target_pose is not None and obs.detections:
        ext = obs.detections[-1].extent
    e = np.full(2, np.nan) if ext is None else np.asarray(ext, float).reshape(-1)
    out["extent"] = e.copy() if e.shape == (2,) else np.full(2, np.nan)
    q = np.asarray(obs.joint_positions, float)
    if q.size > n_arm:
        out["jaw"] = np.array([q[n_arm]])
    out["load"] = np.array([float(np.linalg.norm(np.asarray(obs.wrench, float)[:3]))])
    return out


#: (object, grasp) -> whether the memory answers every phase of the chain for them
Answerable = Callable[[str, str], bool]


class ContextInference:
    """The context of one run as the robot infers it: object, grasp and phase.

    The rule: the object is the network's filtered MAP object, the grasp the
    decision of :func:`decide_grasp` among the grasps the memory has a skill for
    (``answerable``), taken once at the start gate; both must hold above their
    thresholds (``object_confidence``, ``grasp_confidence``) for ``reprobe_dwell``
    seconds before the chain starts.  After the start the object switches only
    through its :class:`Hysteresis` (floored at ``object_confidence``), the filtered
    phase through its own; the grasp is never re-decided (the evidence for it is
    then the robot's own motion towards it).  A given object or grasp is used as it
    is and never inferred.

    Parameters
    ----------
    network : DiscreteBayesNet or None
        The interpretation network of the action (None: nothing is inferred).
    action : str
        The mission goal.
    config : ExecutorConfig
    log : RunLog
        Where the filtered phase's switches are logged.
    answerable : callable (object, grasp) -> bool
        Whether the memory has the action's skills for that object and grasp.
    object, grasp : str, optional
        Given instead of inferred.

    Attributes
    ----------
    filter : PhaseFilter or None
        The network's filter over the run (None without a network).
    posteriors : dict of str to dict of str to float
        This tick's filtered posteriors.
    interpreted : dict of str to str
        This tick's MAP estimate.
    filtered_phase : str or None
    phase_confidence : float
    phase_posterior : list of float
        The phase posterior in :data:`~cogskills.labels.PHASES` order (NaN before the
        first interpretation), logged every tick.
    grasp_posterior : dict of str to float
        The grasp decision's posterior (empty until it is taken).
    committed : bool
        The context has passed the start gate.
    """

    def __init__(
        self,
        network: Any,
        action: str,
        config: ExecutorConfig,
        log: RunLog,
        answerable: Answerable,
        *,
        object: str | None = None,
        grasp: str | None = None,
    ) -> None:
        self.network = network
        self.action = action
        self.config = cfg = config
        self.log = log
        self.answerable = answerable
        self.given_object = object
        self.given_grasp = grasp
        self.mode = "given" if object is not None and grasp is not None else "inferred"
        self.filter: PhaseFilter | None = None
        if network is not None:
            from ..interpretation import PhaseFilter

            change = None
            if object is None and "object" in network.states_ and cfg.object_change > 0:
                change = {"object": cfg.object_change}
            self.filter = PhaseFilter(network, given={"action": action}, change=change)
        self.filtered_phase: str | None = None
        self.phase_confidence = 0.0
        self.interpreted: dict[str, str] = {}
        self.posteriors: dict[str, dict[str, float]] = {}
        self.grasp_posterior: dict[str, float] = {}
        self.phase_posterior = [math.nan] * 3
        self.committed = False
        self.hysteresis = {
            "object": Hysteresis(cfg.reprobe_margin, cfg.reprobe_dwell, floor=cfg.object_confidence),
            "phase": Hysteresis(cfg.reprobe_margin, cfg.reprobe_dwell),
        }
        self._layout_ll: NDArray[np.float64] | None = None  # sum over frames of log p(target | a, g), used as a mean
        self._layout_n = 0  # frames in that sum
        self._grasp_prior: NDArray[np.float64] | None = None
        self._gate: tuple[tuple[str, str], float] | None = None  # (object, grasp) above threshold, since

    # ------------------------------------------------------------ each tick
    def interpret(self, obs: Any, distance: float, target: TargetFilter) -> None:
        """Fold in one observation (``distance`` the ``d`` to read, ``target`` the fused estimate)."""
        if self.filter is None or self.network is None:
            return
        ev: dict[str, Any] = {}
        dims = self.network.feature_dims
        if "theta" in dims:
            ev["theta"] = np.asarray(obs.joint_positions[: dims["theta"]], float)
        if "laser" in dims and obs.laser is not None and obs.laser.size == dims["laser"]:
            ev["laser"] = np.asarray(obs.laser, float)
        if "distance" in dims and np.isfinite(distance):
            ev["distance"] = np.array([distance])
        if "current" in dims and obs.current is not None:
            ev["current"] = np.asarray(obs.current, float)
        if any(k in dims for k in SENSED_FEATURES):
            for k, v in sensed_features(obs, target=target.pos, extent=target.extent).items():
                if k in dims and v.size == dims[k] and np.all(np.isfinite(v)):
                    ev[k] = v
        try:
            res = self.filter.update(ev)
        except ValidationError:
            self.filter.reset()
            return
        self.posteriors = {k: dict(v) for k, v in res.posteriors.items()}
        self.interpreted = dict(res.map)
        if "target" in ev and not self.committed:
            self._fold_layout(ev["target"])
        post = res.posteriors["phase"]
        self.filtered_phase = res.map["phase"]
        self.phase_confidence = float(post[self.filtered_phase])
        self.phase_posterior = [float(post.get(p, np.nan)) for p in PHASES]

    def _fold_layout(self, target: Any) -> None:
        """Add this frame's log p(target | a, g) (up to a constant) to the layout evidence."""
        net = self.network
        grasps = net.states_["grasp"]
        if self._grasp_prior is None:
            pr = net.query({"action": self.action}).posteriors["grasp"]
            self._grasp_prior = np.array([pr[g] for g in grasps])
        post = net.query({"target": target, "action": self.action}).posteriors["grasp"]
        with np.errstate(divide="ignore"):
            ll = np.log(np.maximum([post[g] for g in grasps], 1e-300)) - np.log(self._grasp_prior)
        ll -= ll.max()
        self._layout_ll = ll if self._layout_ll is None else self._layout_ll + ll
        self._layout_n += 1

    def track(self, t: float, phase: str) -> list[str]:
        """Fold this tick's posteriors into the hysteresis; the inferred fields that changed."""
        if not self.committed or not self.posteriors:
            return []
        changed = []
        if self.given_object is None and self.hysteresis["object"].update(t, self.posteriors["object"]):
            changed.append("object")
        if self.hysteresis["phase"].update(t, self.posteriors["phase"]):
            self.log.event(t, "filtered phase", phase=self.hysteresis["phase"].value, chain=phase)
        # the grasp is a decision, taken once at the start gate: the evidence for it after the
        # start is the robot's own motion towards it, so re-deciding on that would be circular
        return changed

    # ------------------------------------------------------------ the gates
    def decide(self, t: float) -> tuple[bool, str, str, str]:
        """Read the context from the filter (before the start gate): (ready, why not, object, grasp)."""
        cfg = self.config
        if self.filter is None or self.network is None:
            return False, "no interpretation network in the memory to infer it from", "", ""
        if not self.posteriors:
            return False, "no interpretation yet", "", ""
        obj = self.given_object
        if obj is None:
            post = self.posteriors["object"]
            obj = max(post, key=lambda k: post[k])
            if post[obj] < cfg.object_confidence:
                self._gate = None
                why = f"object {obj} at p={post[obj]:.2f} < object_confidence {cfg.object_confidence:g}"
                return False, why, "", ""
        grasp = self.given_grasp
        if grasp is None:
            grasp, gp = self.grasp_for(obj)
            self.grasp_posterior = gp
            if gp[grasp] < cfg.grasp_confidence:
                self._gate = None
                why = f"grasp {grasp} at p={gp[grasp]:.2f} < grasp_confidence {cfg.grasp_confidence:g}"
                return False, why, "", ""
        # the same object and grasp above their thresholds for the dwell, not one lucky frame
        if self._gate is None or self._gate[0] != (obj, grasp):
            self._gate = ((obj, grasp), t)
        if t - self._gate[1] < cfg.reprobe_dwell and self.mode == "inferred":
            why = f"object and grasp {obj}/{grasp} not yet held for reprobe_dwell {cfg.reprobe_dwell:g} s"
            return False, why, "", ""
        return True, "", obj, grasp

    def commit(self, obj: str, t: float) -> None:
        """The context passed the start gate with object ``obj`` at time ``t``."""
        if self.mode != "given":
            self.hysteresis["object"].reset(obj, t)
        self.committed = True

    def grasp_for(self, obj: str) -> tuple[str, dict[str, float]]:
        """The grasp decision for ``obj``: P(G | A, O) times the layout evidence, over the
        grasps the memory has a skill for (``answerable``).

        With a ``target`` evidence (where the detected object lies in the vehicle frame,
        given action and grasp) the layout evidence is that one alone, accumulated over
        the frames; the laser also depends on the grasp, but a scan unlike every
        demonstrated one favours the grasps never demonstrated with the object (their
        pooled likelihood), which says nothing about the layout.  Without it, the
        filter's joint of object and grasp.
        """
        if self.filter is None or self.network is None:
            raise SafetyAbort("grasp unknown: no interpretation network to decide it")
        st = self.network.states_
        # a grasp the memory has no skill for with this action and object, not even by its
        # fallback, cannot succeed: its expected success is zero whatever the network says
        allowed = [g for g in st["grasp"] if self.answerable(obj, g)] or None
        if self._layout_ll is None:
            return decide_grasp(self.filter.log_joint(("object", "grasp")), st["object"], st["grasp"], obj, allowed)
        prior = self.network.query({"action": self.action, "object": obj}).posteriors["grasp"]
        with np.errstate(divide="ignore"):
            # the mean over frames: each frame sees the same static layout through the same
            # fused estimate, one observation and not n independent ones
            row = np.log(np.array([prior[g] for g in st["grasp"]])) + self._layout_ll / max(self._layout_n, 1)
        lj = np.full((len(st["object"]), len(st["grasp"])), -np.inf)
        lj[list(st["object"]).index(obj)] = row
        return decide_grasp(lj, st["object"], st["grasp"], obj, allowed)

    def phase_ready(self, old: str, new: str) -> Callable[[], tuple[bool, str]]:
        """A gate: the filtered phase backs the switch ``old -> new`` (``phase_confidence``)."""

        def ready() -> tuple[bool, str]:
            cfg = self.config
            post = self.posteriors.get("phase")
            if post is None:
                return True, ""
            p = max(post.get(old, 0.0), post.get(new, 0.0))
            if p >= cfg.phase_confidence:
                return True, ""
            return False, f"phase {old}->{new} at p={p:.2f} < phase_confidence {cfg.phase_confidence:g}"

        return ready

    def object_ready(self, obj: str) -> tuple[bool, str]:
        """A gate: the object in use ``obj`` is still above ``object_confidence``."""
        post = self.posteriors.get("object")
        if self.given_object is not None or post is None:
            return True, ""
        p = post.get(obj, 0.0)
        if p >= self.config.object_confidence:
            return True, ""
        return False, f"object {obj} at p={p:.2f} < object_confidence {self.config.object_confidence:g}"

    def posterior_json(self) -> dict[str, dict[str, float]]:
        """The posteriors (and the grasp decision's) rounded for the log."""
        out = {k: {s: round(float(p), 6) for s, p in v.items()} for k, v in self.posteriors.items()}
        if self.grasp_posterior:
            out["grasp_decision"] = {s: round(float(p), 6) for s, p in self.grasp_posterior.items()}
        return out
