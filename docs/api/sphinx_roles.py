"""Griffe extension for the API site: Sphinx markup in the docstrings, rendered as Markdown.

The docstrings are numpydoc, which writes cross-references as Sphinx roles
(``:class:`~cogskills.execution.RunLog```, ``:func:`train```) and formulas as
``:math:`` roles and ``.. math::`` directives; mkdocstrings renders Markdown.
Once a package is loaded, this extension rewrites every docstring in it:

* a role naming one of this project's objects becomes an autorefs
  cross-reference to the object's *public* path, the one the site documents
  (``[`RunLog`][cogskills.execution.RunLog]``; ``~`` keeps the last
  component as the text).  A bare name is resolved in the docstring's scope
  as Python would (the object, its parents, the module's imports), a
  leading ``.`` is relative to the docstring's module, and a path through a
  private module is mapped to the public package that exports the object.
  What still points nowhere (a private object no package exports, a name
  that moved) is left as it is, so ``mkdocs build --strict`` fails on it;
* a role naming another library's object (numpy, scikit-learn, pgmpy, a
  builtin) becomes inline code: the site has no copy of their inventories
  offline;
* ``:math:`...``` becomes inline maths, ``\\(...\\)``, and a ``.. math::``
  directive a display block, ``\\[...\\]``: ``pymdownx.arithmatex`` (generic
  mode) marks both up and MathJax, shipped in the site, typesets them.

It is loaded by ``mkdocs.yml`` (``extensions: [docs/api/sphinx_roles.py]``)
and is not part of the cogskills package.
"""

from __future__ import annotations

import builtins
import re
import textwrap
from collections.abc import Iterator
from typing import Any

from griffe import Alias, Extension, Module, Object

__all__ = ["PROJECT_PACKAGES", "SphinxRoles", "public_paths", "rewrite"]

#: top-level packages whose objects the site documents
PROJECT_PACKAGES = ("cogskills", "memory_db", "scenarios", "trainers")

_ROLE = re.compile(r":(?:py:)?(?P<role>class|func|meth|attr|data|mod|exc|obj|const|math):`(?P<text>[^`]+)`")
_TITLED = re.compile(r"(?P<title>.*?)\s*<(?P<target>[^<>]+)>\s*$")
_MATH = re.compile(r"^(?P<indent>[ \t]*)\.\. math::[ \t]*(?P<inline>.*)$")


def _private(path: str) -> bool:
    return any(part.startswith("_") and not part.startswith("__") for part in path.split("."))


def _walk(obj: Object | Alias) -> Iterator[Object]:
    """Every object defined in ``obj`` (aliases are not followed)."""
    if obj.is_alias:
        return
    assert isinstance(obj, Object)
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _walk(member)


def public_paths(modules: dict[str, Any]) -> dict[str, str]:
    """Canonical path to public path of every object a public module exports.

    Parameters
    ----------
    modules : dict
        Griffe's loaded top-level modules by name.

    Returns
    -------
    dict of str to str
        ``cogskills.execution._log.RunLog`` → ``cogskills.execution.RunLog``,
        ``cogskills.labels.REGIMES`` → ``cogskills.REGIMES`` (the shortest
        public path when several packages export one object).
    """
    out: dict[str, str] = {}
    for name in PROJECT_PACKAGES:
        top = modules.get(name)
        if top is None:
            continue
        for mod in _walk(top):
            if not isinstance(mod, Module) or _private(mod.path):
                continue
            for export in mod.exports or ():
                member = mod.members.get(str(export))
                if member is None:
                    continue
                canonical = member.target_path if member.is_alias else member.path
                public = f"{mod.path}.{export}"
                if canonical not in out or len(public) < len(out[canonical]):
                    out[canonical] = public
    return out


def _to_public(path: str, mapping: dict[str, str]) -> str:
    parts = path.split(".")
    for k in range(len(parts), 0, -1):
        head = ".".join(parts[:k])
        if head in mapping:
            return ".".join([mapping[head], *parts[k:]])
    return path


def _resolve(obj: Object, target: str, role: str) -> str | None:
    """The full path ``target`` names from ``obj``'s docstring; None when it is not ours."""
    if target.startswith("."):
        depth = len(target) - len(target.lstrip("."))
        base = obj if obj.is_module else obj.module
        for _ in range(depth - 1):
            base = base.parent or base
        return f"{base.path}.{target.lstrip('.')}" if target.lstrip(".") else base.path
    first, _, rest = target.partition(".")
    if first in PROJECT_PACKAGES:
        return target
    try:
        resolved = obj.resolve(first)
    except Exception:  # griffe's NameResolutionError: not in scope
        resolved = None
    if resolved is None:
        if "." in target or (role == "mod") or hasattr(builtins, first):
            return None  # another library's object, or a builtin
        return target  # ours but unknown: left for the strict build to report
    if resolved.split(".")[0] not in PROJECT_PACKAGES:
        return None
    return f"{resolved}.{rest}" if rest else resolved


def rewrite(text: str, obj: Object | None = None, mapping: dict[str, str] | None = None) -> str:
    """Return ``text`` with its Sphinx roles and math directives as Markdown.

    Parameters
    ----------
    text : str
        A docstring.
    obj : griffe.Object, optional
        The object it documents, the scope bare names are resolved in;
        without it only full paths of this project become links.
    mapping : dict of str to str, optional
        Canonical to public paths (:func:`public_paths`).
    """
    mapping = mapping or {}

    def role(m: re.Match[str]) -> str:
        kind, body = m.group("role"), m.group("text").strip()
        if kind == "math":
            return f"\\({body}\\)"
        titled = _TITLED.fullmatch(body)
        if titled:
            title, target = titled.group("title"), titled.group("target").strip().lstrip("~!")
        else:
            target = body.lstrip("~!")
            title = target.rsplit(".", 1)[-1] if body.startswith("~") else target
        if obj is not None:
            full = _resolve(obj, target, kind)
        else:
            full = target if target.split(".")[0] in PROJECT_PACKAGES else None
        if full is None:
            return f"`{title}`"
        return f"[`{title}`][{_to_public(full, mapping)}]"

    return _ROLE.sub(role, _math_blocks(text))


def _math_blocks(text: str) -> str:
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _MATH.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        indent = m.group("indent")
        body = [m.group("inline")] if m.group("inline").strip() else []
        i += 1
        while i < len(lines) and (not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > len(indent)):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            body.pop()
        formula = textwrap.dedent("\n".join(body)).strip("\n")
        if out and out[-1].strip():
            out.append("")
        # a blank line would end the block: LaTeX needs none inside a formula
        rows = [f"{indent}{ln}" for ln in formula.split("\n") if ln.strip()]
        out += [f"{indent}\\[", *rows, f"{indent}\\]", ""]
    return "\n".join(out)


class SphinxRoles(Extension):
    """Rewrite every docstring of a project package once the package is loaded."""

    def on_package(self, *, pkg: Module, loader: Any, **kwargs: Any) -> None:
        if pkg.name not in PROJECT_PACKAGES:
            return
        mapping = public_paths(loader.modules_collection.members)
        for obj in _walk(pkg):
            if obj.docstring is not None:
                obj.docstring.value = rewrite(obj.docstring.value, obj, mapping)
