"""A PyBullet client that owns its connection, and headless PNG snapshots.

Every call goes through one client id (several simulations can live in one
process, e.g. under pytest-xdist or in a benchmark that runs peers side by
side).  DIRECT mode by default; GUI only when asked *and* a display exists.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pybullet

from cogskills.validation import ValidationError

__all__ = ["BulletClient", "snapshot", "display_available"]

log = logging.getLogger(__name__)


def display_available() -> bool:
    """True when a GUI window could be opened (an X or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class BulletClient:
    """One PyBullet physics client; attribute access injects ``physicsClientId``.

    Parameters
    ----------
    gui : bool
        Open the GUI when a display exists; otherwise fall back to DIRECT
        (with a warning), so a script asked for ``--gui`` on a headless
        machine still runs.
    time_step : float
        Internal physics step (s); 1/240 by default.
    substeps : int
        Physics steps per :meth:`step` call.  External forces applied before a
        call act during all its sub-steps (zero-order hold), so the
        hydrodynamics run at ``1 / (time_step * substeps)`` Hz.

    Examples
    --------
    >>> with BulletClient() as pb:
    ...     body = pb.createMultiBody(1.0, pb.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.1))
    ...     pb.step()
    """

    def __init__(self, gui: bool = False, *, time_step: float = 1.0 / 240.0, substeps: int = 4) -> None:
        if time_step <= 0 or not np.isfinite(time_step):
            raise ValidationError(f"Expected a positive time_step in seconds, got {time_step!r}")
        if int(substeps) < 1:
            raise ValidationError(f"Expected substeps >= 1, got {substeps!r}")
        mode = pybullet.DIRECT
        if gui:
            if display_available():
                mode = pybullet.GUI
            else:
                log.warning("no display found: running PyBullet in DIRECT mode instead of GUI")
        self.gui = mode == pybullet.GUI
        self._cid: int = pybullet.connect(mode)
        if self._cid < 0:
            raise RuntimeError("could not connect to a PyBullet physics server")
        self._pid = os.getpid()
        self._cache: dict[str, Callable[..., Any]] = {}
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step * self.substeps,
            numSubSteps=self.substeps,
            numSolverIterations=30,
        )

    @property
    def id(self) -> int:
        """The physics client id (−1 once closed)."""
        return self._cid

    @property
    def step_duration(self) -> float:
        """Simulated seconds advanced by one :meth:`step`."""
        return self.time_step * self.substeps

    def motor_force(self, force: float) -> float:
        """The ``force=`` to pass to a joint motor for a real limit of ``force`` (N or N m).

        PyBullet turns a motor's force limit into an impulse over the whole
        ``stepSimulation`` call, so with sub-steps the effective limit is
        ``substeps`` times the argument (measured: a friction motor of 1.5 N m
        held 5.8 N m with 4 sub-steps).  Divide it back.
        """
        return float(force) / self.substeps

    def step(self) -> None:
        """Advance ``substeps`` physics steps."""
        self.stepSimulation()

    def __getattr__(self, name: str) -> Any:
        # Any: PyBullet's functions come back bound to this client, its constants as they are
        if name.startswith("_"):
            raise AttributeError(name)
        fn = self._cache.get(name)
        if fn is None:
            attr = getattr(pybullet, name)
            if not callable(attr):
                return attr
            if self._cid < 0:
                raise RuntimeError("this PyBullet client is closed")
            fn = functools.partial(attr, physicsClientId=self._cid)
            self._cache[name] = fn
            # later lookups find the bound call directly (no __getattr__ on the hot path)
            object.__setattr__(self, name, fn)
        return fn

    def close(self) -> None:
        """Disconnect (idempotent)."""
        if self._cid >= 0 and self._pid == os.getpid():
            try:
                pybullet.disconnect(physicsClientId=self._cid)
            except pybullet.error:  # pragma: no cover - already gone
                pass
        self._cid = -1
        for name in self._cache:
            self.__dict__.pop(name, None)
        self._cache.clear()

    def __enter__(self) -> BulletClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def snapshot(
    client: BulletClient,
    path: str | os.PathLike[str],
    *,
    target: Sequence[float] = (0.0, 0.0, 0.0),
    distance: float = 4.0,
    yaw: float = 45.0,
    pitch: float = -20.0,
    width: int = 800,
    height: int = 600,
    fov: float = 50.0,
) -> Path:
    """Render the scene headless with TinyRenderer and write a PNG.

    Parameters
    ----------
    client : BulletClient
        The simulation to render.
    path : path-like
        Output ``.png`` file (parent folders are created).
    target, distance, yaw, pitch : camera placement (m, degrees), as PyBullet's
        ``computeViewMatrixFromYawPitchRoll``.
    width, height : int
        Image size in pixels.

    Returns
    -------
    path : Path
    """
    if width < 8 or height < 8:
        raise ValidationError(f"Expected an image of at least 8 x 8 pixels, got {width} x {height}")
    view = client.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=list(map(float, target)),
        distance=float(distance),
        yaw=float(yaw),
        pitch=float(pitch),
        roll=0.0,
        upAxisIndex=2,
    )
    proj = client.computeProjectionMatrixFOV(fov=fov, aspect=width / height, nearVal=0.05, farVal=50.0)
    _, _, rgba, _, _ = client.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=pybullet.ER_TINY_RENDERER,
        shadow=1,
        lightDirection=[1.0, -0.5, 2.0],
    )
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    out = Path(path)
    from PIL import Image  # matplotlib's own dependency; no GUI backend involved

    from cogskills._atomic import atomic_file, is_png_file

    with atomic_file(out, overwrite=True, is_ours=is_png_file, what="a PNG image") as fh:
        Image.fromarray(img).save(fh, format="PNG")
    return out
