"""NPZ demonstrations: the arrays of :meth:`cogskills.Demonstration.arrays` in one file.

Required ``t (n,)`` and ``x (n, D)``; optional ``dof_names (D,)``,
``angular (D,)``, ``phase (n,)``, ``regime (P,)``, ``feature:<name> (n, k)``
and the 0-d string labels ``action``, ``object``, ``grasp``.  Other members
are ignored.

The archive is read member by member without pickle: every size the file
declares (the zip directory's uncompressed size, the ``.npy`` header's shape
and dtype) is checked against the import limit and against each other before
anything is inflated, so a small file that claims or inflates to gigabytes is
refused after reading a few hundred bytes.  Numeric arrays must be real
(integer, float or bool); a complex array is refused, not truncated.
"""

from __future__ import annotations

import math
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _limits
from ..data import Demonstration
from ..validation import ValidationError, format_bytes
from ._common import MAX_COLUMNS, Budget, Labels, build, file_errors, resolve_max_bytes

__all__ = ["load_npz", "read_arrays", "save_npz", "MAX_MEMBERS"]

#: Most members an archive may list.
MAX_MEMBERS = _limits.MAX_MEMBERS
_LABELS = ("action", "object", "grasp")
_NUMERIC = "biuf"  # bool, signed and unsigned integers, floats
_TEXT = "US"
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}


def _wanted(key: str) -> bool:
    return key in ("t", "x", "dof_names", "angular", "phase", "regime", *_LABELS) or key.startswith("feature:")


