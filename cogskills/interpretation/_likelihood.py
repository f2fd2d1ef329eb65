"""Likelihoods of continuous evidence per configuration of its discrete parents.

pgmpy's discrete networks cannot hold continuous variables, so the
real-valued evidence of Santos et al. §III (joint angles Θ, laser vector F,
distance d) and our current estimate c enter through this layer: one density
per configuration of the evidence node's discrete parents, evaluated for a
batch of frames as a ``(B, K)`` table of log densities that the discrete
network takes as soft evidence.  Three kinds share one interface,
:class:`Likelihood`: a shrunk Gaussian (scikit-learn's
:class:`~sklearn.covariance.LedoitWolf`), a Gaussian mixture on a PCA
whitening, and a smoothed histogram for scalar features.

The interface and the training data are in ``_likelihood_base``; each kind
has its own module.
"""

from __future__ import annotations

from ._likelihood_base import FitData, Likelihood
from ._likelihood_gaussian import GaussianLikelihood
from ._likelihood_histogram import HistogramLikelihood
from ._likelihood_mixture import MixtureLikelihood

__all__ = [
    "FitData",
    "GaussianLikelihood",
    "HistogramLikelihood",
    "LIKELIHOOD_KINDS",
    "Likelihood",
    "MixtureLikelihood",
]

#: likelihood kinds by name (the ``likelihoods=`` option of the network)
LIKELIHOOD_KINDS: dict[str, type[Likelihood]] = {
    "gaussian": GaussianLikelihood,
    "mixture": MixtureLikelihood,
    "histogram": HistogramLikelihood,
}
