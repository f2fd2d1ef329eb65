"""Where a set of results came from: the code, the date, the seeds and the versions.

:func:`provenance` is what a results page and its JSON carry so a reader can
tell two runs apart and rebuild one: the git commit when the package runs from
a checkout (and whether the checkout had uncommitted changes), otherwise the
installed version; the date; the seeds the caller used; and the versions of
the package and of its runtime dependencies, read from the installed
distributions' metadata (:mod:`importlib.metadata`).
"""

from __future__ import annotations

import platform
import subprocess
from collections.abc import Mapping
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["DISTRIBUTION", "dependency_versions", "provenance", "source_revision"]

#: the distribution whose code and dependencies :func:`provenance` describes
DISTRIBUTION = "cogskills"

#: the runtime dependencies reported when the distribution's metadata cannot be read
_FALLBACK_DEPENDENCIES = ("numpy", "scipy", "scikit-learn", "pgmpy", "sqlalchemy", "pybullet", "matplotlib", "jinja2")


def _git(root: Path, *args: str) -> str | None:
    try:
        proc = subprocess.run(
            ["git", "-C", str(root), *args],
            capture_output=True,
            text=True,
            timeout=10,
            stdin=subprocess.DEVNULL,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.strip() if proc.returncode == 0 else None


def source_revision(package_dir: str | Path | None = None) -> dict[str, Any] | None:
    """The git commit of the checkout the package runs from, or ``None`` for an installed copy.

    Parameters
    ----------
    package_dir : path, optional
        The package's directory (default: the ``cogskills`` package this
        function belongs to).  It counts as a checkout only when git tracks
        it in the work tree right above it (a wheel unpacked inside some
        other repository is not that repository's code).

    Returns
    -------
    dict or None
        ``{"commit": sha, "dirty": bool}``; ``dirty`` is true when tracked
        files differ from the commit.  ``None`` without git or a checkout.
    """
    pkg = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parents[1]
    root = pkg.parent
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != root.resolve():
        return None
    if not _git(root, "ls-files", "--", pkg.name):
        return None
    commit = _git(root, "rev-parse", "HEAD")
    if not commit:
        return None
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status)}


def dependency_versions(distribution: str = DISTRIBUTION) -> dict[str, str]:
    """Installed versions of ``distribution`` and of its runtime (not optional) dependencies.

    Returns
    -------
    dict of str to str
        Distribution name to version, ``distribution`` first; a dependency
        that is not installed is ``"not installed"``.  Without the
        distribution's metadata (running from a source tree that was never
        installed) the main dependencies are listed by name.
    """
    from packaging.requirements import Requirement

    try:
        own = metadata.version(distribution)
        requires = metadata.requires(distribution) or []
        names = []
        for text in requires:
            req = Requirement(text)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                names.append(req.name)
    except metadata.PackageNotFoundError:
        from .. import __version__

        own, names = __version__, list(_FALLBACK_DEPENDENCIES)
    out = {distribution: own}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def provenance(seeds: Mapping[str, Any] | None = None, *, now: datetime | None = None) -> dict[str, Any]:
    """The origin of a set of results, JSON-able.

    Parameters
    ----------
    seeds : mapping, optional
        The seeds (or seed blocks) the results were made with, as the caller
        names them, e.g. ``{"base": 0, "campaign_worlds": [0, 1, 2]}``.
    now : datetime, optional
        The date to record (default: now, UTC).

    Returns
    -------
    dict
        ``version`` (the package's), ``commit`` and ``dirty`` (``None`` when
        not run from a checkout), ``source`` (``"checkout"`` or
        ``"installed"``), ``date`` (ISO 8601, UTC), ``python``, ``platform``,
        ``seeds`` and ``versions`` (:func:`dependency_versions`).
    """
    from .. import __version__

    rev = source_revision()
    when = (now or datetime.now(timezone.utc)).astimezone(timezone.utc)
    return {
        "version": __version__,
        "source": "checkout" if rev else "installed",
        "commit": rev["commit"] if rev else None,
        "dirty": rev["dirty"] if rev else None,
        "date": when.isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(terse=True),
        "seeds": dict(seeds or {}),
        "versions": dependency_versions(),
    }
