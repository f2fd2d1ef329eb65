"""Writing files and folders so that nothing outside the output is touched.

Every file the project writes goes through this module, under one rule:

1. **Never through a symbolic link.** A destination whose last component
   is a symbolic link is refused, replacing allowed or not; the temporary
   files are created with ``O_CREAT | O_EXCL | O_NOFOLLOW``.
2. **An existing destination is replaced only when allowed**: the caller
   passes ``overwrite=True`` (the command line's ``--force``) *and*, when
   it gives one, ``is_ours(path)`` says the destination is what the writer
   itself writes (a PNG, a run log, an MCAP file, a rosbag2 bag...).
3. **A file is written beside its destination and renamed into place**: a
   temporary file in the destination folder is written, flushed and
   ``fsync``-ed, then renamed over the destination (``os.replace``) or,
   when replacing is not allowed, hard-linked to it, which fails if a
   concurrent writer got there first; the folder is ``fsync``-ed after.
4. **A folder is built in a temporary sibling and renamed into place**
   (:func:`staged_dir`).  Into a folder that exists already (``merge``),
   every entry is checked against rules 1 and 2 before the first one is
   moved in.
5. **A failure leaves nothing**: the temporaries, and the parent folders
   the writer created, are removed.

Refusals raise :class:`~cogskills.validation.ValidationError` with one
line naming the path and the fix; the command line turns it into exit
code 2.  :func:`check_destination` runs the same checks up front, so a
command refuses a destination before its work starts.  The checks and the
predicates (``is_ours``) live in :mod:`cogskills._destination` and are
importable from here.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, Literal

from ._destination import (
    IsOurs,
    check_destination,
    is_json_file,
    is_jsonl_header,
    is_npz_file,
    is_png_file,
    is_text_file,
    looks_like_output,
)
from ._destination import label_of as _label
from ._destination import lexists as _lexists
from ._destination import name_of as _name
from .validation import ValidationError

__all__ = [
    "atomic_file",
    "atomic_path",
    "check_destination",
    "is_json_file",
    "is_jsonl_header",
    "is_npz_file",
    "is_png_file",
    "is_text_file",
    "looks_like_output",
    "save_figure",
    "staged_dir",
    "write_bytes",
    "write_text",
]

_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


# --------------------------------------------------------------------------- helpers
def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns those created, deepest last."""
    missing: list[Path] = []
    f = folder
    while not _lexists(f) and f != f.parent:
        missing.append(f)
        f = f.parent
    created: list[Path] = []
    try:
        for d in reversed(missing):
            os.mkdir(d)
            created.append(d)
    except OSError:
        _remove_parents(created)
        raise
    return created


def _remove_parents(created: list[Path]) -> None:
    for d in reversed(created):
        with contextlib.suppress(OSError):
            os.rmdir(d)


