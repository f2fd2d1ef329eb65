"""The in-memory B-tree index over the leaf keys ``(action, object, grasp, phase)``.

Santos et al. (2013, §IV-A) index the memory by ``f(a, o, g, p)`` in a
B-tree whose leaves hold the generalised parameters; an empty cell falls
back to the closest leaves sharing at least 3 of the 4 states.  Here the
B-tree is a :class:`sortedcontainers.SortedDict` keyed by the 4-tuple (so a
prefix such as ``("pick-up",)`` is one contiguous range) plus three sorted
"rotations" of the same keys, each with one state moved last, so that the
leaves differing from a query in exactly one given state are also one
contiguous range.  A fallback is therefore four range scans, never a scan of
the whole memory.

Fallback ranking rule
---------------------
Among the leaves that differ from the query in exactly one state (and hold a
skill of the requested kind), the first by

1. the state that differs, cheapest substitution first:
   ``object`` < ``grasp`` < ``phase`` < ``action``
   (the same motion on another object is the closest stand-in; another
   action is the most remote one);
2. the distance between the two values in that field's vocabulary order
   (:mod:`cogskills.labels`; for phases the temporal order, so the adjacent
   phase wins); values outside the vocabulary count as farthest;
3. the key order (alphabetical), so the answer is deterministic.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from sortedcontainers import SortedDict, SortedList

from ..labels import ACTIONS, GRASPS, OBJECTS, PHASES

__all__ = ["FIELDS", "FALLBACK_ORDER", "SkillIndex", "Key", "fallback_rank"]

Key = tuple[str, str, str, str]
FIELDS = ("action", "object", "grasp", "phase")
#: positions of the key in order of preference as the differing state
FALLBACK_ORDER = (1, 2, 3, 0)
_COST = {pos: rank for rank, pos in enumerate(FALLBACK_ORDER)}
_VOCABS = (ACTIONS, OBJECTS, GRASPS, PHASES)
_FAR = 10**6


def _rot(key: Key, pos: int) -> tuple[str, ...]:
    return key[:pos] + key[pos + 1 :] + (key[pos],)


def _unrot(rkey: tuple[str, ...], pos: int) -> Key:
    rest = rkey[:-1]
    return rest[:pos] + (rkey[-1],) + rest[pos:]  # type: ignore[return-value]


_POSITIONS: dict[int, tuple[int, dict[str, int]]] = {}


def _positions(pos: int) -> dict[str, int]:
    """Value → index in the vocabulary of field ``pos`` (cached; vocabularies only grow)."""
    vocab = _VOCABS[pos]
    cached = _POSITIONS.get(pos)
    if cached is None or cached[0] != len(vocab):
        cached = (len(vocab), {v: i for i, v in enumerate(vocab.values)})
        _POSITIONS[pos] = cached
    return cached[1]


def _position(pos: int, value: str) -> int | None:
    """Index of ``value`` in the vocabulary of field ``pos``, or None."""
    return _positions(pos).get(value)


def _vocab_distance(pos: int, a: str, b: str) -> int:
    ia, ib = _position(pos, a), _position(pos, b)
    if ia is None or ib is None:
        return _FAR
    return abs(ia - ib)


def fallback_rank(query: Key, cand: Key) -> tuple[int, int, Key]:
    """Sort key of a candidate leaf differing from ``query`` in one state (see module doc)."""
    pos = next(i for i in range(4) if query[i] != cand[i])
    return (_COST[pos], _vocab_distance(pos, query[pos], cand[pos]), cand)


class SkillIndex:
    """Leaf key → {kind: newest skill id}, with prefix and one-state-off range scans."""

    def __init__(self) -> None:
        self._leaves: SortedDict = SortedDict()
        self._rot: tuple[SortedList, SortedList, SortedList] = (SortedList(), SortedList(), SortedList())
        self.max_id = 0

    def __len__(self) -> int:
        """Number of leaves (keys) holding at least one skill."""
        return len(self._leaves)

    def clear(self) -> None:
        """Forget everything."""
        self.__init__()  # type: ignore[misc]

    def load(self, rows: Iterable[tuple[int, str, str, str, str, str]]) -> None:
        """Replace the contents by ``(id, kind, action, object, grasp, phase)`` rows.

        Builds the trees in one sort each (much faster than adding one by one).
        """
        leaves: dict[Key, dict[str, int]] = {}
        top = 0
        for sid, kind, a, o, g, p in rows:
            kinds = leaves.setdefault((a, o, g, p), {})
            if kinds.get(kind, -1) < sid:
                kinds[kind] = sid
            top = max(top, sid)
        self._leaves = SortedDict(leaves)
        self._rot = (
            SortedList(_rot(k, 0) for k in leaves),
            SortedList(_rot(k, 1) for k in leaves),
            SortedList(_rot(k, 2) for k in leaves),
        )
        self.max_id = top

    def add(self, key: Key, kind: str, skill_id: int) -> None:
        """Record that ``skill_id`` (newer ids win) is a ``kind`` skill at ``key``."""
        key = tuple(key)  # type: ignore[assignment]
        kinds = self._leaves.get(key)
        if kinds is None:
            self._leaves[key] = {kind: skill_id}
            for pos in range(3):
                self._rot[pos].add(_rot(key, pos))
        elif kinds.get(kind, -1) < skill_id:
            kinds[kind] = skill_id
        self.max_id = max(self.max_id, skill_id)

    def get(self, key: Key, kind: str | None = None) -> int | None:
        """The id at ``key`` (of ``kind``, or the newest of any kind), or None."""
        kinds = self._leaves.get(tuple(key))
        if not kinds:
            return None
        if kind is None:
            return int(max(kinds.values()))
        sid = kinds.get(kind)
        return None if sid is None else int(sid)

    def kinds(self, key: Key) -> dict[str, int]:
        """``{kind: id}`` stored at ``key`` (a copy)."""
        return dict(self._leaves.get(tuple(key), {}))

    def items(self) -> Iterator[tuple[Key, dict[str, int]]]:
        """Every leaf in key order."""
        leaves: Iterator[tuple[Key, dict[str, int]]] = iter(self._leaves.items())
        return leaves

    def prefix(self, *parts: str) -> Iterator[Key]:
        """Keys starting with ``parts`` in key order (one range of the B-tree)."""
        n = len(parts)
        start = self._leaves.bisect_left(tuple(parts))
        for key in self._leaves.islice(start):
            if key[:n] != parts:
                return
            yield key

    def _range(self, sl: SortedList, prefix: tuple[str, ...]) -> Iterator[tuple[str, ...]]:
        n = len(prefix)
        for rkey in sl.islice(sl.bisect_left(prefix)):
            if rkey[:n] != prefix:
                return
            yield rkey

    def neighbours(self, key: Key, kind: str | None = None, positions: Iterable[int] = range(4)) -> Iterator[Key]:
        """Leaves differing from ``key`` in exactly one state (holding ``kind``)."""
        key = tuple(key)  # type: ignore[assignment]
        for pos in positions:
            if pos == 3:
                cands: Iterable[Key] = self.prefix(*key[:3])
            else:
                cands = (_unrot(r, pos) for r in self._range(self._rot[pos], _rot(key, pos)[:3]))
            for cand in cands:
                if cand[pos] == key[pos]:
                    continue
                if kind is None or kind in self._leaves[cand]:
                    yield cand

    def fallback(self, key: Key, kind: str | None = None) -> list[Key]:
        """The neighbours of ``key`` ranked by :func:`fallback_rank`, best first."""
        return sorted(self.neighbours(key, kind), key=lambda c: fallback_rank(key, c))

    def best_fallback(self, key: Key, kind: str | None = None) -> Key | None:
        """The first of :meth:`fallback` without ranking them all.

        The differing state is the rank's first criterion, so the states are
        scanned in preference order and the scan stops at the first that has
        any neighbour.
        """
        key = tuple(key)  # type: ignore[assignment]
        for pos in FALLBACK_ORDER:
            where = _positions(pos)
            mine = where.get(key[pos])
            best = None
            for cand in self.neighbours(key, kind, (pos,)):
                theirs = where.get(cand[pos])
                dist = _FAR if mine is None or theirs is None else abs(mine - theirs)
                r = (dist, cand)
                if best is None or r < best:
                    best = r
            if best is not None:
                return best[1]
        return None

    def nearest(self, key: Key, kind: str | None = None, k: int = 5) -> list[tuple[int, Key]]:
        """The ``k`` leaves sharing most states with ``key``: ``(shared, key)``, best first.

        A full scan; used only to explain a miss.
        """
        scored = []
        for cand, kinds in self._leaves.items():
            if kind is not None and kind not in kinds:
                continue
            shared = sum(a == b for a, b in zip(key, cand))
            scored.append((-shared, cand))
        scored.sort()
        return [(-s, c) for s, c in scored[:k]]

    def as_dict(self) -> dict[tuple[Key, str], int]:
        """``{(key, kind): id}`` of every entry."""
        return {(k, kind): i for k, kinds in self._leaves.items() for kind, i in kinds.items()}

    def check(self) -> list[str]:
        """Internal consistency of the rotations with the main tree."""
        problems = []
        keys = list(self._leaves.keys())
        for pos in range(3):
            if sorted(_unrot(r, pos) for r in self._rot[pos]) != keys:
                problems.append(f"rotation {FIELDS[pos]} of the index disagrees with its keys")
        for k, kinds in self._leaves.items():
            if not kinds:
                problems.append(f"leaf {k} holds no skill")
        return problems
