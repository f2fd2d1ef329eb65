"""Searches of the skill index: the exact leaf, its fallback, and label ranges.

Santos et al. (2013, §IV-A): a context whose leaf holds no skill falls back
to the leaves sharing at least 3 of its 4 states, ranked by
:func:`~cogskills.memory.fallback_rank`; a miss names the nearest stored
keys.
"""

from __future__ import annotations

from ..data import Context
from ._convert import VOCABS
from ._index import FIELDS, Key, SkillIndex
from ._results import SkillEntry, SkillNotFound

__all__ = ["find", "select"]


def find(index: SkillIndex, ctx: Context, kind: str | None = None) -> tuple[int, Key, tuple[str, ...]]:
    """``(skill_id, key found, differing fields)`` for the validated context ``ctx``.

    Raises :class:`SkillNotFound` when neither the leaf nor a neighbour
    sharing 3 of its 4 states holds a skill (of ``kind``).
    """
    key: Key = tuple(ctx)  # type: ignore[assignment]
    sid = index.get(key, kind)
    if sid is not None:
        return sid, key, ()
    best = index.best_fallback(key, kind)
    if best is not None:
        sid = index.get(best, kind)
        differs = tuple(f for f, a, b in zip(FIELDS, key, best) if a != b)
        return sid, best, differs  # type: ignore[return-value]
    nearest = tuple(Context(*k) for _, k in index.nearest(key, kind))
    what = f"{kind!r} skill" if kind else "skill"
    near = (
        "; nearest stored keys: " + ", ".join(f"{k} ({sum(a == b for a, b in zip(key, k))}/4 shared)" for k in nearest)
        if nearest
        else "; the memory holds no such skill yet"
    )
    raise SkillNotFound(f"no {what} at {ctx} nor at any leaf sharing 3 of its 4 states{near}", ctx, nearest)


def select(
    index: SkillIndex, parts: tuple[str | None, str | None, str | None, str | None], kind: str | None = None
) -> list[SkillEntry]:
    """Index entries matching the labels ``parts`` (None for any), in key order.

    The leading labels given select one contiguous range of the B-tree;
    labels after a gap filter that range.
    """
    for vocab, value in zip(VOCABS, parts):
        if value is not None:
            vocab.check(value)
    n = 0
    while n < 4 and parts[n] is not None:
        n += 1
    out = []
    for key in index.prefix(*parts[:n]):  # type: ignore[arg-type]
        if any(p is not None and p != k for p, k in zip(parts[n:], key[n:])):
            continue
        for knd, sid in sorted(index.kinds(key).items()):
            if kind is None or knd == kind:
                out.append(SkillEntry(Context(*key), knd, sid))
    return out
