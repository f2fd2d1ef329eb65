"""Skill models: GMM encoding with GMR synthesis, attractor DMP, parametric DMP.

Every model follows the scikit-learn estimator contract (``__init__`` stores
keyword parameters, ``fit`` validates and returns ``self``, fitted attributes
end in ``_``) and converts to and from :class:`cogskills.ModelData`.
"""

from ._dmp import AttractorDMP
from ._gmm import GMMSkill
from ._gmr import gmr_predict
from ._pdmp import INFLUENCE_MODES, ParametricDMP, influence_weights

__all__ = ["AttractorDMP", "GMMSkill", "INFLUENCE_MODES", "ParametricDMP", "gmr_predict", "influence_weights"]