def _umask() -> int:
    """The process's umask, read without changing it (Linux ``/proc``; else the usual 022)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _oserror(name: str, exc: OSError) -> ValidationError:
    why = exc.strerror or str(exc)
    return ValidationError(f"{name}: writing failed ({why}); choose a writable path with free space")


def _publish_file(tmp: Path, dest: Path, overwrite: bool, is_ours: IsOurs | None, name: str, what: str = "") -> None:
    """Move the complete temporary file ``tmp`` to ``dest`` under the rule."""
    if dest.is_symlink():
        raise ValidationError(f"{name} is a symbolic link; not writing through it: remove it or choose another path")
    if _lexists(dest):
        if dest.is_dir():
            raise ValidationError(f"{name} is a directory; give a file path")
        if not overwrite:
            raise ValidationError(f"{name} exists; remove it, choose another path or pass --force to replace it")
        if is_ours is not None and not is_ours(dest):
            label = _label(dest, is_ours, what)
            raise ValidationError(
                f"{name} exists and is not {label}; not replacing it: remove it yourself or choose another path"
            )
        os.replace(tmp, dest)
        return
    try:
        os.link(tmp, dest)  # fails with EEXIST when a concurrent writer got there first
    except FileExistsError:
        raise ValidationError(
            f"{name} appeared while it was being written; pass --force to replace it, or choose another path"
        ) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK, errno.ENOSYS):
            raise
        if _lexists(dest):  # a file system without hard links: check, then rename
            raise ValidationError(
                f"{name} appeared while it was being written; pass --force to replace it, or choose another path"
            ) from None
        os.replace(tmp, dest)
        return
    os.unlink(tmp)


# --------------------------------------------------------------------------- files
@contextlib.contextmanager
def _staging(dest: Path, folder: Path, name: str) -> Iterator[Path]:
    """A private temporary folder beside ``dest`` in ``folder`` (made, with its missing parents).

    On success the folder goes; on any failure it goes too, and so do the parents
    that were made for it.
    """
    try:
        created = _make_parents(folder)
    except OSError as exc:
        raise _oserror(name, exc) from None
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".partial", dir=folder))
    except OSError as exc:
        _remove_parents(created)
        raise _oserror(name, exc) from None
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_parents(created)
        raise
    shutil.rmtree(staging, ignore_errors=True)


# long only by its docstring (the rule, parameter by parameter)
@contextlib.contextmanager
def atomic_file(
    path: str | os.PathLike[str],
    mode: Literal["wb", "w"] = "wb",
    *,
    overwrite: bool = False,
    is_ours: IsOurs | None = None,
    flag: str | None = None,
    what: str = "",
    encoding: str = "utf-8",
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; rename it to ``path`` when the block ends.

    Parameters
    ----------
    path : str or path-like
        The file to write; missing parent folders are created (and removed
        again on failure).
    mode : {"wb", "w"}
        Binary or text (``encoding``).
    overwrite, is_ours, flag, what
        As in :func:`check_destination`.
    encoding : str
        The text encoding of mode ``"w"``.

    Yields
    ------
    file object
        Write the whole content to it.  When the block raises, the
        temporary file is removed and ``path`` is left as it was.

    Raises
    ------
    ValidationError
        When the destination is refused (a symbolic link, or an existing
        file that may not be replaced) or cannot be written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_file(d / "a.txt", "w") as fh:
    ...     _ = fh.write("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    dest = Path(path)
    name = _name(dest, flag)
    check_destination(dest, overwrite=overwrite, is_ours=is_ours, flag=flag, what=what)
    try:
        created = _make_parents(dest.parent if str(dest.parent) else Path("."))
    except OSError as exc:
        raise _oserror(name, exc) from None
    folder = dest.parent if str(dest.parent) else Path(".")
    tmp: Path | None = None
    try:
        try:
            fd, raw = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".partial", dir=folder)
        except OSError as exc:
            raise _oserror(name, exc) from None
        tmp = Path(raw)
        try:  # mkstemp makes it private; give it the mode a plain open() would (or the replaced file's)
            os.fchmod(fd, os.stat(dest).st_mode & 0o7777 if dest.is_file() else 0o666 & ~_umask())
        except OSError:
            pass
        fh: IO[Any] = os.fdopen(fd, "w", encoding=encoding) if mode == "w" else os.fdopen(fd, "wb")
        with fh:
            yield fh
            try:
                fh.flush()
                os.fsync(fh.fileno())
            except OSError as exc:
                raise _oserror(name, exc) from None
        try:
            _publish_file(tmp, dest, overwrite, is_ours, name, what)
        except OSError as exc:
            raise _oserror(name, exc) from None
        tmp = None
        _fsync_dir(folder)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        _remove_parents(created)
        raise


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    is_ours: IsOurs | None = None,
    flag: str | None = None,
    what: str = "",
) -> Iterator[Path]:
    """A temporary file name beside ``path``, for writers that open the file themselves.

    The name lies in a private temporary folder inside the destination
    folder (so nothing can be planted there); when the block ends the file
    is flushed to disk and moved to ``path`` under the rule of
    :func:`atomic_file`.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    overwrite, is_ours, flag, what
        As in :func:`check_destination`.

    Yields
    ------
    Path
        Where to write the file (it does not exist yet).

    Raises
    ------
    ValidationError
        When the destination is refused, the block wrote no file, or the
        file cannot be moved into place.
    """
    dest = Path(path)
    name = _name(dest, flag)
    check_destination(dest, overwrite=overwrite, is_ours=is_ours, flag=flag, what=what)
    folder = dest.parent if str(dest.parent) else Path(".")
    with _staging(dest, folder, name) as staging:
        work = staging / dest.name
        yield work
        if work.is_symlink() or not work.is_file():
            raise ValidationError(f"{name}: the writer left no file to move into place")
        try:
            fd = os.open(work, os.O_RDONLY | _O_NOFOLLOW)
            try:
                os.fsync(fd)
                os.fchmod(fd, os.stat(dest).st_mode & 0o7777 if dest.is_file() else 0o666 & ~_umask())
            finally:
                os.close(fd)
            _publish_file(work, dest, overwrite, is_ours, name, what)
        except OSError as exc:
            raise _oserror(name, exc) from None
        _fsync_dir(folder)


def write_bytes(path: str | os.PathLike[str], data: bytes, **kw: Any) -> Path:
    """Write ``data`` to ``path`` by :func:`atomic_file` (same keywords); returns the path."""
    with atomic_file(path, "wb", **kw) as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str, **kw: Any) -> Path:
    """Write ``text`` (UTF-8) to ``path`` by :func:`atomic_file` (same keywords); returns the path."""
    with atomic_file(path, "w", **kw) as fh:
        fh.write(text)
    return Path(path)


def save_figure(
    fig: Any, path: str | os.PathLike[str], *, overwrite: bool = True, flag: str | None = None, **savefig: Any
) -> Path:
    """``fig.savefig`` by :func:`atomic_path`; returns the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (its format follows the path's suffix, as in ``savefig``).
    path : str or path-like
        The image to write.
    overwrite : bool
        Replace an existing image (only a PNG is replaced when the path
        ends in ``.png``); a symbolic link is never written through.
    flag : str, optional
        As in :func:`check_destination`.
    **savefig
        Passed to ``fig.savefig`` (``dpi``...).
    """
    dest = Path(path)
    png = dest.suffix.lower() == ".png"
    with atomic_path(
        dest, overwrite=overwrite, is_ours=is_png_file if png else None, flag=flag, what="a PNG image" if png else ""
    ) as part:
        fig.savefig(part, **savefig)
    return dest


# --------------------------------------------------------------------------- folders
def _merge_plan(
    src: Path, dest: Path, overwrite: bool, is_ours: IsOurs | None, flag: str | None, what: str
) -> list[tuple[Path, Path, bool]]:
    """``(source, destination, is_folder_to_rename)`` moves; every conflict raised before any move."""
    plan: list[tuple[Path, Path, bool]] = []
    for entry in sorted(src.iterdir()):
        target = dest / entry.name
        name = _name(target, flag)
        if target.is_symlink():
            raise ValidationError(
                f"{name} is a symbolic link; not writing through it: remove it or choose another path"
            )
        if entry.is_dir():
            if _lexists(target):
                if not target.is_dir():
                    raise ValidationError(f"{name} is a file; this command writes a folder there")
                plan += _merge_plan(entry, target, overwrite, is_ours, flag, what)
            else:
                plan.append((entry, target, True))
            continue
        if _lexists(target):
            if target.is_dir():
                raise ValidationError(f"{name} is a directory; this command writes a file there")
            if not overwrite:
                raise ValidationError(f"{name} exists; remove it, choose another path or pass --force to replace it")
            if is_ours is not None and not is_ours(target):
                label = _label(target, is_ours, what)
                raise ValidationError(
                    f"{name} exists and is not {label}; not replacing it: remove it yourself or choose another path"
                )
        plan.append((entry, target, False))
    return plan


@contextlib.contextmanager
def staged_dir(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    is_ours: IsOurs | None = None,
    merge: bool = False,
    flag: str | None = None,
    what: str = "",
    create: bool = True,
) -> Iterator[Path]:
    """Build a folder in a temporary sibling of ``path``; move it into place when the block ends.

    Parameters
    ----------
    path : str or path-like
        The folder to write; missing parent folders are created (and
        removed again on failure).
    overwrite : bool
        Without ``merge``: replace an existing folder (which ``is_ours``
        must accept).  With ``merge``: replace existing files of the same
        names (each accepted by ``is_ours``).
    is_ours : callable, optional
        Without ``merge`` called on the folder, with ``merge`` on each
        existing file that would be replaced.
    merge : bool
        When ``path`` exists, move the new entries into it instead of
        replacing it; every entry is checked before the first is moved.
    flag, what
        As in :func:`check_destination`.
    create : bool
        Create the folder to fill; without it the block creates it (for a
        writer that insists on making its folder itself).

    Yields
    ------
    Path
        The folder to fill, named as ``path`` inside a private temporary
        sibling of it, so files that carry the folder's name come out
        right.  When the block raises, it is removed and ``path`` is left
        as it was.

    Raises
    ------
    ValidationError
        When the destination is refused or cannot be written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with staged_dir(d / "report") as tmp:
    ...     _ = (tmp / "a.md").write_text("# a")
    >>> sorted(p.name for p in (d / "report").iterdir())
    ['a.md']
    """
    dest = Path(path)
    name = _name(dest, flag)
    check_destination(dest, kind="folder", overwrite=overwrite, is_ours=is_ours, merge=merge, flag=flag, what=what)
    parent = dest.parent if str(dest.parent) else Path(".")
    with _staging(dest, parent, name) as staging:
        work = staging / dest.name
        if create:
            try:
                os.mkdir(work)
            except OSError as exc:
                raise _oserror(name, exc) from None
        yield work
        if not _lexists(work):
            raise ValidationError(f"{name}: the writer left no folder to move into place")
        try:
            _publish_dir(work, dest, overwrite, is_ours, merge, flag, what)
        except OSError as exc:
            raise _oserror(name, exc) from None
        _fsync_dir(parent)


def _publish_dir(
    tmp: Path, dest: Path, overwrite: bool, is_ours: IsOurs | None, merge: bool, flag: str | None, what: str
) -> None:
    name = _name(dest, flag)
    if dest.is_symlink():
        raise ValidationError(f"{name} is a symbolic link; not writing through it: remove it or choose another path")
    if not _lexists(dest):
        try:
            os.rename(tmp, dest)
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY) or not merge:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
                    raise ValidationError(f"{name} appeared while it was being written; choose another path") from None
                raise
        else:
            return
    if merge and dest.is_dir():
        for src, target, is_folder in _merge_plan(tmp, dest, overwrite, is_ours, flag, what):
            if is_folder:
                os.rename(src, target)
            else:
                _publish_file(src, target, overwrite, is_ours, _name(target, flag), what)
        _fsync_dir(dest)
        return
    check_destination(dest, kind="folder", overwrite=overwrite, is_ours=is_ours, flag=flag, what=what)
    aside = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".old", dir=dest.parent))
    old = aside / dest.name
    os.rename(dest, old)
    try:
        os.rename(tmp, dest)
    except OSError:
        os.rename(old, dest)
        shutil.rmtree(aside, ignore_errors=True)
        raise
    shutil.rmtree(aside, ignore_errors=True)
