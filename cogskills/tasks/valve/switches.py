"""The valve skill's switches fitted from the demonstrations: the contact that ends the reach, the
distance at which the reach starts, the rate the turn goes at and how far the valve turns per radian
of the tool's roll.

The robot's approach ends and its reach begins when its own sensed distance to the valve falls
below :func:`fit_reach_distance`; its reach ends when the F/T force exceeds
:func:`fit_contact_force`; its turning controller rolls the tool at most at
:func:`fit_turn_rate` and counts the valve's turn as the tool's roll times
:func:`fit_turn_ratio`.  The first two are estimated from the robot's own sensed channels
recorded in the demonstrations (features ``distance`` and ``wrench``) at the demonstrations'
events, the last two from the demonstrated tool roll (and, for the ratio, the valve's turn
the teacher recorded); all are stored with the skill (:class:`~cogskills.tasks.valve.metrics.ValveSwitches` in the leaf's
metrics): the robot never shares a switch with the teacher that showed the task.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ...data import Demonstration
from ...validation import ValidationError
from .metrics import ValveSwitches
from .state import EE_ROLL

__all__ = [
    "BAND_Z",
    "CONTACT_WINDOW",
    "CONTACT_QUANTILE",
    "NOISE_Z",
    "contact_event",
    "fit_contact_force",
    "fit_reach_distance",
    "fit_switches",
    "fit_turn_rate",
    "fit_turn_ratio",
]

#: the contact's level is the median force over this long from its first sample, s
CONTACT_WINDOW = 0.5
#: the fitted force lies below this fraction of the demonstrations' contact levels (before the margin)
CONTACT_QUANTILE = 0.25
#: the margin below the contact levels, in robust standard deviations of the free-motion force
NOISE_Z = 3.0
#: the free-motion band's half width, in the same deviations: a force above it is a contact
BAND_Z = 6.0
#: the free-motion window ends this long before the turn onset, where the contact is sought from, s
_GUARD = 0.3
#: normal-consistent scale of the median absolute deviation
_MAD = 1.4826


def contact_event(d: Demonstration) -> tuple[int, int]:
    """Sample indices ``(start of the reach, contact)`` of one valve demonstration.

    The reach starts at the first sample not labelled approach; the contact is the end
    of the reach segment the trainer cuts (:func:`~cogskills.tasks.valve.fit.valve_segment`:
    the onset of the turn, which the demonstrator starts as soon as it feels the bar).
    The per-sample labels come from a noisy distance, so their first ``manipulation``
    sample is not the contact: it may come seconds before or after it.

    Raises
    ------
    ValidationError
        When the demonstration has no reach (see ``valve_segment``).
    """
    from .fit import reach_start, valve_segment  # the segmenter lives with the recipe, which imports this module

    i_r = reach_start(d)
    return i_r, i_r + valve_segment(d, "reach").n_samples - 1


def _force(d: Demonstration) -> np.ndarray | None:
    w = d.features.get("wrench")
    if w is None or np.ndim(w) != 2 or np.shape(w)[1] < 3:
        return None
    f: np.ndarray = np.linalg.norm(np.asarray(w, float)[:, :3], axis=1)
    return f


def fit_contact_force(demos: Sequence[Demonstration]) -> tuple[float, int] | None:
    r"""The F/T force (N) that ends the reach, fitted from the demonstrations' contacts.

    For demonstration :math:`i` with sensed force magnitude :math:`f_{ij} = \lVert F_{ij}
    \rVert` (the first three channels of the feature ``wrench``), reach start :math:`j^r_i`
    and turn onset :math:`t^c_i` (``contact_event``), the free-motion samples are the
    reach's samples before :math:`t^c_i - \gamma` (:math:`\gamma` = 0.3 s), pooled over the
    demonstrations into :math:`\mathcal{P}`, with median :math:`\mu_0` and normal-consistent
    median absolute deviation :math:`\sigma_0 = 1.4826\, \operatorname{med} |f - \mu_0|`.
    The contact starts at the first sample from :math:`t^c_i - \gamma` on whose force leaves
    the free-motion band, and its level is the median force over its first
    ``CONTACT_WINDOW`` :math:`\tau` (the first ticks of the manipulation):

    .. math::

        j^*_i = \min\{j : t_{ij} \ge t^c_i - \gamma,\ f_{ij} > \mu_0 + Z \sigma_0\}, \qquad
        c_i = \operatorname{med}_{t_{ij^*_i} \le t_{ij} < t_{ij^*_i} + \tau} f_{ij}.

    The switch is the lower quartile (``CONTACT_QUANTILE`` :math:`q`) of the contact levels
    less ``NOISE_Z`` :math:`z` noise deviations, never inside the free-motion band
    (``BAND_Z`` :math:`Z`):

    .. math::

        \hat F = \max\left(Q_q(c_1, \dots, c_n) - z \sigma_0,\; \mu_0 + Z \sigma_0\right).

    The median over the window ignores the impact's spike at the first touch (tens of N for
    one sample) and the bounce after it; the lower quartile and the margin keep the switch
    below the contact of the gentlest demonstrations.  The turn onset only bounds where the
    contact is sought: the demonstrator aligns the tool's roll while it reaches, so the onset
    (traced back along the roll) may come a few samples before the touch.

    Parameters
    ----------
    demos : sequence of Demonstration
        Valve demonstrations with phase labels and the feature ``wrench`` (n, 6); the
        others, and those without a reach, are skipped.

    Returns
    -------
    (float, int) or None
        :math:`\hat F` (N) and the number of contacts it was fitted from; None when no
        demonstration gives free-motion samples and a contact that leaves their band.
    """
    found: list[tuple[np.ndarray, np.ndarray, int]] = []
    free: list[np.ndarray] = []
    for d in demos:
        f = _force(d)
        if f is None:
            continue
        try:
            i_r, k = contact_event(d)
        except ValidationError:
            continue
        t = np.asarray(d.t, float)
        before = f[i_r:k][t[i_r:k] < t[k] - _GUARD]
        if before.size == 0:
            continue
        free.append(before)
        found.append((f, t, k))
    if not free:
        return None
    noise = np.concatenate(free)
    mu0 = float(np.median(noise))
    sigma0 = _MAD * float(np.median(np.abs(noise - mu0)))
    band = mu0 + BAND_Z * sigma0
    levels: list[float] = []
    for f, t, k in found:
        out = np.flatnonzero((t >= t[k] - _GUARD) & (f > band))
        if out.size == 0:
            continue
        j = int(out[0])
        levels.append(float(np.median(f[(t >= t[j]) & (t < t[j] + CONTACT_WINDOW)])))
    if not levels:
        return None
    contact = float(np.quantile(levels, CONTACT_QUANTILE))
    return max(contact - NOISE_Z * sigma0, band), len(levels)


def fit_reach_distance(demos: Sequence[Demonstration]) -> tuple[float, int] | None:
    """The sensed distance (m) below which the reach starts, fitted at the demonstrations' labels.

    For demonstration :math:`i` with the robot's sensed distance :math:`d_{ij}` (feature
    ``distance``) and its first sample :math:`j_i` not labelled approach, the change lies
    between the last approach sample and the first reach sample; its estimate is their
    midpoint, and the switch is the median over the demonstrations:

    .. math::

        \\hat D = \\operatorname{med}_i \\tfrac12 \\left(d_{i, j_i - 1} + d_{i, j_i}\\right).

    Parameters
    ----------
    demos : sequence of Demonstration
        Valve demonstrations with phase labels and the feature ``distance``.

    Returns
    -------
    (float, int) or None
        :math:`\\hat D` (m) and the number of changes it was fitted from; None without any.
    """
    cross: list[float] = []
    for d in demos:
        dist = d.features.get("distance")
        if d.phase is None or dist is None:
            continue
        dist = np.asarray(dist, float).reshape(len(d.t), -1)[:, 0]
        out = np.flatnonzero(np.asarray(d.phase) != "approach")
        if out.size == 0 or out[0] == 0:
            continue
        j = int(out[0])
        pair = dist[j - 1 : j + 1]
        if np.all(np.isfinite(pair)):
            cross.append(float(np.mean(pair)))
    if not cross:
        return None
    return float(np.median(cross)), len(cross)


def fit_turn_rate(demos: Sequence[Demonstration]) -> tuple[float, int] | None:
    r"""The tool's roll rate (rad/s) in the turn, fitted from the demonstrated turns.

    For demonstration :math:`i` with the tool's roll :math:`\phi_{ij}` (``EE_ROLL``, unwrapped),
    its contact event :math:`j^c_i` (``contact_event``) and the sample :math:`j^e_i` where
    the roll is largest after it (the end of the turn), the demonstrated rate is the median of
    the roll's rate over the turn, and the fit the median over the demonstrations:

    .. math::

        \hat\omega = \operatorname{med}_i\ \operatorname{med}_{j^c_i \le j < j^e_i}
        \frac{\phi_{i, j+1} - \phi_{ij}}{t_{i, j+1} - t_{ij}}.

    The inner median ignores the pauses and the regrasps of a turn; the turning
    controller rolls no faster than :math:`\hat\omega`.

    Parameters
    ----------
    demos : sequence of Demonstration
        Valve demonstrations with phase labels and the tool's roll (``EE_ROLL``).

    Returns
    -------
    (float, int) or None
        :math:`\hat\omega` (rad/s) and the number of turns; None without a turn that rolls the
        tool forward.
    """
    rates: list[float] = []
    for d in demos:
        turn = _roll_turn(d)
        if turn is None:
            continue
        roll, k, e = turn
        if e - k < 2:
            continue
        r = float(np.median(np.diff(roll[k : e + 1]) / np.diff(np.asarray(d.t, float)[k : e + 1])))
        if r > 0:
            rates.append(r)
    if not rates:
        return None
    return float(np.median(rates)), len(rates)


def _roll_turn(d: Demonstration) -> tuple[NDArray[np.float64], int, int] | None:
    """The tool's unwrapped roll (n,), the turn's onset sample (``contact_event``) and the sample
    of the largest roll after it; None for a demonstration without the roll or a contact event."""
    if d.n_dofs <= EE_ROLL:
        return None
    try:
        _, k = contact_event(d)
    except ValidationError:
        return None
    roll = np.unwrap(np.asarray(d.x[:, EE_ROLL], float))
    return roll, k, k + int(np.argmax(roll[k:]))


def fit_turn_ratio(demos: Sequence[Demonstration]) -> tuple[float, int] | None:
    r"""The valve's turn per radian of the tool's roll while the grip holds, from the demonstrated turns.

    For demonstration :math:`i` whose grip held through the turn (one engagement,
    ``meta["engagements"]``, and a success), with the tool's roll :math:`\phi_{ij}`
    (``EE_ROLL``, unwrapped), its turn onset :math:`j^c_i` (``contact_event``), the sample
    :math:`j^e_i` where the roll is largest after it, the valve's angle when the tool met
    the bar :math:`\theta^c_i` (``meta["valve_angle_at_contact"]``) and the largest angle
    it reached :math:`\theta^e_i` (``meta["max_angle"]``; the teacher records both from the
    world), the ratio is the median over the demonstrations:

    .. math::

        \hat\kappa = \operatorname{med}_i
        \frac{\theta^e_i - \theta^c_i}{\phi_{i, j^e_i} - \phi_{i, j^c_i}}.

    Below 1 it holds the grip's compliance (the tool twists the coupling by the friction's
    torque over its stiffness before the valve moves) and any roll between the turn's onset
    and the grip's engagement.

    Parameters
    ----------
    demos : sequence of Demonstration
        Valve demonstrations with phase labels, the tool's roll and the teacher's record of
        the valve's angles (the others are skipped).

    Returns
    -------
    (float, int) or None
        :math:`\hat\kappa` and the number of turns; None without a held turn that rolls the
        tool forward.
    """
    ratios: list[float] = []
    for d in demos:
        m = d.meta
        start, end = m.get("valve_angle_at_contact"), m.get("max_angle")
        turn = _roll_turn(d)
        if turn is None or start is None or end is None or not m.get("success") or m.get("engagements") != 1:
            continue
        roll, k, e = turn
        rolled, turned = float(roll[e] - roll[k]), float(end) - float(start)
        if rolled > 0 and turned > 0:
            ratios.append(turned / rolled)
    if not ratios:
        return None
    return float(np.median(ratios)), len(ratios)


def fit_switches(demos: Sequence[Demonstration]) -> ValveSwitches | None:
    """The valve skill's fitted switches (:func:`fit_contact_force`, :func:`fit_reach_distance`,
    :func:`fit_turn_rate`, :func:`fit_turn_ratio`).

    Returns None when none can be fitted (the skill then runs on its configured fallbacks).
    """
    force = fit_contact_force(demos)
    reach = fit_reach_distance(demos)
    turn = fit_turn_rate(demos)
    ratio = fit_turn_ratio(demos)
    if force is None and reach is None and turn is None and ratio is None:
        return None
    return ValveSwitches(
        contact_force=None if force is None else force[0],
        reach_distance=None if reach is None else reach[0],
        turn_rate=None if turn is None else turn[0],
        n_contacts=0 if force is None else force[1],
        n_reaches=0 if reach is None else reach[1],
        n_turns=0 if turn is None else turn[1],
        turn_ratio=None if ratio is None else ratio[0],
        n_ratios=0 if ratio is None else ratio[1],
    )
