"""Whether a destination may be written: what an existing path holds, and the checks of the rule.

The writers of :mod:`cogskills._atomic` refuse a destination that is a
symbolic link, exists when replacing is not allowed, is of the other kind
or is not what the writer writes (``is_ours``); :func:`check_destination`
runs the same checks before a command's work starts, and the predicates
here (:func:`is_png_file`, :func:`looks_like_output`...) are the usual
``is_ours``.  Nothing here writes.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Literal

from .validation import ValidationError

__all__ = [
    "IsOurs",
    "check_destination",
    "is_json_file",
    "is_jsonl_header",
    "is_npz_file",
    "is_png_file",
    "is_text_file",
    "label_of",
    "lexists",
    "looks_like_output",
    "name_of",
    "nearest_folder",
]

#: a predicate telling whether an existing destination is what the writer writes
IsOurs = Callable[[Path], bool]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


# --------------------------------------------------------------------------- predicates
def _head(path: Path, n: int) -> bytes:
    try:
        with open(path, "rb", opener=_nofollow_reader) as fh:
            return fh.read(n)
    except OSError:
        return b""


def _nofollow_reader(path: str, flags: int) -> int:
    return os.open(path, flags | _O_NOFOLLOW)


def is_png_file(path: Path) -> bool:
    """Whether ``path`` is a regular file holding a PNG image (by its signature)."""
    return path.is_file() and not path.is_symlink() and _head(path, 8) == _PNG_MAGIC


def is_npz_file(path: Path) -> bool:
    """Whether ``path`` is a regular file holding a zip archive (an ``.npz``)."""
    if not path.is_file() or path.is_symlink():
        return False
    try:
        return zipfile.is_zipfile(path)
    except OSError:
        return False


def is_json_file(path: Path) -> bool:
    """Whether ``path`` is a regular UTF-8 file whose text starts a JSON object or array."""
    if not path.is_file() or path.is_symlink():
        return False
    try:
        text = _head(path, 4096).decode("utf-8", errors="strict").lstrip()
    except UnicodeDecodeError:
        return False
    return text[:1] in ("{", "[")


def is_text_file(path: Path) -> bool:
    """Whether ``path`` is a regular file whose first 4 KiB are UTF-8 text without NUL bytes."""
    if not path.is_file() or path.is_symlink():
        return False
    head = _head(path, 4096)
    if b"\0" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:  # a multi-byte character cut at the 4 KiB boundary is fine
        return exc.start >= len(head) - 3
    return True


def is_jsonl_header(path: Path, key: str, value: str) -> bool:
    """Whether ``path``'s first line is a JSON object with ``key`` equal to ``value``."""
    if not path.is_file() or path.is_symlink():
        return False
    first = _head(path, 65536).split(b"\n", 1)[0]
    try:
        obj = json.loads(first)
    except ValueError:
        return False
    return isinstance(obj, dict) and obj.get(key) == value


_BY_SUFFIX: dict[str, IsOurs] = {
    ".png": is_png_file,
    ".npz": is_npz_file,
    ".json": is_json_file,
    ".md": is_text_file,
    ".jsonl": is_text_file,
    ".html": is_text_file,
    ".css": is_text_file,
}


_WHAT_BY_SUFFIX = {
    ".png": "a PNG image",
    ".npz": "an .npz archive",
    ".json": "a JSON file",
    ".md": "a Markdown page",
    ".jsonl": "a JSON-lines file",
    ".html": "an HTML page",
    ".css": "a style sheet",
}


def label_of(path: Path, is_ours: IsOurs | None, what: str, kind: str = "file") -> str:
    if what:
        return what
    if is_ours is looks_like_output and path.suffix.lower() in _WHAT_BY_SUFFIX:
        return _WHAT_BY_SUFFIX[path.suffix.lower()]
    return "a folder this command writes" if kind == "folder" else "a file this command writes"


def looks_like_output(path: Path) -> bool:
    """Whether an existing ``path`` holds what its suffix says a cogskills output holds.

    ``.png`` a PNG image, ``.npz`` a zip archive, ``.json`` a JSON
    document, ``.md`` / ``.jsonl`` / ``.html`` / ``.css`` UTF-8 text; any
    other suffix, a folder or a symbolic link is not an output.
    """
    check = _BY_SUFFIX.get(path.suffix.lower())
    return check is not None and check(path)


# --------------------------------------------------------------------------- checks
def name_of(path: Path, flag: str | None) -> str:
    return f"{flag} {path}" if flag else str(path)


def lexists(path: Path) -> bool:
    try:
        os.lstat(path)
    except FileNotFoundError:
        return False
    except NotADirectoryError:
        return False
    return True


def nearest_folder(path: Path) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    while not lexists(parent) and parent != parent.parent:
        parent = parent.parent
    return parent


def check_destination(
    path: str | os.PathLike[str],
    *,
    kind: Literal["file", "folder"] = "file",
    overwrite: bool = False,
    is_ours: IsOurs | None = None,
    merge: bool = False,
    flag: str | None = None,
    what: str = "",
) -> Path:
    """Refuse a destination that the rule does not let a writer replace.

    Nothing is created; the same checks run again when the output is
    renamed into place.

    Parameters
    ----------
    path : str or path-like
        The file or folder to write.
    kind : {"file", "folder"}
        What will be written there.
    overwrite : bool
        Whether an existing destination may be replaced (``--force``).
    is_ours : callable, optional
        ``is_ours(path)`` tells whether an existing destination is what the
        writer writes; without it any destination of the right kind is.
    merge : bool
        For a folder: an existing folder is written into, not replaced, so
        it is accepted as it is (its entries are checked one by one).
    flag : str, optional
        The option or argument naming the path in messages (``"--out"``).
    what : str
        What the writer writes, for the messages (``"an MCAP file"``).

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    ValidationError
        When ``path`` is a symbolic link, exists and may not be replaced,
        is of the other kind, or its folder cannot be written.
    """
    p = Path(path)
    name = name_of(p, flag)
    if p.is_symlink():
        raise ValidationError(f"{name} is a symbolic link; not writing through it: remove it or choose another path")
    if lexists(p):
        if kind == "folder" and p.is_dir() and merge:
            if not os.access(p, os.W_OK | os.X_OK):
                raise ValidationError(f"{name} is not writable; choose a folder you can write to")
            return p
        if kind == "file" and p.is_dir():
            raise ValidationError(f"{name} is a directory; give a file path")
        if kind == "folder" and not p.is_dir():
            raise ValidationError(f"{name} is a file; give a folder path")
        if not overwrite:
            raise ValidationError(f"{name} exists; remove it, choose another path or pass --force to replace it")
        if is_ours is not None and not is_ours(p):
            label = label_of(p, is_ours, what, kind)
            raise ValidationError(
                f"{name} exists and is not {label}; not replacing it: remove it yourself or choose another path"
            )
    folder = nearest_folder(p)
    if not folder.is_dir():
        raise ValidationError(f"{name}: cannot write there ({folder} is not a folder); choose a writable path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValidationError(f"{name}: cannot write there (folder {folder} is not writable); choose a writable path")
    return p
