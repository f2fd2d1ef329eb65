"""Labelled streams sampled from a known interpretation network.

Until the simulated pick scenario records labelled streams, the network and
its reports are tested on data whose generating model is known exactly:
:func:`synthetic_model` builds that model (the papers' variables, a 5-joint
arm, a 16-beam laser, the papers' current levels), :func:`synthetic_streams`
samples streams from it (approach → reach → manipulation, with the short,
low-variance reach-to-contact phase of Santos et al. Fig. 4) and can add
measurement noise the model does not know about, which is what makes
reach-to-contact look like approach frame by frame (their Table I d).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..data import Demonstration
from ..labels import Phase
from ..validation import ValidationError, check_positive, check_random_state
from ._levels import REGIME_PROTOTYPES
from ._network import InterpretationNetwork

__all__ = ["synthetic_model", "synthetic_streams", "frames_to_demos", "SYNTHETIC_STATES"]

#: states of the synthetic model (the papers' sets)
SYNTHETIC_STATES: dict[str, tuple[str, ...]] = {
    "action": ("pick-up", "push"),
    "phase": tuple(p.value for p in Phase),
    "grasp": ("top", "lateral", "front"),
    "object": ("box", "stone", "vessel"),
    "regime": ("none", "moderate", "high"),
}

# mean frames per phase of a stream; reach-to-contact is short
_DURATIONS = {"approach": (30, 60), "reach": (8, 16), "manipulation": (25, 50)}
# extra measurement noise per unit of `noise`: distance m, joint angle rad, laser m, force N
_NOISE_SCALE = {"distance": 0.08, "theta": 0.04, "laser": 0.03, "current": 0.3}


def _spd(rng: np.random.Generator, std: NDArray[np.float64], corr: float) -> NDArray[np.float64]:
    """A random covariance with standard deviations ``std`` and correlations up to ``corr``."""
    dim = std.shape[0]
    a = rng.standard_normal((dim, dim))
    r = a @ a.T / dim
    dinv = 1.0 / np.sqrt(np.diag(r))
    r = r * dinv[:, None] * dinv[None, :]
    r = (1.0 - corr) * np.eye(dim) + corr * r
    cov: NDArray[np.float64] = r * std[:, None] * std[None, :]
    return cov


def synthetic_model(seed: int = 0, n_joints: int = 5, n_beams: int = 16) -> InterpretationNetwork:
    """The known generating network of :func:`synthetic_streams`.

    Parameters
    ----------
    seed : int, default=0
        Seeds the small random parts (correlations, laser profiles).
    n_joints : int, default=5
        Length of Θ.
    n_beams : int, default=16
        Length of the laser vector F.

    Returns
    -------
    InterpretationNetwork
        Built with :meth:`InterpretationNetwork.from_parameters`.

    Examples
    --------
    >>> from cogskills.interpretation import synthetic_model
    >>> net = synthetic_model(0)
    >>> net.variables, net.feature_dims
    (('action', 'phase', 'grasp', 'object', 'regime'), {'theta': 5, 'laser': 16, 'distance': 1, 'current': 3})
    """
    if n_joints < 1 or n_beams < 1:
        raise ValidationError("n_joints and n_beams must be >= 1")
    rng = np.random.default_rng(seed)
    st = SYNTHETIC_STATES
    cpds: dict[str, tuple[tuple[str, ...], NDArray[np.float64]]] = {
        "action": ((), np.array([0.6, 0.4])),
        "phase": (("action",), np.array([[0.48, 0.47], [0.13, 0.13], [0.39, 0.40]])),
        "grasp": (("action",), np.array([[0.60, 0.02], [0.38, 0.08], [0.02, 0.90]])),
        "object": (
            ("action", "grasp"),
            np.array(
                [
                    [[0.40, 0.45, 0.30], [0.60, 0.55, 0.65]],
                    [[0.35, 0.30, 0.40], [0.30, 0.35, 0.25]],
                    [[0.25, 0.25, 0.30], [0.10, 0.10, 0.10]],
                ]
            ),
        ),
        "regime": ((), np.array([0.5, 0.3, 0.2])),
    }
    th_means, th_covs = _theta_gaussians(rng, n_joints)
    # distance to the target per phase
    d_means = np.array([[0.6], [0.25], [0.05]])
    d_covs = np.array([[[0.25**2]], [[0.05**2]], [[0.02**2]]])
    profiles, f_covs = _laser_gaussians(rng, n_beams)
    # current force per regime, N (Carrera et al. §IV-B1)
    c_means = np.array([REGIME_PROTOTYPES[r] for r in st["regime"]])
    c_covs = np.stack([np.diag([0.3, 0.6, 0.4]) ** 2] * 3)
    trans = np.array([[0.975, 0.025, 0.0], [0.0, 0.92, 0.08], [0.0, 0.0, 1.0]])
    return InterpretationNetwork.from_parameters(
        st,
        cpds,
        {
            "theta": (("grasp", "phase"), th_means, th_covs),
            "laser": (("object",), profiles, f_covs),
            "distance": (("phase",), d_means, d_covs),
            "current": (("regime",), c_means, c_covs),
        },
        transition=trans,
    )


def _theta_gaussians(rng: np.random.Generator, n_joints: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Means ``(9, n_joints)`` and covariances of the joint angles per (grasp, phase)."""
    # joint angles per (grasp, phase): a posture per grasp, an offset per phase
    base = rng.uniform(-1.0, 1.0, size=(3, n_joints))
    base[:, -1] = [0.0, 1.2, -1.0]  # the wrist roll tells the grasps apart
    offset = np.zeros((3, n_joints))
    offset[0, : min(3, n_joints)] = [0.0, -0.12, 0.12][: min(3, n_joints)]
    offset[2, : min(3, n_joints)] = [0.0, 0.08, -0.08][: min(3, n_joints)]
    spread = np.array([0.15, 0.05, 0.06])  # reach: low variance (Santos Fig. 4)
    th_means = np.empty((9, n_joints))
    th_covs = np.empty((9, n_joints, n_joints))
    for g in range(3):
        for p in range(3):
            k = g * 3 + p
            th_means[k] = base[g] + offset[p]
            th_covs[k] = _spd(rng, np.full(n_joints, spread[p]), 0.5)
    return th_means, th_covs


