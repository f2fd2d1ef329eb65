"""Screenshots of the teleoperation GUI: the X screen through ``xwd``, else PyBullet's camera.

With a display and the ``xwd`` tool (Debian's ``x11-apps``) the whole screen
is captured, the PyBullet window with the monitor's overlays included; the
XWD image is decoded here (no ImageMagick needed).  Without ``xwd`` the GUI's
own OpenGL renderer draws the debug camera's view
(``getCameraImage(..., renderer=ER_BULLET_HARDWARE_OPENGL)``, which leaves
the text overlays out); in DIRECT mode the headless TinyRenderer snapshot is
used.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.validation import ValidationError

__all__ = ["decode_xwd", "screenshot"]

_XWD_HEADER = 25  # CARD32 fields of XWDFileHeader


def decode_xwd(data: bytes) -> NDArray[np.uint8]:
    """RGB image ``(height, width, 3)`` of an XWD (X Window Dump) file's bytes.

    Reads ZPixmap TrueColor dumps of 24 or 32 bits per pixel in either byte
    order (what ``xwd -root`` writes for an X screen of depth 24).
    """
    if len(data) < 4 * _XWD_HEADER:
        raise ValidationError(f"an XWD dump holds at least {4 * _XWD_HEADER} header bytes, got {len(data)}")
    fields = struct.unpack(">25I", data[: 4 * _XWD_HEADER])
    if fields[1] != 7:  # the header is big-endian whatever the pixels' order
        fields = struct.unpack("<25I", data[: 4 * _XWD_HEADER])
    (
        header_size,
        version,
        pix_format,
        _depth,
        width,
        height,
        _xoff,
        byte_order,
        _unit,
        _bit_order,
        _pad,
        bpp,
        bytes_per_line,
        _visual,
        red_mask,
        green_mask,
        blue_mask,
        _bits_rgb,
        _cmap,
        ncolors,
        *_rest,
    ) = fields
    if version != 7 or pix_format != 2:
        raise ValidationError(
            f"unsupported XWD dump (version {version}, format {pix_format}); expected version 7, ZPixmap"
        )
    if bpp not in (24, 32):
        raise ValidationError(f"unsupported XWD pixel size {bpp} bits; expected 24 or 32 (TrueColor)")
    start = header_size + 12 * ncolors
    need = start + bytes_per_line * height
    if len(data) < need:
        raise ValidationError(f"the XWD dump is cut short: {len(data)} bytes, {need} needed")
    rows = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=start).reshape(height, bytes_per_line)
    step = bpp // 8
    px = rows[:, : width * step].reshape(height, width, step).astype(np.uint32)
    order = range(step) if byte_order == 0 else range(step - 1, -1, -1)  # LSBFirst: byte 0 is lowest
    value = np.zeros((height, width), np.uint32)
    for shift, b in enumerate(order):
        value |= px[:, :, b] << np.uint32(8 * shift)
    out = np.empty((height, width, 3), np.uint8)
    for c, mask in enumerate((red_mask, green_mask, blue_mask)):
        m = np.uint32(mask)
        low = (mask & -mask).bit_length() - 1 if mask else 0
        scale = 255.0 / max(int(mask) >> low, 1)
        out[:, :, c] = np.round(((value & m) >> np.uint32(low)) * scale).astype(np.uint8)
    return out


def _save(img: NDArray[np.uint8], path: Path) -> Path:
    from PIL import Image

    from cogskills._atomic import atomic_file, is_png_file

    with atomic_file(path, overwrite=True, is_ours=is_png_file, what="a PNG image") as fh:
        Image.fromarray(img).save(fh, format="PNG")
    return path


def _xwd_root(display: str) -> NDArray[np.uint8] | None:
    exe = shutil.which("xwd")
    if exe is None:
        return None
    res = subprocess.run([exe, "-root", "-silent", "-display", display], capture_output=True, timeout=30, check=False)
    if res.returncode != 0 or not res.stdout:
        return None
    return decode_xwd(res.stdout)


def screenshot(
    client: Any,
    path: str | os.PathLike[str],
    *,
    camera: dict[str, Any] | None = None,
    width: int = 1024,
    height: int = 768,
    settle: float = 0.5,
) -> Path:
    """Save a PNG of what the pilot sees.

    Parameters
    ----------
    client : BulletClient
        The session's simulation.
    path : path
        The ``.png`` file (folders are created).
    camera : dict, optional
        ``resetDebugVisualizerCamera`` arguments of the view drawn in DIRECT mode.
    width, height : int
        Image size when PyBullet's own renderer draws it.
    settle : float
        Seconds to wait before a GUI capture.

    Returns
    -------
    Path
    """
    out = Path(path)
    if getattr(client, "gui", False):
        time.sleep(settle)  # the GUI draws in its own thread: let it show the last step
        display = os.environ.get("DISPLAY", "")
        img = _xwd_root(display) if display else None
        if img is None:
            import pybullet

            cam = client.getDebugVisualizerCamera()
            _, _, rgba, _, _ = client.getCameraImage(
                width, height, viewMatrix=cam[2], projectionMatrix=cam[3], renderer=pybullet.ER_BULLET_HARDWARE_OPENGL
            )
            img = np.asarray(rgba, np.uint8).reshape(height, width, 4)[:, :, :3]
        return _save(np.ascontiguousarray(img), out)
    from scenarios._bullet import snapshot

    cam = camera or {}
    view = {
        k: cam[c]
        for k, c in (
            ("target", "cameraTargetPosition"),
            ("distance", "cameraDistance"),
            ("yaw", "cameraYaw"),
            ("pitch", "cameraPitch"),
        )
        if c in cam
    }
    return snapshot(client, out, width=width, height=height, **view)