def _read_member(z: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, budget: Budget) -> NDArray[Any]:
    """One ``.npy`` member, its declared sizes checked before its data are inflated."""
    if info.flag_bits & 0x1:
        raise ValidationError(f"array {key} is encrypted; save the archive without a password")
    if info.compress_type not in _METHODS:
        raise ValidationError(
            f"array {key} uses zip compression method {info.compress_type}; NPZ files are stored or "
            f"deflated (numpy.savez or numpy.savez_compressed)"
        )
    budget.take(info.file_size, f"array {key} ({format_bytes(info.compress_size)} in the archive)")
    with z.open(info) as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise ValidationError(
                f"array {key} is in .npy format {version[0]}.{version[1]}; save it with numpy.savez "
                f"(formats 1.0 and 2.0)"
            )
        if dtype.hasobject:
            raise ValidationError(
                f"cannot read it: array {key} holds Python objects (it would need pickle); "
                f"save numbers and strings only"
            )
        if dtype.kind == "c":
            raise ValidationError(
                f"array {key} is complex-valued ({dtype}); a demonstration holds real numbers: "
                f"save the real part ({key}.real) or the real and imaginary parts as separate DoFs"
            )
        if dtype.kind not in _NUMERIC + _TEXT or dtype.fields is not None or dtype.subdtype is not None:
            raise ValidationError(f"array {key} has dtype {dtype}; save numbers (int, float, bool) or strings")
        if dtype.itemsize == 0 or any(s < 0 for s in shape):
            raise ValidationError(f"array {key} declares an impossible layout ({dtype}, shape {shape})")
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        header = fp.tell()
        if header + nbytes != info.file_size:
            raise ValidationError(
                f"array {key} is damaged: its header declares shape {shape} of {dtype} "
                f"({format_bytes(nbytes)}) but the archive holds {format_bytes(info.file_size - header)} "
                f"of data for it; save it again"
            )
        if len(shape) >= 2 and shape[-1] > MAX_COLUMNS:
            raise ValidationError(f"array {key} has {shape[-1]} columns; at most {MAX_COLUMNS} are supported")
        data = fp.read(nbytes)  # the CRC is checked when the last byte is read
        if len(data) != nbytes:
            raise ValidationError(f"array {key} is truncated; save it again")
    arr = np.frombuffer(data, dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C")
    return arr


def _text(key: str, arr: NDArray[Any], ndim: int) -> NDArray[np.str_]:
    if arr.dtype.kind not in _TEXT or arr.ndim != ndim:
        want = "a string (np.array('push'))" if ndim == 0 else "a 1-d array of strings"
        raise ValidationError(f"array {key} must be {want}, got dtype {arr.dtype} and shape {arr.shape}")
    return np.char.decode(arr, "utf-8") if arr.dtype.kind == "S" else arr


def _numbers(key: str, arr: NDArray[Any]) -> NDArray[Any]:
    if arr.dtype.kind not in _NUMERIC:
        raise ValidationError(f"array {key} must hold numbers, got dtype {arr.dtype}; save it as float")
    return arr


_READ_ERRORS = (zipfile.BadZipFile, EOFError, ValueError, KeyError, zlib.error, UnicodeDecodeError)


def _members(z: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ValidationError(f"the archive lists {len(infos)} members; at most {MAX_MEMBERS} are read (MAX_MEMBERS)")
    return {i.filename[:-4]: i for i in infos if i.filename.endswith(".npy")}


def read_arrays(
    path: str | Path, wanted: Callable[[str], bool] | None = None, *, max_bytes: int | None = None
) -> dict[str, NDArray[Any]]:
    """The ``.npy`` members of an archive, read as :func:`load_npz` reads them (no pickle, sizes bounded).

    Parameters
    ----------
    path : path
        The archive.
    wanted : callable, optional
        ``wanted(name)`` selects the members read (default: all of them).
    max_bytes : int, optional
        Limit on the inflated arrays (default :func:`~cogskills.io._common.resolve_max_bytes`:
        ``$COGSKILLS_MAX_INPUT_BYTES``, else 1 GiB).

    Returns
    -------
    dict of str to ndarray
        Member name (without ``.npy``) to array, read-only.

    Raises
    ------
    ValidationError
        Naming the file, for an archive that is damaged, over a limit, or holds
        anything but real numbers and strings.
    """
    path = Path(path)
    budget = Budget(resolve_max_bytes(max_bytes))
    with file_errors(path, *_READ_ERRORS):
        if path.stat().st_size == 0:
            raise ValidationError("the file is empty; it holds no arrays")
        with zipfile.ZipFile(path) as z:
            members = _members(z)
            return {k: _read_member(z, info, k, budget) for k, info in members.items() if wanted is None or wanted(k)}


def load_npz(path: str | Path, labels: Labels, *, max_bytes: int | None = None) -> list[Demonstration]:
    """One demonstration from an ``.npz`` file (see the module doc for the keys).

    Parameters
    ----------
    path : path
        The archive (as written by :func:`save_npz` or :func:`numpy.savez`).
    labels : Labels
        Task labels; the file's own labels are used where none is given.
    max_bytes : int, optional
        Limit on the inflated arrays; see :func:`~cogskills.io.load`.

    Returns
    -------
    list of Demonstration
    """
    path = Path(path)
    budget = Budget(resolve_max_bytes(max_bytes))
    with file_errors(path, *_READ_ERRORS):
        if path.stat().st_size == 0:
            raise ValidationError("the file is empty; an NPZ demonstration needs arrays t and x")
        with zipfile.ZipFile(path) as z:
            members = _members(z)
            missing = [k for k in ("t", "x") if k not in members]
            if missing:
                raise ValidationError(
                    f"the archive lacks arrays {missing}; it holds {sorted(members)[:20]} (save t (n,) and x (n, D))"
                )
            arrays = {k: _read_member(z, info, k, budget) for k, info in members.items() if _wanted(k)}
        t = _numbers("t", arrays["t"])
        x = _numbers("x", arrays["x"])
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2:
            raise ValidationError(f"Expected x with 2 dimensions (n, D), got shape {x.shape}")
        names = (
            [str(s) for s in _text("dof_names", arrays["dof_names"], 1)]
            if "dof_names" in arrays
            else [f"q{i}" for i in range(x.shape[1])]
        )
        file_labels = {k: str(_text(k, arrays[k], 0)) for k in _LABELS if k in arrays}
        angular = None
        if "angular" in arrays:
            angular = _numbers("angular", arrays["angular"])
            if angular.ndim != 1:
                raise ValidationError(f"array angular must be 1-d (one flag per DoF), got shape {angular.shape}")
            angular = angular.astype(bool)
        phase = None
        if "phase" in arrays:
            phase = _text("phase", arrays["phase"], 1)
            if t.ndim == 1 and phase.shape != t.shape:
                raise ValidationError(
                    f"Expected phase with {t.shape[0]} elements (one per sample), got {phase.shape[0]}"
                )
        feats = {k.split(":", 1)[1]: _numbers(k, v) for k, v in arrays.items() if k.startswith("feature:")}
        return [
            build(
                t,
                x,
                source=str(path),
                labels=labels,
                dof_names=names,
                angular=angular,
                phase=phase,
                regime=_numbers("regime", arrays["regime"]) if "regime" in arrays else None,
                features=feats,
                file_labels=file_labels,
            )
        ]


def save_npz(path: str | Path, demo: Demonstration, *, overwrite: bool = False) -> None:
    """Write ``demo`` in the layout :func:`load_npz` reads.

    The file is written beside ``path`` and renamed into place
    (the file-writing rule of `docs/reliability.md`): never through a symbolic link, and an
    existing file is replaced only with ``overwrite`` and only when it is
    a zip archive (an ``.npz``).

    Raises
    ------
    ValidationError
        When ``path`` exists (without ``overwrite``), is a symbolic link or
        cannot be written.
    """
    from .._atomic import atomic_file, is_npz_file

    out: dict[str, Any] = dict(demo.arrays())
    out["dof_names"] = np.array(demo.dof_names)
    out["angular"] = np.asarray(demo.angular)
    if demo.regime is not None:
        out["regime"] = np.asarray(demo.regime)
    for k in ("action", "object", "grasp"):
        out[k] = np.array(getattr(demo, k))
    with atomic_file(path, overwrite=overwrite, is_ours=is_npz_file, what="an .npz file") as fh:
        np.savez(fh, allow_pickle=False, **out)
