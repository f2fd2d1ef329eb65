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
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..labels import Phase
from ..validation import ValidationError, format_bytes

__all__ = ["LOG_SCHEMA_VERSION", "PHASE_NAMES", "RunLog", "SHARE_EPS", "learned_share", "phase_seconds"]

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
    "current": 3,
}

#: the phases, in the order of the ``phase`` channel's indices
PHASE_NAMES: tuple[str, ...] = tuple(p.value for p in Phase)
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


def phase_seconds(
    t: NDArray[np.float64],
    phase: NDArray[np.float64],
    events: Sequence[Mapping[str, Any]] = (),
    end: float | None = None,
) -> dict[str, float]:
    """Robot seconds spent in each phase: from entering it to entering the next one, or to the end.

    A phase is entered at its ``phase`` event (the executor logs one each time
    it switches, after any look at the scene, so a look counts in the phase
    that asked for it); before the first such event the run is in the phase of
    its first tick, from that tick on.  The last phase lasts until ``end``
    (the end of the run), else the last tick or event.  The phases add up to
    the run's duration.  The executor's ``phase_times`` and the replay
    (:func:`cogskills.reports.run_summary`) both come from here.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Tick stamps, s, non-decreasing.
    phase : ndarray, shape (n,)
        Index of the executed phase at each tick (into :data:`PHASE_NAMES`).
    events : sequence of dict
        The log's events; those of kind ``"phase"`` naming one of
        :data:`PHASE_NAMES` mark the switches.
    end : float, optional
        Robot time the run ended, s.

    Returns
    -------
    dict of str to float
        Every phase of :data:`PHASE_NAMES`, in order (0 for a phase not run).
    """
    out = dict.fromkeys(PHASE_NAMES, 0.0)
    marks: list[tuple[float, str]] = sorted(
        (float(e["t"]), str(e["phase"]))
        for e in events
        if e.get("event") == "phase" and e.get("phase") in PHASE_NAMES and isinstance(e.get("t"), (int, float))
    )
    if len(t) and (not marks or float(t[0]) < marks[0][0]):
        first = int(phase[0])
        if 0 <= first < len(PHASE_NAMES):
            marks.insert(0, (float(t[0]), PHASE_NAMES[first]))
    if not marks:
        return out
    last = max(marks[-1][0], float(t[-1]) if len(t) else -math.inf)
    stop = last if end is None or not math.isfinite(end) or end < last else float(end)
    for (t0, name), (t1, _) in zip(marks, [*marks[1:], (stop, "")]):
        out[name] += max(0.0, t1 - t0)
    return out


