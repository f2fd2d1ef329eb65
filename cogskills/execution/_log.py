r"""The run log: every tick's set-points, sensed values and phase estimates, plus events.

Written as ``<stem>.npz`` (numeric arrays, loaded with ``allow_pickle=False``)
and ``<stem>.json`` (events: memory answers, phase changes, the outcome), so
a report can replay a run without pickle.

Learned share.  In a phase whose skill runs a learned model, every tick logs
how much of the command sent comes from the model,

.. math::

    \lambda = 1 - \frac{\lVert u_{sent} - u_{model} \rVert}{\max(\lVert u_{model} \rVert, \varepsilon)}

clipped to ``[0, 1]``, with ``u`` the vehicle and end-effector set-points of the
tick side by side ((surge, sway, heave, yaw rate, vx, vy, vz, roll rate): m/s and
rad/s) and :data:`SHARE_EPS` = 0.01.  ``u_model`` is the model's output with the
general DMP extensions (goal adaptation, phase stopping:
:mod:`cogskills.execution._coupling`), ``u_sent`` what reached the robot after the
skill and the safety layer.  A tick of such a phase whose command is not the
model's (a recovery, the executor holding station while it looks for the target)
has share 0; phases without a model (the valve's turning controller) have none
(NaN).  :meth:`RunLog.learned_share` averages it per phase.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError

__all__ = ["LOG_SCHEMA_VERSION", "PHASE_NAMES", "RunLog", "SHARE_EPS", "learned_share"]

LOG_SCHEMA_VERSION = 1

#: per-tick channels and their widths
CHANNELS: dict[str, int] = {
    "t": 1,
    "phase": 1,
    "phase_filtered": 1,
    "phase_posterior": 3,
    "vehicle_pose": 6,
    "ee_pose": 6,
    "joints": 4,
    "wrench": 6,
    "distance": 1,
    "target": 3,
    "x": 8,
    "cmd_vehicle": 4,
    "cmd_ee": 4,
    "cmd_gripper": 1,
    "model_vehicle": 4,
    "model_ee": 4,
    "learned_share": 1,
    "phase_rate": 1,
}

#: the phases, in the order of the ``phase`` channel's indices
PHASE_NAMES = ("approach", "reach", "manipulation")
#: floor of the model's set-point norm in the learned share (m/s, rad/s)
SHARE_EPS = 0.01


def learned_share(
    sent: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
    model: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None] | None,
    eps: float = SHARE_EPS,
) -> float:
    """Share of the sent command that is the model's, in ``[0, 1]`` (0 when there is no model output).

    Parameters
    ----------
    sent, model : tuple of (ndarray (4,) or None, ndarray (4,) or None)
        Vehicle and end-effector set-points sent and given by the model; a channel
        that is None in both is left out, one given by only one side counts as zeros
        on the other.
    eps : float, default SHARE_EPS
        Floor of ``||u_model||`` (a model asking for rest is not divided by 0).

    Returns
    -------
    float
    """
    if model is None:
        return 0.0
    us, um = [], []
    for s_ch, m_ch in zip(sent, model):
        if s_ch is None and m_ch is None:
            continue
        s_a = np.zeros(4) if s_ch is None else np.asarray(s_ch, float).reshape(-1)
        m_a = np.zeros(s_a.size) if m_ch is None else np.asarray(m_ch, float).reshape(-1)
        if s_ch is None:
            s_a = np.zeros(m_a.size)
        us.append(s_a)
        um.append(m_a)
    if not us:
        return 0.0
    u_s, u_m = np.concatenate(us), np.concatenate(um)
    if not (np.all(np.isfinite(u_s)) and np.all(np.isfinite(u_m))):
        return 0.0
    share = 1.0 - float(np.linalg.norm(u_s - u_m)) / max(float(np.linalg.norm(u_m)), eps)
    return float(min(1.0, max(0.0, share)))


class RunLog:
    """Accumulates one run; :meth:`save` / :meth:`load` round-trip it."""

    def __init__(self, meta: Mapping[str, Any] | None = None) -> None:
        self.meta: dict[str, Any] = dict(meta or {})
        self.events: list[dict[str, Any]] = []
        self._rows: dict[str, list[NDArray[np.float64]]] = {k: [] for k in CHANNELS}
        self.outcome: dict[str, Any] = {}

    def event(self, t: float, event: str, **data: Any) -> None:
        """Record an event (JSON-able data)."""
        self.events.append({"t": float(t), "event": event, **data})

    def tick(self, **values: Any) -> None:
        """Record one tick; missing channels are NaN, arrays are padded/truncated to width."""
        for k, w in CHANNELS.items():
            v = values.get(k)
            row = np.full(w, np.nan)
            if v is not None:
                a = np.asarray(v, float).reshape(-1)[:w]
                row[: a.size] = a
            self._rows[k].append(row)

    def __len__(self) -> int:
        return len(self._rows["t"])

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """Channel name to ``(n_ticks, width)`` array."""
        return {k: (np.vstack(v) if v else np.zeros((0, CHANNELS[k]))) for k, v in self._rows.items()}

    def learned_share(self) -> dict[str, float]:
        """Mean learned share per phase run with a model (phase name to mean, in ``[0, 1]``).

        Phases without a model, or not run, are left out.
        """
        if not len(self):
            return {}
        ph = np.vstack(self._rows["phase"])[:, 0]
        ls = np.vstack(self._rows["learned_share"])[:, 0]
        out: dict[str, float] = {}
        for i, name in enumerate(PHASE_NAMES):
            sel = (ph == i) & np.isfinite(ls)
            if sel.any():
                out[name] = float(ls[sel].mean())
        return out

    def to_json(self) -> dict[str, Any]:
        """Meta, events and outcome."""
        return {
            "schema_version": LOG_SCHEMA_VERSION,
            "meta": self.meta,
            "events": self.events,
            "outcome": self.outcome,
            "phases": list(PHASE_NAMES),
        }

    def save(self, stem: str | os.PathLike[str], *, overwrite: bool = False) -> tuple[Path, Path]:
        """Write ``stem.npz`` and ``stem.json``; returns both paths.

        Each file is written beside its destination and renamed into place
        (the file-writing rule of `docs/reliability.md`), the NPZ first, so a failure never
        leaves a truncated file and a reader that finds the JSON finds a
        complete NPZ.  Symbolic links are refused; existing files are
        replaced only with ``overwrite`` and only when they look like a run
        log's (a zip archive, a JSON document).

        Raises
        ------
        ValidationError
            When either file exists (without ``overwrite``), is a symbolic
            link or cannot be written.
        """
        from .._atomic import atomic_file, check_destination, is_json_file, is_npz_file

        stem = Path(stem)
        npz, js = stem.with_suffix(".npz"), stem.with_suffix(".json")
        check_destination(js, overwrite=overwrite, is_ours=is_json_file, what="a run log's JSON")
        arrays: dict[str, Any] = self.arrays()
        text = json.dumps(self.to_json(), indent=1, default=_jsonable, allow_nan=True)
        with atomic_file(npz, overwrite=overwrite, is_ours=is_npz_file, what="a run log's NPZ") as fh:
            np.savez_compressed(fh, **arrays)
        with atomic_file(js, "w", overwrite=overwrite, is_ours=is_json_file, what="a run log's JSON") as fh:
            fh.write(text)
        return npz, js

    @classmethod
    def load(cls, stem: str | os.PathLike[str]) -> RunLog:
        """Read a log written by :meth:`save`."""
        stem = Path(stem)
        try:
            doc = json.loads(stem.with_suffix(".json").read_text())
            with np.load(stem.with_suffix(".npz"), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValidationError(f"cannot read run log {stem} ({exc}); give the stem of a saved log") from None
        if int(doc.get("schema_version", 0)) > LOG_SCHEMA_VERSION:
            raise ValidationError("run log schema is newer than this cogskills; upgrade cogskills")
        log = cls(doc.get("meta"))
        log.events = list(doc.get("events", []))
        log.outcome = dict(doc.get("outcome", {}))
        for k in CHANNELS:
            if k in arrays:
                log._rows[k] = list(arrays[k])
        return log


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON-able: {type(o).__name__}")
