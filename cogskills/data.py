"""The data model: demonstrations and memory contexts.

Notation (shared by the whole package)
--------------------------------------
``n``   number of samples of one demonstration
``D``   number of degrees of freedom (columns of the state)
``P``   length of the regime parameter vector ``q`` (e.g. the current force, N)
``t``   times ``(n,)``, strictly increasing, seconds
``x``   state ``(n, D)``; columns flagged in ``angular`` are angles in radians
"""

from __future__ import annotations

import builtins
import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .labels import ACTIONS, GRASPS, OBJECTS, PHASES
from .validation import ValidationError, check_array, check_names

__all__ = ["Context", "Demonstration", "DEMONSTRATION_SCHEMA_VERSION"]

DEMONSTRATION_SCHEMA_VERSION = 1


class Context(NamedTuple):
    """A memory leaf key ``(action, object, grasp, phase)`` (Santos §IV-A).

    The tuple order is the B-tree's sort order, so a prefix such as
    ``("pick-up",)`` selects every skill of one action.
    """

    action: str
    object: str
    grasp: str
    phase: str

    def validated(self) -> Context:
        """Return self after checking every label against its vocabulary."""
        ACTIONS.check(self.action)
        OBJECTS.check(self.object)
        GRASPS.check(self.grasp)
        PHASES.check(self.phase)
        return self

    def __str__(self) -> str:
        return "/".join(self)


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One labelled demonstration of a task.

    Parameters
    ----------
    t : array-like, shape (n,)
        Sample times in seconds, finite and strictly increasing.
    x : array-like, shape (n, D)
        State per sample, finite.
    dof_names : sequence of str, length D, default=None
        Names of the columns of ``x``; ``None`` names them ``q0 .. q{D-1}``.
    angular : sequence of bool, length D, default=None
        Which columns are angles (radians); they use wrapped differences.
        ``None`` flags none.
    action, object, grasp : str
        Task labels, checked against the vocabularies of :mod:`cogskills.labels`.
    phase : sequence of str, length n, default=None
        Phase per sample (approach / reach / manipulation).
    regime : array-like, shape (P,), default=None
        Regime parameter vector, e.g. the estimated current force in N.
    features : mapping of str to array-like, shape (n, k) or (n,), default=None
        Sensed features per sample (joint angles ``theta``, laser ranges
        ``laser``, end-effector distance ``distance``, current ``current``).
    source : str, default=""
        Where it came from (file path, ``"expert"``...). Not part of the hash.
    meta : mapping, default=None
        Free JSON-able metadata. Not part of the hash.

    Raises
    ------
    ValidationError
        Naming the field and the fix, for any inconsistent input.

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills import Demonstration
    >>> t = np.linspace(0.0, 2.0, 5)
    >>> d = Demonstration(t, np.column_stack([t, np.sin(t)]), action="push", object="box",
    ...                   grasp="front", dof_names=["x", "yaw"], angular=[False, True])
    >>> d.n_samples, d.n_dofs, d.duration, d.angular.tolist()
    (5, 2, 2.0, [False, True])
    >>> d.x.flags.writeable
    False
    >>> Demonstration(t[::-1], t, action="push", object="box", grasp="front")
    Traceback (most recent call last):
        ...
    cogskills.validation.ValidationError: t must be strictly increasing; t[1]=1.5 follows t[0]=2.0 (sort the samples and drop duplicates)
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    action: str
    object: str
    grasp: str
    dof_names: tuple[str, ...] = ()
    angular: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    phase: NDArray[np.str_] | None = None
    regime: NDArray[np.float64] | None = None
    features: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    source: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)

    # long by its checks: one block per field, in the order of the signature
    def __init__(
        self,
        t: ArrayLike,
        x: ArrayLike,
        *,
        action: str,
        object: str,
        grasp: str,
        dof_names: Sequence[str] | None = None,
        angular: Sequence[bool] | NDArray[np.bool_] | None = None,
        phase: Sequence[str] | NDArray[np.str_] | None = None,
        regime: ArrayLike | None = None,
        features: Mapping[str, ArrayLike] | None = None,
        source: str = "",
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        t_arr = check_array("t", t, ndim=1, min_rows=2)
        if np.any(np.diff(t_arr) <= 0):
            i = int(np.argmax(np.diff(t_arr) <= 0))
            raise ValidationError(
                f"t must be strictly increasing; t[{i + 1}]={float(t_arr[i + 1])!r} follows "
                f"t[{i}]={float(t_arr[i])!r} (sort the samples and drop duplicates)"
            )
        x_arr = check_array("x", x)
        if x_arr.ndim == 1:
            x_arr = x_arr[:, None]
        if x_arr.ndim != 2:
            raise ValidationError(f"Expected x with 2 dimensions (n, D), got shape {x_arr.shape}")
        n, d = x_arr.shape
        if n != t_arr.shape[0]:
            raise ValidationError(f"x has {n} samples but t has {t_arr.shape[0]}; both need one row per sample")
        if d == 0:
            raise ValidationError("x has no columns; a demonstration needs at least one DoF")
        names = check_names("dof_names", dof_names if dof_names is not None else [f"q{i}" for i in range(d)], d)
        if angular is None:
            ang = np.zeros(d, bool)
        else:
            ang = np.asarray(angular, dtype=bool)
            if ang.shape != (d,):
                raise ValidationError(f"Expected angular with {d} elements (one per DoF), got {ang.size}")
        ph = None
        if phase is not None:
            ph = np.asarray([str(p) for p in phase], dtype=np.str_)
            if ph.shape != (n,):
                raise ValidationError(f"Expected phase with {n} elements (one per sample), got {ph.size}")
            for p in np.unique(ph):
                PHASES.check(str(p))
        reg = None
        if regime is not None:
            reg = check_array("regime", regime)
            reg = np.atleast_1d(reg)
            if reg.ndim != 1 or reg.size == 0:
                raise ValidationError(f"Expected regime as a non-empty vector (P,), got shape {reg.shape}")
        feats: dict[str, NDArray[np.float64]] = {}
        for key, value in (features or {}).items():
            arr = check_array(f"features[{key!r}]", value)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[0] != n:
                raise ValidationError(
                    f"Expected features[{key!r}] with {n} rows (one per sample), got shape {arr.shape}"
                )
            feats[str(key)] = arr
        for arr in (t_arr, x_arr, ang, *feats.values()):
            arr.setflags(write=False)
        if reg is not None:
            reg.setflags(write=False)
        if ph is not None:
            ph.setflags(write=False)
        set_ = _set
        set_(self, "t", t_arr)
        set_(self, "x", x_arr)
        set_(self, "action", ACTIONS.check(action))
        set_(self, "object", OBJECTS.check(object))
        set_(self, "grasp", GRASPS.check(grasp))
        set_(self, "dof_names", names)
        set_(self, "angular", ang)
        set_(self, "phase", ph)
        set_(self, "regime", reg)
        set_(self, "features", feats)
        set_(self, "source", str(source))
        set_(self, "meta", dict(meta or {}))

    # ------------------------------------------------------------------ views
    @property
    def n_samples(self) -> int:
        """Number of samples ``n``."""
        return int(self.t.shape[0])

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom ``D``."""
        return int(self.x.shape[1])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def context(self, phase: str) -> Context:
        """The memory key of this demonstration for one phase."""
        return Context(self.action, self.object, self.grasp, PHASES.check(phase))

    def phase_slice(self, phase: str) -> Demonstration:
        """The samples of one phase as a new demonstration (same labels)."""
        if self.phase is None:
            raise ValidationError("this demonstration has no per-sample phase; pass phase=... when creating it")
        mask = self.phase == PHASES.check(phase)
        if mask.sum() < 2:
            raise ValidationError(f"phase {phase!r} has {int(mask.sum())} samples; at least 2 are needed")
        return Demonstration(
            self.t[mask],
            self.x[mask],
            action=self.action,
            object=self.object,
            grasp=self.grasp,
            dof_names=self.dof_names,
            angular=self.angular,
            phase=self.phase[mask],
            regime=self.regime,
            features={k: v[mask] for k, v in self.features.items()},
            source=self.source,
            meta=self.meta,
        )

    # ---------------------------------------------------------- persistence
    def labels_json(self) -> dict[str, Any]:
        """The JSON-able, non-array part (labels, names, schema version)."""
        return {
            "schema_version": DEMONSTRATION_SCHEMA_VERSION,
            "action": self.action,
            "object": self.object,
            "grasp": self.grasp,
            "dof_names": list(self.dof_names),
            "angular": [bool(a) for a in self.angular],
            "regime": None if self.regime is None else [float(v) for v in self.regime],
            "source": self.source,
            "meta": dict(self.meta),
        }

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The array part: ``t``, ``x``, optional ``phase`` and ``feature:<name>``."""
        out: dict[str, NDArray[Any]] = {"t": self.t, "x": self.x}
        if self.phase is not None:
            out["phase"] = self.phase
        for k, v in self.features.items():
            out[f"feature:{k}"] = v
        return out

    @classmethod
    def from_parts(cls, labels: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]) -> Demonstration:
        """Rebuild from :meth:`labels_json` and :meth:`arrays` output."""
        version = int(labels.get("schema_version", -1))
        if version > DEMONSTRATION_SCHEMA_VERSION:
            raise ValidationError(
                f"demonstration schema version {version} is newer than this cogskills "
                f"understands ({DEMONSTRATION_SCHEMA_VERSION}); upgrade cogskills"
            )
        feats = {k.split(":", 1)[1]: v for k, v in arrays.items() if k.startswith("feature:")}
        return cls(
            arrays["t"],
            arrays["x"],
            action=labels["action"],
            object=labels["object"],
            grasp=labels["grasp"],
            dof_names=labels.get("dof_names"),
            angular=labels.get("angular"),
            phase=arrays.get("phase"),
            regime=labels.get("regime"),
            features=feats,
            source=labels.get("source", ""),
            meta=labels.get("meta"),
        )

    def content_hash(self) -> str:
        """SHA-256 over labels and arrays: equal content gives an equal hash.

        ``source`` and ``meta`` are left out, so the same data registered from
        two paths is recognised as the same demonstration.
        """
        h = hashlib.sha256()
        lab = self.labels_json()
        lab.pop("source")
        lab.pop("meta")
        h.update(json.dumps(lab, sort_keys=True).encode())
        for key, arr in sorted(self.arrays().items()):
            h.update(key.encode())
            a = np.ascontiguousarray(arr)
            h.update(str(a.dtype.str if a.dtype.kind != "U" else "U").encode())
            h.update(str(a.shape).encode())
            if a.dtype.kind == "U":
                h.update("\x1f".join(a.tolist()).encode())
            else:
                h.update(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes())
        return h.hexdigest()

    def __eq__(self, other: builtins.object) -> bool:
        if not isinstance(other, Demonstration):
            return NotImplemented
        return self.content_hash() == other.content_hash()

    def __hash__(self) -> int:
        return hash(self.content_hash())

    def __repr__(self) -> str:
        return (
            f"Demonstration(n={self.n_samples}, D={self.n_dofs}, action={self.action!r}, "
            f"object={self.object!r}, grasp={self.grasp!r}, duration={self.duration:.3g} s)"
        )


def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def stack_states(demos: Iterable[Demonstration]) -> list[NDArray[np.float64]]:
    """The ``x`` arrays of ``demos``, checking they share DoF names."""
    demos = list(demos)
    if not demos:
        raise ValidationError("no demonstrations given; pass at least one")
    names = demos[0].dof_names
    for i, d in enumerate(demos[1:], 1):
        if d.dof_names != names:
            raise ValidationError(
                f"demonstrations[{i}] has DoFs {d.dof_names}, demonstrations[0] has {names}; "
                f"every demonstration of one skill needs the same DoFs"
            )
    return [d.x for d in demos]