class RunLog:
    """Accumulates one run; :meth:`save` / :meth:`load` round-trip it.

    Examples
    --------
    Four ticks of 0.5 s, the reach entered at 1 s, written and read back:

    >>> import tempfile
    >>> log = RunLog({"action": "pick-up", "object": "box", "grasp": "top"})
    >>> for k in range(4):
    ...     log.tick(t=0.5 * k, phase=0 if k < 2 else 1, cmd_vehicle=[0.1, 0.0, 0.0, 0.0])
    >>> log.event(1.0, "phase", phase="reach")
    >>> log.outcome = {"completed": True, "reason": "completed", "end_time": 2.0}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = log.save(f"{tmp}/run")
    ...     back = RunLog.load(f"{tmp}/run")
    >>> len(back), back.arrays()["cmd_vehicle"][:, 0].tolist()
    (4, [0.1, 0.1, 0.1, 0.1])
    >>> back.phase_seconds() == log.phase_seconds() == {"approach": 1.0, "reach": 1.0, "manipulation": 0.0}
    True
    """

    def __init__(self, meta: Mapping[str, Any] | None = None) -> None:
        self.meta: dict[str, Any] = dict(meta or {})
        self.events: list[dict[str, Any]] = []
        # per channel: rows (width,) of the ticks recorded, or blocks (ticks, width) of a loaded log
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
        return sum(1 if r.ndim == 1 else len(r) for r in self._rows["t"])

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

    def phase_seconds(self, end: float | None = None) -> dict[str, float]:
        """Robot seconds spent in each phase (all of ``PHASE_NAMES``; 0 for a phase not run).

        A phase lasts from entering it (its ``phase`` event; before the first
        one, the phase of the first tick from that tick on) to entering the
        next one, or to ``end``: by default the outcome's ``end_time`` (the
        executor's last observation), else the last tick or event.  The
        executor's ``phase_times`` and the replay both come from here.
        """
        if end is None:
            logged = self.outcome.get("end_time")
            if isinstance(logged, (int, float)) and not isinstance(logged, bool):
                end = float(logged)
        a = self.arrays()
        return phase_seconds(a["t"][:, 0], a["phase"][:, 0], self.events, end)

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
    def load(cls, stem: str | os.PathLike[str], *, max_bytes: int | None = None) -> RunLog:
        """Read a log written by :meth:`save`, every size and value bounded (see docs/limits.md).

        The JSON file may hold at most ``MAX_JSON_BYTES``, nest at most
        ``MAX_JSON_DEPTH`` deep and hold no number longer than
        ``MAX_NUMBER_CHARS``; the NPZ file is read member by member without
        pickle, its declared sizes checked against ``max_bytes`` (default
        ``$COGSKILLS_MAX_INPUT_BYTES``, else 1 GiB, ``MAX_INPUT_BYTES``) before
        anything is inflated.  Channels the file lacks are NaN.  The log is
        then checked with :meth:`check`.

        Raises
        ------
        ValidationError
            Naming the file and the limit or the field, for a missing,
            damaged, oversized or inconsistent log.
        """
        from ..io._common import resolve_max_bytes

        stem = Path(stem)
        js, npz = stem.with_suffix(".json"), stem.with_suffix(".npz")
        for p in (js, npz):
            if not p.is_file():
                raise ValidationError(f"cannot read run log {stem} (no file {p.name}); give the stem of a saved log")
        doc = _read_document(js)
        rows = _read_channels(npz, resolve_max_bytes(max_bytes))
        n = len(rows["t"])
        log = cls(doc["meta"])
        log.events = list(doc["events"])
        log.outcome = dict(doc.get("outcome", {}))
        for k, w in CHANNELS.items():
            got = rows.get(k)
            log._rows[k] = [np.full((n, w), np.nan) if got is None else np.asarray(got, dtype=np.float64)]
        log.check(str(stem))
        return log

    def check(self, name: str = "given") -> None:
        """Raise a ValidationError unless the log is consistent.

        Every channel as long as ``t``; times finite, from 0 to ``MAX_TIME_S``
        and never going back; ``phase`` 0, 1 or 2; every event an object with a
        string ``event`` and a time ``t`` from 0 to ``MAX_TIME_S``.

        Parameters
        ----------
        name : str
            The log, for the message (its stem).
        """
        from .._limits import MAX_TIME_S

        a = self.arrays()
        n = len(a["t"])
        for k, v in a.items():
            if v.ndim != 2 or len(v) != n:
                raise ValidationError(
                    f"run log {name}: channel {k!r} has {len(v)} rows but 't' has {n}; the log is damaged, save it again"
                )
        t = a["t"][:, 0]
        if n and not np.all(np.isfinite(t)):
            raise ValidationError(f"run log {name}: channel 't' holds NaN or infinite times")
        if n and t[0] < 0:
            raise ValidationError(f"run log {name}: channel 't' starts at {t[0]:g} s; times must be >= 0")
        if n and t.max() > MAX_TIME_S:
            raise ValidationError(
                f"run log {name}: channel 't' reaches {t.max():g} s, over the limit of {MAX_TIME_S:g} s (MAX_TIME_S)"
            )
        if n > 1 and np.any(np.diff(t) < 0):
            back = int(np.argmax(np.diff(t) < 0)) + 1
            raise ValidationError(f"run log {name}: channel 't' decreases at tick {back}; times must not go back")
        ph = a["phase"][:, 0]
        if n and not np.all(np.isin(ph, (0, 1, 2))):
            raise ValidationError(f"run log {name}: channel 'phase' must hold 0, 1 or 2 at every tick")
        for i, e in enumerate(self.events):
            tv = e.get("t") if isinstance(e, dict) else None
            if not (
                isinstance(e, dict)
                and isinstance(e.get("event"), str)
                and isinstance(tv, (int, float))
                and not isinstance(tv, bool)
                and 0 <= tv <= MAX_TIME_S
            ):
                raise ValidationError(
                    f"run log {name}: event {i} needs a string 'event' and a time 't' from 0 to "
                    f"{MAX_TIME_S:g} s (MAX_TIME_S)"
                )


