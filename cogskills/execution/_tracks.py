r"""Multi-target tracking of anonymous detections: gating, optimal assignment, birth and death.

In an open scene the detector reports every visible object and obstacle as an
anonymous :class:`~cogskills.execution.Detection`: no identity says which
detection of one observation continues which of the last.  The
:class:`MultiTargetTracker` builds those identities itself (a global nearest
neighbour tracker, Bar-Shalom, Willett and Tian, *Tracking and Data Fusion*,
YBS 2011, ch. 3; Blackman and Popoli, *Design and Analysis of Modern Tracking
Systems*, Artech House 1999, §6.5):

* **state**: per track a constant-position Kalman filter over
  :math:`s = (x, y, z, \psi)` (position and yaw), a random walk of density
  ``process_std`` (m s^-1/2) and ``yaw_rate_std`` (rad s^-1/2): the objects of
  a scene lie still, and a pushed one is followed by its new detections.  This is
  the model of :class:`~cogskills.execution.TargetFilter` without the velocity,
  with its wrapped yaw innovation and its per-axis defaults, but one joint
  :math:`4 \times 4` covariance, since a detection's covariance
  (``Detection.covariance``, its rows and columns 0, 1, 2, 5) couples the axes;
* **latency**: each detection is fused at its capture time
  (``Detection.stamp``, older than the observation): the covariance grows by
  :math:`Q\,\max(t_{det} - t_{track}, 0)` before the update;
* **gating**: a detection may continue a track only when the squared
  Mahalanobis distance of its innovation, :math:`d^2 = y^\top S^{-1} y` with
  :math:`S = P + Q\,\Delta t + R`, is at most the ``gate_probability`` quantile of
  :math:`\chi^2_4` (:attr:`TrackerConfig.gate`);
* **assignment**: the one-to-one assignment of the observation's detections to
  tracks that minimises :math:`\sum d^2` over the assigned pairs plus the gate for
  every detection left over (so a gated pair always beats no pair), solved by
  :func:`scipy.optimize.linear_sum_assignment` on the gated costs augmented with
  one "no track" column per detection;
* **birth**: every detection left over starts a *tentative* track, confirmed
  once it has ``confirm_hits`` hits within its first ``confirm_scans`` scans (an
  observation with at least one new detection is a scan), deleted as soon as it
  can no longer reach them: an outlier or a reflection lives a few scans and is
  never confirmed;
* **merging**: two tracks not hit in one scan during the last ``confirm_scans``
  scans (two detections of one observation are two objects, or an object and a
  clutter detection) whose estimates agree, a squared Mahalanobis distance
  :math:`\Delta^\top (P_1 + P_2)^{-1} \Delta` at most the ``merge_probability``
  quantile of :math:`\chi^2_4`, are one object: a true detection gated out of its
  track (one in a thousand), or a clutter detection beside an object, starts a
  second track that the object's next detections feed in turns; the younger is
  fused into the older (information form), which keeps its identity.  The merge
  gate lies below the association gate, so a detection just gated out is not
  merged back at once;
* **death**: a track unseen for more than ``max_unseen`` seconds (the
  observation's time against the capture time of its newest hit) is deleted;
* **extent**: the measured sizes of a track's hits (``Detection.extent``, e.g.
  height and longer side) are folded into a running median of the newest
  ``extent_window`` ones, which one outlying measurement does not move.

Detections repeated unchanged (``Detection.new`` False) are fused once, and a
robot that reports no detections gets its finite target pose taken as one
captured at the observation's time, as for the
:class:`~cogskills.execution.TargetFilter`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from ..geometry import wrap_angle
from ..validation import ValidationError
from ._target import _detections
from ._track_state import _AXES, CONFIRMED, TENTATIVE, Track, TrackerConfig
from .robot import Detection, Observation

__all__ = ["MultiTargetTracker", "gated_assignment"]


class MultiTargetTracker:
    """Tracks of every object an open scene's detector reports, identities kept over time.

    Parameters
    ----------
    config : TrackerConfig, optional
        Its settings (the defaults when None).

    Attributes
    ----------
    tracks : list of Track
        Every live track, tentative and confirmed, in birth order.
    assignment : tuple of (int or None)
        For each detection of the last :meth:`update`'s observation, the id of the track
        it was fused into or started (None: not used, a repeat or an invalid one).
    now : float
        Time of the last observation, s.

    Notes
    -----
    One :meth:`update` with :math:`n` usable detections and :math:`m` tracks costs
    :math:`O(nm)` for the gated costs (batched :math:`4 \\times 4` solves) and
    :math:`O(n^2 (n + m))` for the assignment; memory is :math:`O(nm + mK)`
    with :math:`K` the extent window.

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills.execution import Detection, MultiTargetTracker, Observation
    >>> z = np.zeros(6)
    >>> tracker = MultiTargetTracker()
    >>> for k in range(3):
    ...     t = 0.2 * k
    ...     dets = (Detection(t, np.array([1.0, 0, -5, 0, 0, 0])), Detection(t, np.array([0, 2.0, -5, 0, 0, 1])))
    ...     confirmed = tracker.update(Observation(t + 0.1, z, z, z[:4], z[:4], z, z, detections=dets))
    >>> [(tr.id, tr.confirmed) for tr in confirmed]
    [(1, True), (2, True)]
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        if config is None:
            config = TrackerConfig()
        if not isinstance(config, TrackerConfig):
            raise ValidationError(f"config must be a TrackerConfig, got {type(config).__name__}")
        self.config = config
        self._gate = config.gate
        self._merge_gate = config.merge_gate
        self._Q = config.process_cov()
        self.reset()

    def reset(self) -> None:
        """Forget every track."""
        self.tracks: list[Track] = []
        self.assignment: tuple[int | None, ...] = ()
        self.now = -math.inf
        self._next_id = 1
        self._scan = 0  # scans so far

    @property
    def confirmed(self) -> list[Track]:
        """The confirmed tracks, in birth order."""
        return [tr for tr in self.tracks if tr.confirmed]

    def get(self, track_id: int) -> Track | None:
        """The live track of that id, None when it has died (or never was).  O(m)."""
        return next((tr for tr in self.tracks if tr.id == track_id), None)

    def drop(self, track_id: int) -> Track:
        """Delete the live track ``track_id`` (its object is known to be elsewhere: a caller
        that found the track continuing it) and return it.  O(m).

        Raises
        ------
        ValidationError
            When no live track has that id.
        """
        tr = self.get(track_id)
        if tr is None:
            raise ValidationError(f"no live track {track_id!r} to drop; live: {[t.id for t in self.tracks]}")
        self.tracks.remove(tr)
        for other in self.tracks:
            other._apart.pop(tr.id, None)
        return tr

    # ------------------------------------------------------------ the interface
    def update(self, obs: Observation) -> list[Track]:
        """Fold in the new detections of ``obs``; returns the confirmed tracks.

        The observation's usable detections (new, a finite (6,) pose, a finite capture time
        not after ``obs.time``) are assigned to the tracks one to one (see the module's
        description), the assigned ones fused, the others start tentative tracks; then the
        tracks unseen for too long or failing their M of N die.
        """
        t = float(obs.time)
        dets = _detections(obs)
        usable = [i for i, d in enumerate(dets) if _usable(d, t)]
        assigned: list[int | None] = [None] * len(dets)
        if usable:
            z = np.stack([_measurement(dets[i]) for i in usable])  # (n, 4)
            R = np.stack([self.config.measurement_cov(dets[i]) for i in usable])  # (n, 4, 4)
            stamps = np.array([float(dets[i].stamp) for i in usable])
            pairs = self.associate(z, R, stamps)
            for tr in self.tracks:
                tr.scans += 1
            taken = {k for k, _ in pairs}
            for k, j in pairs:
                tr = self.tracks[j]
                self._fuse(tr, z[k], R[k], stamps[k])
                tr._fold_extent(dets[usable[k]].extent)
                assigned[usable[k]] = tr.id
            # births in a canonical order (time, then pose), so the identities do not depend on
            # the order the detector listed its detections in
            rest = sorted((k for k in range(len(usable)) if k not in taken), key=lambda k: (stamps[k], *z[k]))
            for k in rest:
                tr = Track(self._next_id, z[k], R[k], float(stamps[k]), self.config.extent_window)
                tr._fold_extent(dets[usable[k]].extent)
                self._next_id += 1
                self.tracks.append(tr)
                assigned[usable[k]] = tr.id
            self._scan += 1
            hit = [i for i in assigned if i is not None]
            for i in hit:
                mate = self.get(i)
                if mate is not None:
                    mate._apart.update((j, self._scan) for j in hit if j != i)
            merged = self._merge()
            assigned = [merged.get(i, i) if i is not None else None for i in assigned]
        self.now = max(self.now, t)
        self.assignment = tuple(assigned)
        self._promote_and_prune()
        return self.confirmed

    def costs(self, z: NDArray[np.float64], R: NDArray[np.float64], stamps: NDArray[np.float64]) -> NDArray[np.float64]:
        """Squared Mahalanobis distance of every detection to every track, shape (n, m).

        Parameters
        ----------
        z : ndarray, shape (n, 4)
            Detected (x, y, z, yaw).
        R : ndarray, shape (n, 4, 4)
            Their covariances.
        stamps : ndarray, shape (n,)
            Their capture times, s.

        Returns
        -------
        ndarray, shape (n, m)
            :math:`d^2_{ij} = y_{ij}^\\top S_{ij}^{-1} y_{ij}` (yaw innovation wrapped).
        """
        n, m = len(z), len(self.tracks)
        if n == 0 or m == 0:
            return np.zeros((n, m))
        x = np.stack([tr._x for tr in self.tracks])  # (m, 4)
        P = np.stack([tr._P for tr in self.tracks])  # (m, 4, 4)
        seen = np.array([tr.last_seen for tr in self.tracks])  # (m,)
        dt = np.maximum(stamps[:, None] - seen[None, :], 0.0)  # (n, m)
        S = P[None] + dt[..., None, None] * self._Q + R[:, None]  # (n, m, 4, 4)
        y = z[:, None, :] - x[None, :, :]  # (n, m, 4)
        y[..., 3] = wrap_angle(y[..., 3])
        d2: NDArray[np.float64] = np.einsum("nmi,nmi->nm", y, np.linalg.solve(S, y[..., None])[..., 0])
        return d2

    def associate(
        self, z: NDArray[np.float64], R: NDArray[np.float64], stamps: NDArray[np.float64]
    ) -> list[tuple[int, int]]:
        """The gated one-to-one assignment of detections to tracks (nothing is changed).

        Parameters
        ----------
        z, R, stamps
            As for :meth:`costs`.

        Returns
        -------
        list of (int, int)
            (detection row, index into ``tracks``) pairs, each row and each track at
            most once, every pair inside the gate, minimising the sum of their
            :math:`d^2` plus the gate per detection left over.
        """
        d2 = self.costs(z, R, stamps)
        return gated_assignment(d2, self._gate)

    # ------------------------------------------------------------ the model
    def _fuse(self, tr: Track, z: NDArray[np.float64], R: NDArray[np.float64], stamp: float) -> None:
        """One Kalman update of ``tr`` with a detection captured at ``stamp`` (Joseph form)."""
        dt = max(stamp - tr.last_seen, 0.0)
        P = tr._P + dt * self._Q
        y = z - tr._x
        y[3] = wrap_angle(y[3])
        S = P + R
        K = np.linalg.solve(S, P).T  # P S^-1 (P and S symmetric)
        x = tr._x + K @ y
        x[3] = wrap_angle(x[3])
        ImK = np.eye(len(_AXES)) - K
        P = ImK @ P @ ImK.T + K @ R @ K.T
        tr._x, tr._P = x, 0.5 * (P + P.T)
        tr.last_seen = max(tr.last_seen, stamp)
        tr.hits += 1

    def _separation(self, a: Track, b: Track) -> float:
        """Squared Mahalanobis distance between two tracks' estimates, both predicted to the
        later of their capture times."""
        t = max(a.last_seen, b.last_seen)
        S = a._P + b._P + (2 * t - a.last_seen - b.last_seen) * self._Q
        y = b._x - a._x
        y[3] = wrap_angle(y[3])
        return float(y @ np.linalg.solve(S, y))

    def _mergeable(self, a: Track, b: Track) -> bool:
        last = a._apart.get(b.id)
        if last is not None and self._scan - last < self.config.confirm_scans:
            return False  # hit in one scan lately: two objects (or one and a clutter detection)
        return self._separation(a, b) <= self._merge_gate

    def _merge(self) -> dict[int, int]:
        """Fuse every younger track into an older one it may be merged with; returns the ids
        merged away and the ids they were merged into.  O(m^2) per pass."""
        into: dict[int, int] = {}
        changed = True
        while changed:
            changed = False
            for i, a in enumerate(self.tracks):
                b = next((b for b in self.tracks[i + 1 :] if self._mergeable(a, b)), None)
                if b is not None:
                    self._absorb(a, b)
                    into = {k: (a.id if v == b.id else v) for k, v in into.items()}
                    into[b.id] = a.id
                    changed = True
                    break
        return into

    def _absorb(self, a: Track, b: Track) -> None:
        """Fuse track ``b`` (younger, never hit in a scan with ``a``) into ``a`` and drop it:
        two estimates of one object from disjoint detections, in information form."""
        t = max(a.last_seen, b.last_seen)
        Pa = a._P + (t - a.last_seen) * self._Q
        Pb = b._P + (t - b.last_seen) * self._Q
        P = np.linalg.inv(np.linalg.inv(Pa) + np.linalg.inv(Pb))
        y = b._x - a._x
        y[3] = wrap_angle(y[3])
        x = a._x + P @ np.linalg.solve(Pb, y)
        x[3] = wrap_angle(x[3])
        a._x, a._P = x, 0.5 * (P + P.T)
        # hits of both in one scan (an object and a clutter detection, long ago) count once
        a.last_seen, a.hits = t, min(a.hits + b.hits, a.scans)
        if b.confirmed:
            a.status = CONFIRMED
        a._extents.extend(b._extents)
        self.tracks.remove(b)
        a._apart.pop(b.id, None)
        for tr in self.tracks:
            last = tr._apart.pop(b.id, None)
            if last is not None and tr is not a:
                tr._apart[a.id] = a._apart[tr.id] = max(last, a._apart.get(tr.id, last))

    def _promote_and_prune(self) -> None:
        cfg = self.config
        live = []
        for tr in self.tracks:
            if self.now - tr.last_seen > cfg.max_unseen:
                continue
            if tr.status == TENTATIVE:
                if tr.hits >= cfg.confirm_hits:
                    tr.status = CONFIRMED
                elif tr.hits + (cfg.confirm_scans - tr.scans) < cfg.confirm_hits:
                    continue  # can no longer reach M hits in its first N scans
            live.append(tr)
        if len(live) < len(self.tracks):
            ids = {tr.id for tr in live}
            for tr in live:
                tr._apart = {i: k for i, k in tr._apart.items() if i in ids}
        self.tracks = live

    # ------------------------------------------------------------ invariants
    def _check(self) -> None:
        """Raise :class:`~cogskills.validation.ValidationError` unless every invariant holds.

        Checks: identities unique, increasing in birth order and below the next one; every
        state finite with its yaw in [-pi, pi]; every covariance finite, symmetric and
        positive semi-definite; hits at most scans; a tentative track still able to reach
        its M of N, a confirmed one with M hits; no track unseen past ``max_unseen``; at
        most ``extent_window`` extents per track; the last assignment one to one.
        """
        cfg, problems = self.config, []
        ids = [tr.id for tr in self.tracks]
        if ids != sorted(set(ids)) or (ids and ids[-1] >= self._next_id):
            problems.append(f"track ids {ids} not unique and increasing below {self._next_id}")
        for tr in self.tracks:
            if not np.all(np.isfinite(tr._x)) or abs(tr._x[3]) > math.pi + 1e-12:
                problems.append(f"track {tr.id}: state {tr._x} not finite or yaw not wrapped")
            P = tr._P
            if not np.all(np.isfinite(P)) or not np.allclose(P, P.T, atol=1e-12):
                problems.append(f"track {tr.id}: covariance not finite and symmetric")
            elif np.linalg.eigvalsh(P).min() < -1e-12:
                problems.append(f"track {tr.id}: covariance not positive semi-definite")
            if not 1 <= tr.hits <= tr.scans:
                problems.append(f"track {tr.id}: {tr.hits} hits in {tr.scans} scans")
            if tr.status == TENTATIVE and tr.hits + cfg.confirm_scans - tr.scans < cfg.confirm_hits:
                problems.append(f"track {tr.id}: tentative but can no longer be confirmed")
            if tr.status == CONFIRMED and tr.hits < cfg.confirm_hits:
                problems.append(f"track {tr.id}: confirmed with {tr.hits} < {cfg.confirm_hits} hits")
            if self.now - tr.last_seen > cfg.max_unseen:
                problems.append(f"track {tr.id}: unseen for {self.now - tr.last_seen:g} s > max_unseen")
            if len(tr._extents) > cfg.extent_window:
                problems.append(f"track {tr.id}: {len(tr._extents)} extents > extent_window")
            for i, k in tr._apart.items():
                other = self.get(i)
                if i == tr.id or other is None or other._apart.get(tr.id) != k or not 0 < k <= self._scan:
                    problems.append(f"track {tr.id}: the tracks hit with it {tr._apart} not live and mutual")
                    break
        for i, a in enumerate(self.tracks):
            for b in self.tracks[i + 1 :]:
                if self._mergeable(a, b):
                    problems.append(f"tracks {a.id} and {b.id} are one object but not merged")
        used = [a for a in self.assignment if a is not None]
        if len(used) != len(set(used)):
            problems.append(f"assignment {self.assignment} gives one track two detections")
        if problems:
            raise ValidationError("tracker is inconsistent: " + "; ".join(problems))


