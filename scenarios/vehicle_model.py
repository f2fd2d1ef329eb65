r"""The vehicle model the robot believes: its mass, added mass and damping, not the simulator's.

A real I-AUV knows its hydrodynamic parameters only roughly: mass and damping
coefficients come from a CAD model, tank tests or an identification that is off
by ten or twenty per cent (Fossen, *Handbook of Marine Craft Hydrodynamics and
Motion Control*, Wiley 2011, §6-7; Ribas et al. 2012 for the Girona 500).  The
robot's estimators (the disturbance observer of
:class:`~scenarios.estimator.OnlineCurrentEstimator`) therefore run on a
:class:`VehicleModel` of their own, drawn once per episode from the simulator's
figures with a seeded relative error: every parameter :math:`p` becomes

.. math::

    \hat p = p\,(1 + s\,e), \qquad e \sim U(e_{min}, e_{max}),\ s = \pm 1 \text{ (equally likely)},

with :math:`[e_{min}, e_{max}] = [0.10, 0.20]` by default, each scalar of each
parameter drawn on its own.  The draws come from a generator of their own derived
from the world seed (:func:`model_rng`), so they shift no other random draw of the
world.  The simulated hull has no added mass (PyBullet integrates the rigid body
only), so the model's added mass is zero scaled, zero; the thrusters' geometry
(allocation) is the robot's own drawing and is not perturbed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.validation import ValidationError, check_array

from .vehicle import VehicleParams

__all__ = ["MODEL_ERROR", "MODEL_STREAM", "VehicleModel", "model_rng"]

#: relative error range of every parameter of the robot's model (the sign is drawn apart)
MODEL_ERROR = (0.10, 0.20)
#: tag of the model's own generator stream (:func:`model_rng`)
MODEL_STREAM = 31


def model_rng(seed: int) -> np.random.Generator:
    """The generator of the robot's model error for world ``seed`` (a stream no other draw uses)."""
    return np.random.default_rng([int(seed), MODEL_STREAM])


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """The translational model of the vehicle the robot's estimators run on (body frame, SI).

    Attributes
    ----------
    mass : float
        Rigid-body mass (hull and arm), kg.
    added_mass : ndarray, shape (3,)
        Added mass in surge, sway, heave, kg.
    linear_damping : ndarray, shape (3,)
        Linear damping in surge, sway, heave, N s/m.
    quadratic_damping : ndarray, shape (3,)
        Quadratic damping in surge, sway, heave, N s²/m².
    """

    mass: float
    added_mass: NDArray[np.float64]
    linear_damping: NDArray[np.float64]
    quadratic_damping: NDArray[np.float64]

    def __post_init__(self) -> None:
        if isinstance(self.mass, bool) or not isinstance(self.mass, (int, float)) or not self.mass > 0:
            raise ValidationError(f"VehicleModel.mass must be a positive number of kg, got {self.mass!r}")
        if not math.isfinite(self.mass):
            raise ValidationError(f"VehicleModel.mass must be finite, got {self.mass!r}")
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            a = check_array(name, getattr(self, name), shape=(3,))
            if np.any(a < 0):
                raise ValidationError(f"VehicleModel.{name} must be >= 0 on every axis, got {a.tolist()}")
            object.__setattr__(self, name, a)

    def as_array(self) -> NDArray[np.float64]:
        """Every parameter in one array (10,): mass, added mass, linear, quadratic damping."""
        return np.concatenate([[self.mass], self.added_mass, self.linear_damping, self.quadratic_damping])

    @classmethod
    def nominal(cls, params: VehicleParams, mass: float, added_mass: ArrayLike = (0.0, 0.0, 0.0)) -> VehicleModel:
        """The simulator's own figures (``params``' damping, ``mass`` kg; no added mass)."""
        return cls(
            float(mass),
            np.asarray(added_mass, float),
            np.asarray(params.linear_damping, float)[:3].copy(),
            np.asarray(params.quadratic_damping, float)[:3].copy(),
        )

    def perturbed(
        self, rng: np.random.Generator, error: tuple[float, float] = MODEL_ERROR
    ) -> tuple[VehicleModel, dict[str, NDArray[np.float64]]]:
        """This model with every scalar scaled by ``1 + s e`` (``e ~ U(error)``, ``s = ±1``).

        Returns the perturbed model and the factor of each parameter (``mass`` shape (1,),
        the others (3,)), in the order drawn: mass, added mass, linear, quadratic damping.
        """
        lo, hi = (float(v) for v in error)
        if not 0 <= lo <= hi < 1:
            raise ValidationError(f"Expected a model error range 0 <= lo <= hi < 1, got {error!r}")
        factors: dict[str, NDArray[np.float64]] = {}
        for name, n in (("mass", 1), ("added_mass", 3), ("linear_damping", 3), ("quadratic_damping", 3)):
            e = rng.uniform(lo, hi, n)
            s = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
            factors[name] = 1.0 + s * e
        model = VehicleModel(
            float(self.mass * factors["mass"][0]),
            self.added_mass * factors["added_mass"],
            self.linear_damping * factors["linear_damping"],
            self.quadratic_damping * factors["quadratic_damping"],
        )
        return model, factors

    @classmethod
    def believed(
        cls, params: VehicleParams, mass: float, seed: int, error: tuple[float, float] = MODEL_ERROR
    ) -> VehicleModel:
        """The robot's model in the world of ``seed``: the nominal one perturbed from :func:`model_rng`."""
        return cls.nominal(params, mass).perturbed(model_rng(seed), error)[0]