def _read_document(js: Path) -> dict[str, Any]:
    """The JSON half of a run log, bounded, its schema version and layout checked."""
    from .._limits import MAX_JSON_BYTES, loads_json, read_bounded

    try:
        doc = loads_json(read_bounded(js, MAX_JSON_BYTES, "MAX_JSON_BYTES").decode("utf-8"))
    except ValidationError as exc:
        raise ValidationError(f"{js} is refused: {exc}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValidationError(
            f"{js} is not a run log ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'unreadable'})"
        ) from None
    if isinstance(doc, dict) and "schema_version" in doc:  # a newer schema may be laid out otherwise
        version = doc["schema_version"]
        if isinstance(version, bool) or not isinstance(version, int) or version < 0:
            raise ValidationError(f"{js}: schema_version must be a whole number >= 0, got {version!r}")
        if version > LOG_SCHEMA_VERSION:
            raise ValidationError(
                f"{js}: run log schema {version} is newer than this cogskills reads ({LOG_SCHEMA_VERSION}); "
                f"upgrade cogskills"
            )
    if not (
        isinstance(doc, dict)
        and "schema_version" in doc
        and isinstance(doc.get("meta"), dict)
        and isinstance(doc.get("events"), list)
        and isinstance(doc.get("outcome", {}), dict)
    ):
        raise ValidationError(
            f"{js} is not a run log (expected an object with schema_version, meta, events and outcome objects)"
        )
    return doc


def _read_channels(npz: Path, limit: int) -> dict[str, NDArray[Any]]:
    """The NPZ half of a run log: the known channels, each ``(ticks, width)``, within ``limit`` bytes."""
    from ..io._npz import read_arrays

    try:
        arrays = read_arrays(npz, lambda k: k in CHANNELS, max_bytes=limit)
    except ValidationError as exc:
        msg = str(exc).removeprefix(f"{npz}: ")
        raise ValidationError(f"{npz} is not a run log or is refused ({msg})") from None
    if "t" not in arrays:
        raise ValidationError(f"{npz} is not a run log (no channel 't')")
    rows = {}
    for k, a in arrays.items():
        if a.dtype.kind not in "biuf" or a.ndim != 2 or a.shape[1] != CHANNELS[k]:
            raise ValidationError(
                f"{npz}: channel {k!r} is {a.dtype} of shape {a.shape}; expected numbers of shape "
                f"(ticks, {CHANNELS[k]})"
            )
        rows[k] = a
    n = len(rows["t"])
    full = n * 8 * sum(CHANNELS.values())
    if full > limit:
        raise ValidationError(
            f"{npz}: {n} ticks take {format_bytes(full)} as a run log, over the limit of "
            f"{format_bytes(limit)} (MAX_INPUT_BYTES); if the log is genuine, raise it with "
            f"COGSKILLS_MAX_INPUT_BYTES=<bytes>"
        )
    return rows


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON-able: {type(o).__name__}")
