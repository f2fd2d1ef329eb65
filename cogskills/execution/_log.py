r"""The run log: every tick's set-points, sensed values and phase estimates, plus events.

Written as ``<stem>.npz`` (numeric arrays, loaded with ``allow_pickle=False``)
and ``<stem>.json`` (events: memory answers, phase changes, the outcome), so
a report can replay a run without pickle.

Command split.  Every tick the command the skill asked for is split into named
additive parts (:data:`PARTS`), each a vector of the vehicle and end-effector
set-points side by side, :math:`u = (surge, sway, heave, yaw\ rate, v_x, v_y,
v_z, roll\ rate)` (m/s and rad/s), logged as channels ``part_<name>``:

* ``model``: the learned model's own output (the GMR velocity along its path,
  the DMP's velocity, a learned roll);
* ``coupling``: the general DMP extensions' terms (goal adaptation:
  :mod:`cogskills.execution._coupling`);
* ``tracking``: feedback onto the model's path;
* ``hand_written``: the skill's own laws (a servo, a hold, a blend, a
  controller with no model, a recovery, the executor's station hold);
* ``safety``: what the safety layer changed, :math:`u_{sent} - u_{asked}`.

The skill's four parts sum to the command it asked for, :math:`u_{asked} =
\sum_{k \ne safety} u_k`, and with ``safety`` to the command sent.  A tick's
fraction of part :math:`k` is its norm over the sum of the parts' norms, and a
phase's fraction the mean over the phase's ticks :math:`\mathcal{T}` whose
command is not at rest,

.. math::

    f_k = \frac{1}{\lvert \mathcal{T} \rvert} \sum_{t \in \mathcal{T}}
          \frac{\lVert u_k(t) \rVert}{\sum_j \lVert u_j(t) \rVert},
    \qquad \mathcal{T} = \{t : \textstyle\sum_j \lVert u_j(t) \rVert \ge \varepsilon\}

with :data:`SHARE_EPS` :math:`\varepsilon` = 0.01 (a command at rest has no
direction to share out; a phase with no such tick has NaN fractions).  The five
fractions of a phase sum to 1 (:meth:`RunLog.command_split`).  The learned share
is the part that comes from the learned model,

.. math::

    \lambda = f_{model} + f_{coupling}

per phase (:meth:`RunLog.learned_share`) and per tick (channel
``learned_share``, :func:`learned_share`).  Every phase has one, the
valve's torque-limited turn (no model: :math:`\lambda = 0`) included.

Sensing.  Schema 3 added what the robot reported of its surroundings, as
its observation held it (never the world's truth): ``laser`` (the ranges of
``Observation.laser``, m, up to :data:`LASER_BEAMS` of them, NaN-padded; a
longer scan is not logged), ``detection`` (the newest new detection of the
tick, as the target filter was handed it: capture time, pose ``(x, y, z,
roll, pitch, yaw)`` and up to three extent values, NaN without one) and the
target filter's estimate beside ``target``: ``target_rpy`` (its angles) and
``target_extent`` (its mean measured extent).  Older logs load with these
channels NaN.

Schema.  :data:`LOG_SCHEMA_VERSION` 2 added the ``part_*`` channels.  A log of
schema 1 lacks them: its split is derived from the channels it has (``model``
the logged model set-points, ``hand_written`` the rest of the command sent) and
its learned share is the mean of its logged per-tick share (then defined as
:math:`1 - \lVert u_{sent} - u_{model} \rVert / \max(\lVert u_{model} \rVert, \varepsilon)`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..labels import Phase
from ..validation import ValidationError, format_bytes

__all__ = [
    "DETECTION_WIDTH",
    "LASER_BEAMS",
    "LEARNED_PARTS",
    "LOG_SCHEMA_VERSION",
    "PARTS",
    "PHASE_NAMES",
    "SKILL_PARTS",
    "RunLog",
    "SHARE_EPS",
    "learned_share",
    "part_fractions",
    "phase_seconds",
    "stack_setpoints",
]

LOG_SCHEMA_VERSION = 3

#: most laser beams a log keeps per tick (the simulated I-AUV's scanner has 16)
LASER_BEAMS = 32
#: width of the ``detection`` channel: capture time, pose (6), extent (up to 3)
DETECTION_WIDTH = 10

#: the named additive parts of a tick's command, in this order (see the module)
PARTS: tuple[str, ...] = ("model", "coupling", "tracking", "hand_written", "safety")
#: the parts a skill fills (the executor adds ``safety``)
SKILL_PARTS: tuple[str, ...] = PARTS[:4]
#: the parts that come from the learned model (their fractions add up to the learned share)
LEARNED_PARTS: tuple[str, ...] = ("model", "coupling")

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
    **{f"part_{name}": 8 for name in PARTS},
    "laser": LASER_BEAMS,
    "detection": DETECTION_WIDTH,
    "target_rpy": 3,
    "target_extent": 3,
}

#: a tick's row of a channel not given (NaN), one read-only array per channel
_NAN_ROWS: dict[str, NDArray[np.float64]] = {k: np.full(w, np.nan) for k, w in CHANNELS.items()}
for _row in _NAN_ROWS.values():
    _row.flags.writeable = False
del _row

#: the phases, in the order of the ``phase`` channel's indices
PHASE_NAMES: tuple[str, ...] = tuple(p.value for p in Phase)
#: floor of the model's set-point norm in the learned share (m/s, rad/s)
SHARE_EPS = 0.01


def part_fractions(parts: Mapping[str, ArrayLike], eps: float = SHARE_EPS) -> NDArray[np.float64]:
    """Each tick's fraction of every part of :data:`PARTS` (the summand of the module's formula).

    Parameters
    ----------
    parts : mapping of str to array-like, shape (n, 8) or (8,)
        Part name (of :data:`PARTS`) to its set-points per tick; a part left out is zero,
        NaN counts as zero.
    eps : float, default SHARE_EPS
        A tick whose parts' norms sum below this is at rest: its fractions are NaN.

    Returns
    -------
    ndarray, shape (n, len(PARTS))
        ``||u_k|| / sum_j ||u_j||`` per tick and part, in the order of :data:`PARTS`; rows sum
        to 1 (NaN rows at rest).
    """
    _check_part_names(parts)
    rows = [np.atleast_2d(np.asarray(v, float)) for v in parts.values()]
    n = max((len(r) for r in rows), default=0)
    norms = np.zeros((n, len(PARTS)))
    for name, r in zip(parts, rows):
        norms[:, PARTS.index(name)] = np.linalg.norm(np.nan_to_num(r, nan=0.0), axis=1)
    total = norms.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float64] = np.where(total >= eps, norms / total, np.nan)
    return out


def _check_part_names(parts: Mapping[str, Any]) -> None:
    """Raise, naming them, when ``parts`` has names outside :data:`PARTS`."""
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValidationError(f"unknown command parts {unknown}; the parts are {', '.join(PARTS)}")


def learned_share(
    parts: Mapping[str, ArrayLike] | tuple[ArrayLike | None, ArrayLike | None],
    model: tuple[ArrayLike | None, ArrayLike | None] | None = None,
    eps: float = SHARE_EPS,
) -> float:
    """One tick's learned share: the fractions of ``model`` and ``coupling`` (see the module).

    Parameters
    ----------
    parts : mapping of str to ndarray (8,), or tuple (vehicle, ee)
        The tick's parts (of :data:`PARTS`).  The older call ``learned_share(sent, model)``
        with ``(vehicle, ee)`` pairs (None: a channel not set) still works: the model's
        set-points are the ``model`` part, the rest of ``sent`` is ``hand_written``
        (no model: all of it).
    model : tuple of (ndarray (4,) or None, ndarray (4,) or None), optional
        Only with the older call.
    eps : float, default SHARE_EPS
        A command whose parts' norms sum below it is at rest: share 0.

    Returns
    -------
    float
        In ``[0, 1]``; 0 for a command at rest or not finite.
    """
    if not isinstance(parts, Mapping):
        sent = stack_setpoints(*parts)
        m = np.zeros(8) if model is None else stack_setpoints(*model)
        parts = {"model": m, "hand_written": sent - m}
    # one tick, every tick of a run: the norms of part_fractions' one row, without its (n, K)
    # arrays (the executor logs this share each tick); the same sums in the same order
    _check_part_names(parts)
    norms = dict.fromkeys(PARTS, 0.0)
    for name, v in parts.items():
        a = np.asarray(v, float).reshape(-1)
        sq = np.add.reduce(a * a)
        if not math.isfinite(sq):  # NaN counts as zero
            sq = np.add.reduce(np.square(np.nan_to_num(a, nan=0.0)))
        norms[name] = float(np.sqrt(sq))
    total = sum(norms.values())
    if not (total >= eps and math.isfinite(total)):
        return 0.0
    return float(sum(norms[k] / total for k in LEARNED_PARTS))


def stack_setpoints(vehicle: ArrayLike | None, ee: ArrayLike | None) -> NDArray[np.float64]:
    """Vehicle (4,) and end-effector (4,) set-points side by side, shape (8,); None is zeros."""
    out = np.zeros(8)
    for k, v in enumerate((vehicle, ee)):
        if v is not None:
            a = np.asarray(v, float).reshape(-1)[:4]
            out[4 * k : 4 * k + a.size] = a
    return out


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
            if v is None:
                row = _NAN_ROWS[k]  # read-only, shared: the rows are only ever stacked into copies
            else:
                a = np.asarray(v, float).reshape(-1)
                if a.size == w:
                    row = a.copy()
                else:
                    row = np.full(w, np.nan)
                    row[: min(a.size, w)] = a[:w]
            self._rows[k].append(row)

    def __len__(self) -> int:
        return sum(1 if r.ndim == 1 else len(r) for r in self._rows["t"])

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """Channel name to ``(n_ticks, width)`` array (each a copy of its own)."""
        out = {}
        for k, v in self._rows.items():
            if not v:
                out[k] = np.zeros((0, CHANNELS[k]))
                continue
            if len(v) > 1 or v[0].ndim == 1:  # kept as one block: a later call copies it
                self._rows[k] = v = [np.vstack(v)]
            out[k] = v[0].copy()
        return out

    def _parts(self) -> dict[str, NDArray[np.float64]] | None:
        """Every tick's parts (name to (n, 8)); derived for a log without ``part_*`` channels."""
        a = self.arrays()
        if any(np.isfinite(a[f"part_{k}"]).any() for k in PARTS):
            return {k: a[f"part_{k}"] for k in PARTS}
        return None

    def _derived_parts(self) -> dict[str, NDArray[np.float64]]:
        """The split of a schema-1 log: its model set-points and the rest of the command sent."""
        a = self.arrays()
        sent = np.nan_to_num(np.hstack([a["cmd_vehicle"], a["cmd_ee"]]), nan=0.0)
        model = np.nan_to_num(np.hstack([a["model_vehicle"], a["model_ee"]]), nan=0.0)
        return {"model": model, "hand_written": sent - model}

    def command_split(self) -> dict[str, dict[str, float]]:
        """The phase's fraction of each part of the command, for every phase run (module docstring).

        Returns
        -------
        dict of str to dict of str to float
            Phase (in ``PHASE_NAMES`` order, those with ticks) to part (:data:`PARTS`) to
            its mean fraction; the five add up to 1, NaN for a phase whose every tick is at rest.
        """
        if not len(self):
            return {}
        parts = self._parts()
        f = part_fractions(parts if parts is not None else self._derived_parts())
        ph = np.vstack(self._rows["phase"])[:, 0]
        out: dict[str, dict[str, float]] = {}
        for i, name in enumerate(PHASE_NAMES):
            sel = ph == i
            if not sel.any():
                continue
            rows = f[sel]
            rows = rows[np.all(np.isfinite(rows), axis=1)]
            means = rows.mean(axis=0) if len(rows) else np.full(len(PARTS), np.nan)
            out[name] = {k: float(v) for k, v in zip(PARTS, means)}
        return out

    def learned_share(self) -> dict[str, float]:
        """The learned share per phase run: the ``model`` plus ``coupling`` fractions of
        :meth:`command_split` (every phase with ticks; NaN when all its ticks are at rest).

        A log without the ``part_*`` channels (schema 1) gives the mean of its logged
        per-tick share, per phase that logged one (the older definition, see the module).
        """
        if not len(self):
            return {}
        if self._parts() is None:
            ph = np.vstack(self._rows["phase"])[:, 0]
            ls = np.vstack(self._rows["learned_share"])[:, 0]
            old: dict[str, float] = {}
            for i, name in enumerate(PHASE_NAMES):
                sel = (ph == i) & np.isfinite(ls)
                if sel.any():
                    old[name] = float(ls[sel].mean())
            return old
        return {ph: sum(split[k] for k in LEARNED_PARTS) for ph, split in self.command_split().items()}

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