def _laser_gaussians(rng: np.random.Generator, n_beams: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Means ``(3, n_beams)`` and covariances of the laser profiles per object."""
    # laser range profiles per object (box: flat, stone: bumpy, vessel: curved)
    u = np.linspace(-1.0, 1.0, n_beams)
    profiles = np.stack(
        [
            1.0 - 0.05 * (np.abs(u) < 0.6),
            1.0 - 0.12 * np.cos(3.0 * np.pi * u) * np.exp(-(u**2)),
            1.0 - 0.25 * (1.0 - u**2),
        ]
    )
    profiles += 0.01 * rng.standard_normal(profiles.shape)
    f_covs = np.stack([_spd(rng, np.full(n_beams, 0.05), 0.6) for _ in range(3)])
    return profiles, f_covs


def synthetic_streams(
    seed: int,
    n_streams: int = 30,
    *,
    model: InterpretationNetwork | None = None,
    noise: float = 0.0,
    dt: float = 0.1,
) -> list[Demonstration]:
    """Labelled streams sampled from a known network.

    Parameters
    ----------
    seed : int
        Seeds the sampling (a fresh ``np.random.default_rng(seed)``).
    n_streams : int, default=30
        Number of streams.
    model : InterpretationNetwork, default=None
        The generating network; ``None`` is :func:`synthetic_model(0)
        <synthetic_model>`.  It needs the variables of :data:`SYNTHETIC_STATES` and
        the evidence theta, laser, distance, current.
    noise : float, default=0.0
        Extra Gaussian measurement noise the model does not know, in units
        of (0.08 m distance, 0.04 rad joint angle, 0.03 m laser, 0.3 N force).
    dt : float, default=0.1
        Sample period, s.

    Returns
    -------
    list of Demonstration
        ``x`` = joint angles, ``features`` theta/laser/distance/current,
        per-sample ``phase``, ``regime`` = the regime's prototype force,
        ``meta["regime_level"]``.

    Notes
    -----
    Per stream the static labels (action, grasp, object, regime) are drawn
    from the model's CPDs; the phases follow approach → reach →
    manipulation with uniform durations (30–60, 8–16, 25–50 frames); each
    frame's evidence is drawn from the model's Gaussians given the labels.

    Examples
    --------
    >>> from cogskills.interpretation import synthetic_streams
    >>> demos = synthetic_streams(0, 2)
    >>> len(demos), sorted(demos[0].features)
    (2, ['current', 'distance', 'laser', 'theta'])
    >>> list(dict.fromkeys(demos[0].phase.tolist()))
    ['approach', 'reach', 'manipulation']
    """
    if int(n_streams) < 1:
        raise ValidationError(f"n_streams must be >= 1, got {n_streams}")
    check_positive("noise", noise, strict=False)
    check_positive("dt", dt)
    net = model if model is not None else synthetic_model(0)
    rng = check_random_state(seed)
    states = net.states_
    for v in SYNTHETIC_STATES:
        if v not in states:
            raise ValidationError(f"model has no variable {v!r}; use synthetic_model()")
    return [_stream(net, rng, k, seed, noise, dt) for k in range(int(n_streams))]


def _stream(
    net: InterpretationNetwork, rng: np.random.Generator, s: int, seed: int, noise: float, dt: float
) -> Demonstration:
    """Stream ``s``: static labels, the phase sequence, then every frame's evidence."""
    states = net.states_
    liks = net.likelihoods_
    lab = _draw_static(net, rng)
    phases = []
    for p in SYNTHETIC_STATES["phase"]:
        lo, hi = _DURATIONS[p]
        phases += [p] * int(rng.integers(lo, hi + 1))
    n = len(phases)
    pidx = np.asarray([states["phase"].index(p) for p in phases], np.intp)
    idx = {v: np.full(n, states[v].index(lab[v]), np.intp) for v in lab}
    idx["phase"] = pidx
    feats: dict[str, NDArray[np.float64]] = {}
    for e, g in liks.items():
        cards = [len(states[p]) for p in g.parents]
        conf = np.ravel_multi_index(tuple(idx[p] for p in g.parents), cards)
        x = g.sample(conf, rng)
        if noise > 0 and e in _NOISE_SCALE:
            x = x + noise * _NOISE_SCALE[e] * rng.standard_normal(x.shape)
        feats[e] = x
    theta = feats["theta"]
    level = lab["regime"]
    return Demonstration(
        np.arange(n) * dt,
        theta,
        action=lab["action"],
        object=lab["object"],
        grasp=lab["grasp"],
        dof_names=[f"q{i}" for i in range(theta.shape[1])],
        angular=[True] * theta.shape[1],
        phase=phases,
        regime=list(REGIME_PROTOTYPES.get(level, (0.0, 0.0, 0.0))),
        features=feats,
        source=f"synthetic:{seed}:{s}",
        meta={"regime_level": level, "synthetic_seed": int(seed), "noise": float(noise)},
    )


def _draw_static(net: InterpretationNetwork, rng: np.random.Generator) -> dict[str, str]:
    """Ancestral draw of every variable but the phase."""
    idx: dict[str, int] = {}
    order = [v for v in net.variables if v != "phase"]
    while order:
        for v in list(order):
            parents, table = net.cpds_[v]
            if all(p in idx for p in parents):
                key: tuple[Any, ...] = (slice(None), *[idx[p] for p in parents])
                col = table[key]
                idx[v] = int(rng.choice(len(col), p=col / col.sum()))
                order.remove(v)
    return {v: net.states_[v][i] for v, i in idx.items()}


def frames_to_demos(
    labels: dict[str, NDArray[np.str_]], features: dict[str, NDArray[np.float64]], dt: float = 0.1
) -> list[Demonstration]:
    """Group independent frames (from :meth:`InterpretationNetwork.sample`) into demonstrations.

    Frames sharing action, grasp, object and regime become one
    demonstration (any order of phases); groups of one frame are dropped
    (a demonstration needs two samples).

    Parameters
    ----------
    labels : dict of str to ndarray of str, shape (n,)
        Action, grasp, object, regime and phase of every frame.
    features : dict of str to ndarray, shape (n, dim)
        Evidence of every frame.
    dt : float, default=0.1
        Sample period, s.

    Returns
    -------
    list of Demonstration
    """
    keys = np.stack([labels[v] for v in ("action", "grasp", "object", "regime")], axis=1)
    out = []
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    for j, (a, g, o, r) in enumerate(uniq.tolist()):
        rows = np.flatnonzero(inv == j)
        if rows.size < 2:
            continue
        feats: dict[str, Any] = {e: x[rows] for e, x in features.items()}
        out.append(
            Demonstration(
                np.arange(rows.size) * dt,
                feats.get("theta", np.zeros((rows.size, 1))),
                action=a,
                object=o,
                grasp=g,
                phase=labels["phase"][rows].tolist(),
                features=feats,
                meta={"regime_level": r},
            )
        )
    return out
