"""Memory probes of the executor and the trainers' manifest (the atomic view of a training run).

A training run stores many models one by one; the manifest, stored last
under :data:`MANIFEST_NAME`, lists the id of every model of that run.  A
:class:`MemoryProbe` answers a leaf query with the memory's own lookup
(exact leaf or the 3-of-4 fallback, Santos §IV-A) and then pins the answer
to the manifest's model for that leaf and kind, so an executor never mixes
models of two training runs, even while a re-training is storing.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .._serial import RETIRED_KINDS, ModelData, check_schema, model_from_data, register_model
from ..data import Context
from ..memory import QueryResult, SkillMemory
from ..validation import ValidationError

__all__ = ["MANIFEST_NAME", "MemoryProbe", "RETIRED_KINDS", "TrainingManifest", "answer_json"]

MANIFEST_NAME = "trainers:manifest"
_SCHEMA = 1
#: model kinds once stored and no longer read, with what replaces them


@register_model("training-manifest")
class TrainingManifest:
    """Ids of the models of one training run.

    Parameters
    ----------
    generation : int
        Increases with every training run on the same memory.
    leaves : list of dict
        ``{"key": [a, o, g, p], "kind": str, "id": int, "metrics": {...}}``.
    named : dict of str to int
        Named models (interpretation networks) and their ids.
    info : dict
        Anything JSON-able (settings, counts).
    """

    def __init__(
        self,
        generation: int,
        leaves: list[dict[str, Any]],
        named: Mapping[str, int],
        info: Mapping[str, Any] | None = None,
    ) -> None:
        self.generation = int(generation)
        self.leaves = [dict(x) for x in leaves]
        self.named = {str(k): int(v) for k, v in named.items()}
        self.info = dict(info or {})
        self._by_key = {(tuple(x["key"]), x["kind"]): int(x["id"]) for x in self.leaves}

    def skill_id(self, key: Context, kind: str) -> int | None:
        """The run's model id at ``key`` of ``kind``, or None."""
        return self._by_key.get((tuple(key), kind))

    def to_data(self) -> ModelData:
        """As plain data."""
        return ModelData(
            "training-manifest",
            _SCHEMA,
            {
                "generation": self.generation,
                "leaves": self.leaves,
                "named": self.named,
                "info": self.info,
            },
        )

    @classmethod
    def from_data(cls, data: ModelData) -> TrainingManifest:
        """Inverse of :meth:`to_data`."""
        check_schema(data, "training-manifest", _SCHEMA)
        p = data.params
        return cls(p["generation"], p["leaves"], p["named"], p.get("info"))


def answer_json(ans: QueryResult) -> dict[str, Any]:
    """One memory answer as the executor logs it (JSON-able, without the model and its metrics)."""
    return {
        "requested": list(ans.requested),
        "key": list(ans.key),
        "kind": ans.kind,
        "skill_id": ans.skill_id,
        "fallback": ans.fallback,
        "differs": list(ans.differs),
    }


class MemoryProbe:
    """Leaf queries against a :class:`~cogskills.memory.SkillMemory`, pinned to the manifest.

    Parameters
    ----------
    memory : SkillMemory
    use_manifest : bool
        Pin answers to the newest training run (default True).

    Notes
    -----
    Every read goes through the memory's facade (:meth:`~cogskills.memory.SkillMemory.lookup`,
    :meth:`~cogskills.memory.SkillMemory.record`,
    :meth:`~cogskills.memory.SkillMemory.load_named`), so a database fault reaches the
    executor as the facade's :class:`~cogskills.ValidationError` subclasses.  An answer
    is a :class:`~cogskills.memory.QueryResult`, as :meth:`SkillMemory.query
    <cogskills.memory.SkillMemory.query>` gives, its ``key`` the leaf the index found
    and its model the manifest's for that leaf.
    """

    def __init__(self, memory: SkillMemory, use_manifest: bool = True) -> None:
        self.memory = memory
        self.manifest: TrainingManifest | None = None
        if use_manifest:
            try:
                self.manifest = memory.load_named(MANIFEST_NAME)
            except LookupError:
                self.manifest = None
        self._cache: dict[tuple[Context, str], QueryResult] = {}
        self._chains: dict[tuple[str, str, str, tuple[tuple[str, str | None], ...]], bool] = {}

    def _load(self, sid: int) -> tuple[Any, dict[str, Any] | None, tuple[int, ...]]:
        from .. import interpretation, skills  # noqa: F401 - register the model kinds

        rec = self.memory.record(sid)
        if rec.kind in RETIRED_KINDS:
            raise ValidationError(
                f"skill {sid} is of kind {rec.kind!r}, which this cogskills no longer reads: {RETIRED_KINDS[rec.kind]}"
            )
        model = model_from_data(ModelData(rec.kind, rec.schema_version, rec.params, rec.arrays))
        return model, rec.metrics, tuple(rec.fitted_from)

    def query(self, context: Context, kind: str) -> QueryResult:
        """The model for ``context`` of ``kind`` (fallback when the cell is empty).

        Raises :class:`cogskills.memory.SkillNotFound` when nothing is within reach.
        """
        ctx = Context(*context)
        hit = self._cache.get((ctx, kind))
        if hit is not None:
            return hit
        sid, key, differs = self.memory.lookup(ctx, kind)
        key = Context(*key)
        if self.manifest is not None:
            pinned = self.manifest.skill_id(key, kind)
            if pinned is not None:
                sid = pinned
        model, metrics, fitted_from = self._load(sid)
        ans = QueryResult(model, key, ctx, kind, int(sid), bool(differs), tuple(differs), metrics, fitted_from)
        self._cache[(ctx, kind)] = ans
        return ans

    def answers_chain(self, action: str, obj: str, grasp: str, kinds: Mapping[str, str | None]) -> bool:
        """Whether the memory answers every phase of ``kinds`` (phase to model kind, None: no
        model) for ``(action, obj, grasp)`` with a skill of that action and grasp (its exact
        leaf, or its fallback to another object); the lookups once per question.  A fallback
        to another action's or grasp's skill does not count: it would make a different movement."""
        key = (action, obj, grasp, tuple(kinds.items()))
        if key not in self._chains:
            self._chains[key] = self._answers_chain(action, obj, grasp, kinds)
        return self._chains[key]

    def _answers_chain(self, action: str, obj: str, grasp: str, kinds: Mapping[str, str | None]) -> bool:
        for phase, kind in kinds.items():
            if kind is None:
                continue
            try:
                ans = self.query(Context(action, obj, grasp, phase), kind)
            except LookupError:
                return False
            if ans.key.action != action or ans.key.grasp != grasp:
                return False
        return True

    def named(self, name: str) -> Any:
        """A named model, pinned to the manifest when it lists it."""
        if self.manifest is not None and name in self.manifest.named:
            return self._load(self.manifest.named[name])[0]
        return self.memory.load_named(name)

    def network_for(self, action: str) -> Any | None:
        """The interpretation network trained on demonstrations of ``action``, if any."""
        if self.manifest is None:
            return None
        for name in self.manifest.named:
            if name.startswith("network:") and action in name[len("network:") :].split("+"):
                return self.named(name)
        return None