def gated_assignment(d2: NDArray[np.float64], gate: float) -> list[tuple[int, int]]:
    """The one-to-one assignment of rows to columns of least cost, every pair inside ``gate``.

    Minimises :math:`\\sum_{(i, j)} d^2_{ij} + \\text{gate} \\cdot |\\text{rows left over}|`
    over assignments whose pairs all have :math:`d^2_{ij} \\le` ``gate``: the cost matrix
    augmented with one column per row (leaving it over, at the gate's cost) and the pairs
    outside the gate forbidden, solved by :func:`scipy.optimize.linear_sum_assignment`.

    Parameters
    ----------
    d2 : ndarray, shape (n, m)
        Costs (squared Mahalanobis distances) of row i to column j.
    gate : float
        Largest cost of a pair.

    Returns
    -------
    list of (int, int)
        The (row, column) pairs, by row.  O(n^2 (n + m)).
    """
    d2 = np.asarray(d2, float)
    n, m = d2.shape
    if n == 0 or m == 0:
        return []
    big = np.inf
    cost = np.full((n, m + n), big)
    cost[:, :m] = np.where(d2 <= gate, d2, big)
    cost[np.arange(n), m + np.arange(n)] = gate
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if j < m]


def _measurement(det: Detection) -> NDArray[np.float64]:
    """(x, y, z, yaw) of a detection, shape (4,)."""
    out: NDArray[np.float64] = np.asarray(det.pose, float)[_AXES]
    return out


def _usable(det: Detection, t: float) -> bool:
    """A new detection with a finite (6,) pose, captured at a finite time not after ``t``."""
    stamp = float(det.stamp)
    pose = np.asarray(det.pose, float)
    return bool(det.new and math.isfinite(stamp) and stamp <= t and pose.shape == (6,) and np.all(np.isfinite(pose)))
