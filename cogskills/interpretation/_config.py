"""Configuration of the interpretation network: graph, states and likelihood kinds.

The defaults follow Santos et al. §III, Fig. 2 (action, phase, grasp, object
and the evidence Θ, F, d) plus the current regime R with its evidence c, the
estimated current force (Carrera et al. §IV-B1); :data:`PAPER_EVIDENCE` is
the figure's evidence graph, :data:`DEFAULT_EVIDENCE` the one the simulated
pick streams need (docs/interpretation.md says why).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from ..labels import vocabulary
from ..validation import ValidationError, check_positive
from ._likelihood import LIKELIHOOD_KINDS

__all__ = [
    "DEFAULT_EVIDENCE",
    "DEFAULT_LIKELIHOODS",
    "DEFAULT_STRUCTURE",
    "NetworkConfig",
    "PAPER_EVIDENCE",
    "likelihood_specs",
    "resolve_config",
]

#: discrete variables and their parents (Fig. 2 plus the regime)
DEFAULT_STRUCTURE: dict[str, tuple[str, ...]] = {
    "action": (),
    "phase": ("action",),
    "grasp": ("action",),
    "object": ("action", "grasp"),
    "regime": (),
}

#: continuous evidence (feature key of Demonstration.features) and its discrete parents
#: (departs from Fig. 2 where simulated pick streams need it: the arm's posture depends on
#: the action too, and the laser profile on where the object lies for the action and grasp;
#: see docs/interpretation.md; PAPER_EVIDENCE is the figure's)
DEFAULT_EVIDENCE: dict[str, tuple[str, ...]] = {
    "theta": ("action", "grasp", "phase"),
    "laser": ("object", "action", "grasp"),
    "distance": ("phase",),
    "current": ("regime",),
}

#: the evidence parents of Santos et al. Fig. 2 (Θ given grasp and phase; F given object)
PAPER_EVIDENCE: dict[str, tuple[str, ...]] = {
    "theta": ("grasp", "phase"),
    "laser": ("object",),
    "distance": ("phase",),
    "current": ("regime",),
}

#: likelihood kind of each evidence (see :data:`LIKELIHOOD_KINDS`); evidence not listed is
#: Gaussian
DEFAULT_LIKELIHOODS: dict[str, Any] = {
    "theta": "mixture",
    "laser": {"kind": "mixture", "n_pca": 12, "proximity": True},
    "distance": "histogram",
    "current": "gaussian",
}


class NetworkConfig(NamedTuple):
    """The checked graph and states of a network.

    Attributes
    ----------
    structure : dict of str to tuple of str
        Every discrete variable and its parents, in joint-table order.
    evidence : dict of str to tuple of str
        Every continuous evidence and its discrete parents.
    states : dict of str to tuple of str
        States of every discrete variable.
    """

    structure: dict[str, tuple[str, ...]]
    evidence: dict[str, tuple[str, ...]]
    states: dict[str, tuple[str, ...]]


def resolve_config(
    structure: Mapping[str, Sequence[str]] | None,
    evidence: Mapping[str, Sequence[str]] | None,
    states: Mapping[str, Sequence[str]] | None,
) -> NetworkConfig:
    """Check a network's graph and states, filling in the defaults.

    Parameters
    ----------
    structure : mapping of str to sequence of str or None
        Discrete variables and their parents; :data:`DEFAULT_STRUCTURE`
        when ``None``.
    evidence : mapping of str to sequence of str or None
        Continuous evidence and its parents; :data:`DEFAULT_EVIDENCE` when
        ``None``.
    states : mapping of str to sequence of str or None
        States per variable; a variable not given takes its label
        vocabulary (:mod:`cogskills.labels`).

    Returns
    -------
    NetworkConfig
    """
    struct = {str(k): tuple(v) for k, v in (structure or DEFAULT_STRUCTURE).items()}
    evid = {str(k): tuple(v) for k, v in (evidence or DEFAULT_EVIDENCE).items()}
    for var, parents in struct.items():
        for p in parents:
            if p not in struct:
                raise ValidationError(
                    f"structure: parent {p!r} of {var!r} is not a variable of the network; add it to structure"
                )
    for name, parents in evid.items():
        if name in struct:
            raise ValidationError(f"evidence name {name!r} clashes with a discrete variable")
        for p in parents:
            if p not in struct:
                raise ValidationError(f"evidence: parent {p!r} of {name!r} is not a variable of the network")
    out: dict[str, tuple[str, ...]] = {}
    given = dict(states or {})
    for var in struct:
        if var in given:
            vals = tuple(str(s) for s in given[var])
        else:
            try:
                vals = vocabulary(var).values
            except ValidationError:
                raise ValidationError(
                    f"no states given for variable {var!r} and no label vocabulary of "
                    f"that name; pass states={{{var!r}: [...]}}"
                ) from None
        if len(vals) < 1 or len(set(vals)) != len(vals):
            raise ValidationError(f"states of {var!r} must be distinct and non-empty, got {vals}")
        out[var] = vals
    unknown = set(given) - set(struct)
    if unknown:
        raise ValidationError(
            f"states given for unknown variable(s) {sorted(unknown)}; the network's variables are {', '.join(struct)}"
        )
    return NetworkConfig(struct, evid, out)


def likelihood_specs(
    likelihoods: str | Mapping[str, str | Mapping[str, Any]] | None,
    evidence: Mapping[str, Any],
) -> dict[str, tuple[str, dict[str, Any]]]:
    """Kind and fit options of every evidence's likelihood.

    Parameters
    ----------
    likelihoods : str, mapping or None
        One kind name for every evidence, or per evidence a kind name or a
        dict ``{"kind": ..., **fit options}``; evidence not given takes
        :data:`DEFAULT_LIKELIHOODS` (else ``"gaussian"``).
    evidence : mapping of str to any
        The network's evidence names.

    Returns
    -------
    dict of str to (str, dict)
        Per evidence: the kind and a fresh dict of its options.
    """
    if isinstance(likelihoods, str):
        given: dict[str, Any] = {e: likelihoods for e in evidence}
    elif likelihoods is None or isinstance(likelihoods, Mapping):
        given = dict(likelihoods or {})
    else:
        raise ValidationError(
            f"likelihoods must be a kind name or a dict of evidence to kind, got {type(likelihoods).__name__}"
        )
    unknown = set(given) - set(evidence)
    if unknown:
        raise ValidationError(
            f"likelihoods given for unknown evidence {sorted(unknown)}; the network's evidence is {', '.join(evidence)}"
        )
    out = {}
    for e in evidence:
        spec = given.get(e, DEFAULT_LIKELIHOODS.get(e, "gaussian"))
        if isinstance(spec, str):
            kind, options = spec, {}
        elif isinstance(spec, Mapping) and "kind" in spec:
            options = {str(k): v for k, v in spec.items() if k != "kind"}
            kind = spec["kind"]
        else:
            raise ValidationError(f"likelihoods[{e!r}] must be a kind name or a dict with a 'kind' key, got {spec!r}")
        if kind not in LIKELIHOOD_KINDS:
            raise ValidationError(
                f"unknown likelihood kind {kind!r} for {e}; expected one of {', '.join(LIKELIHOOD_KINDS)}"
            )
        allowed = {"reg_covar", "pool_over", *LIKELIHOOD_KINDS[kind].fit_options()}
        bad = sorted(set(options) - allowed)
        if bad:
            raise ValidationError(
                f"unknown option(s) {bad} for the {kind} likelihood of {e}; expected some of {sorted(allowed)}"
            )
        if "reg_covar" in options:
            check_positive(f"likelihoods[{e!r}]['reg_covar']", options["reg_covar"], strict=False)
        if "pool_over" in options:
            pv = options["pool_over"]
            if pv not in evidence[e]:
                raise ValidationError(
                    f"likelihoods[{e!r}]['pool_over'] must be one of the parents of {e} "
                    f"({', '.join(evidence[e]) or 'none'}), got {pv!r}"
                )
        out[e] = (str(kind), options)
    return out
