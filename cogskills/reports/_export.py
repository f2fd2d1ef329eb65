"""Run logs in the field's formats: MCAP for Foxglove and PlotJuggler, rosbag2 for ROS 2.

A saved :class:`~cogskills.execution.RunLog` (``STEM.npz`` + ``STEM.json``)
becomes one MCAP file or one rosbag2 bag whose topics carry standard ROS 2
messages (:data:`EXPORT_TOPICS`), so the tools people already use open a run
without cogskills.  :func:`export_run` documents the topics and conventions.

The parts: :mod:`._export_topics` (the topics, what was written),
:mod:`._export_messages` (the messages and frames of each tick),
:mod:`._export_writers` (MCAP, rosbag2, replacing an export).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..validation import ValidationError
from ._export_messages import clean as _clean
from ._export_messages import messages as _messages
from ._export_scene import Scene, read_scene, scene_file
from ._export_topics import EXPORT_FORMATS, EXPORT_TOPICS, RunExport
from ._export_topics import Counts as _Counts
from ._export_writers import check_out as _check_out
from ._export_writers import check_out_folder, staged_mcaps, writing
from ._export_writers import place as _place
from ._export_writers import typestore as _typestore
from ._export_writers import write_mcap as _write_mcap
from ._export_writers import write_rosbag2 as _write_rosbag2
from ._robot_model import RobotModel, robot_model

if TYPE_CHECKING:
    from ..execution import RunLog

__all__ = ["EXPORT_FORMATS", "EXPORT_TOPICS", "RunExport", "export_run", "export_runs", "read_run_log"]


# ---------------------------------------------------------------- reading the log
def _stem(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".npz", ".json") else p


def read_run_log(path: str | os.PathLike[str]) -> RunLog:
    """Load and check a saved run log.

    Parameters
    ----------
    path : str or path-like
        The log's stem (the path without ``.npz``/``.json``) or one of its
        two files.

    Returns
    -------
    log : RunLog
        The log, with every channel as long as ``t`` and valid times.

    Raises
    ------
    ValidationError
        When either file is missing or is not part of a run log, the log
        is inconsistent (channels of different lengths, times that are not
        finite, negative or decreasing, malformed events), or a file is over
        one of the limits of :meth:`RunLog.load <cogskills.execution.RunLog.load>`
        (sizes, nesting, number lengths, times).
    """
    from ..execution import RunLog

    stem = _stem(path)
    js, npz = stem.with_suffix(".json"), stem.with_suffix(".npz")
    missing = [p.name for p in (js, npz) if not p.is_file()]
    if missing:
        raise ValidationError(
            f"RUN_LOG {path}: no run log there (missing {', '.join(missing)}); "
            f"give the stem of a log written by `cogskills run --logs DIR`"
        )
    try:
        return RunLog.load(stem)
    except ValidationError as exc:
        raise ValidationError(f"RUN_LOG {exc}") from None


def _check_log(log: RunLog, name: str) -> None:
    log.check(name)


# long only by its docstring: the table of topics and the conventions of the export
def export_run(
    log: RunLog | str | os.PathLike[str],
    out: str | os.PathLike[str],
    format: str,
    *,
    joint_names: Sequence[str] | None = None,
    overwrite: bool = False,
    scene: str | os.PathLike[str] | None = None,
) -> RunExport:
    """Write a run log as an MCAP file or a rosbag2 bag.

    Parameters
    ----------
    log : RunLog or str or path-like
        The log, or the stem (or one file) of a saved log, read with
        :func:`read_run_log`.
    out : str or path-like
        The MCAP file (conventionally ``*.mcap``) or the rosbag2 directory
        to create; missing parent directories are created.
    format : str
        The output format, ``"mcap"`` or ``"rosbag2"`` (case-insensitive);
        required, there is no default (``cogskills export`` takes ``mcap``
        when OUT ends in ``.mcap``).
    joint_names : sequence of 4 str, optional
        Names of the four logged arm joints in ``sensor_msgs/JointState``;
        default the log's ``meta["joint_names"]`` when it has them, else
        its URDF's (``meta["robot_description"]``), else ``joint_1`` ...
        ``joint_4``.  A log with a URDF takes only the URDF's names.
    overwrite : bool
        Replace an existing ``out`` when it is what this function writes:
        an MCAP file whose header names cogskills, or a rosbag2 bag whose
        metadata names cogskills and that holds only the bag's files.
        Without it an existing ``out`` is an error, and anything else
        (another file or folder, a symbolic link) is never replaced.
    scene : str or path-like, optional
        The run's scene file (the world's, ``STEM.scene.json``: see
        below); default the one beside a log given by its path, when
        there is one.

    Returns
    -------
    RunExport
        The path written and the messages per topic.

    Raises
    ------
    ValidationError
        For an unknown format, a file that is not a run log or is over a
        limit (see docs/limits.md), bad joint names, a robot description
        that is refused (see below), or an ``out`` that
        exists or cannot be written; ``out`` is checked first, before the
        log is read.  Nothing is left at ``out`` on error.
    OSError
        When writing fails part way (a full disk): not the input's fault.
        Nothing is left at ``out``.

    Notes
    -----
    The topics and what they carry:

    | topic | message type | from the log |
    | --- | --- | --- |
    | `/robot_description` | `std_msgs/msg/String` | the URDF the world used, once, first |
    | `/tf_static` | `tf2_msgs/msg/TFMessage` | the URDF's fixed joints (wrist sensor, tool tip), once |
    | `/tf` | `tf2_msgs/msg/TFMessage` | `world` → base link (`vehicle_pose`), then every moving joint (`joints`) |
    | `/cogskills/scene` | `visualization_msgs/msg/MarkerArray` | the world's scene file beside the log (not the log): panel, objects, obstacles |
    | `/cogskills/vehicle/pose` | `geometry_msgs/msg/PoseStamped` | `vehicle_pose`, frame `world` |
    | `/cogskills/end_effector/pose` | `geometry_msgs/msg/PoseStamped` | `ee_pose`, frame `world` |
    | `/cogskills/target` | `geometry_msgs/msg/PointStamped` | `target`, frame `world` |
    | `/cogskills/wrench` | `geometry_msgs/msg/WrenchStamped` | `wrench`, frame of the sensor's link (`tool`) (N, N m) |
    | `/cogskills/joint_states` | `sensor_msgs/msg/JointState` | `joints` (positions, rad) |
    | `/cogskills/distance` | `std_msgs/msg/Float64` | `distance` to the target, m |
    | `/cogskills/laser` | `sensor_msgs/msg/LaserScan` | `laser`: the ranges, m, in the laser's frame |
    | `/cogskills/detections` | `visualization_msgs/msg/MarkerArray` | `detection`: one marker per new detection |
    | `/cogskills/target/estimate` | `visualization_msgs/msg/MarkerArray` | `target`, `target_rpy`, `target_extent`: the filter's pose |
    | `/cogskills/cmd/vehicle` | `geometry_msgs/msg/TwistStamped` | `cmd_vehicle`, frame of the base link (`vehicle`) |
    | `/cogskills/cmd/end_effector` | `geometry_msgs/msg/TwistStamped` | `cmd_ee`, frame `world` |
    | `/cogskills/cmd/gripper` | `std_msgs/msg/Bool` | `cmd_gripper` (closed) |
    | `/cogskills/phase` | `std_msgs/msg/String` | the executed phase (`approach`, `reach`, `manipulation`) |
    | `/cogskills/phase_filtered` | `std_msgs/msg/String` | the network's filtered phase, when it has one |
    | `/cogskills/phase_posterior` | `std_msgs/msg/Float64MultiArray` | `phase_posterior`: approach, reach, manipulation |
    | `/cogskills/current` | `std_msgs/msg/Float64MultiArray` | `current`: the water-current force estimate (N) |
    | `/cogskills/context` | JSON | executed and filtered phase, phase posterior, valve-frame state |
    | `/cogskills/events` | JSON | every event: memory answers, phase changes, aborts... |
    | `/cogskills/run` | JSON | the run's meta and outcome, once |

    The URDF is the one the executor stored in the log's meta data when its
    robot has the :class:`~cogskills.execution.Described` capability (the
    simulated I-AUV has); it is checked before anything is written: its
    text must hash to the stored SHA-256, hold no DOCTYPE, entity or
    include, parse as one tree of links rooted at the vehicle's link, and
    name the logged joints and the links of the poses and the wrench.  A
    log without one exports without `/robot_description` and `/tf_static`,
    its `/tf` is the star `world` → `vehicle`, `world` → `end_effector`, and
    its wrench is in frame `ft_sensor`.

    The frames are the URDF's links.  `/tf` carries, each tick, `world` →
    base link from the vehicle pose and one transform per moving joint
    (parent link → child link) posed by the logged joint positions with
    `yourdfpy`; moving joints the log does not hold (the jaw's fingers)
    are at 0.  `/tf_static` carries every fixed joint once, at the first
    stamp.  Both it and `/robot_description` are offered transient local
    (latched, as ROS 2 publishes them), so a late subscriber still gets them.

    The sensing topics are what the robot's observations reported (never
    the world's truth).  A scan is published when the robot description
    has a laser (``robot_description["laser"]``, a
    :class:`~cogskills.execution.LaserDescription`): in its frame, which
    `/tf_static` fixes to its parent link, with its angles and ranges, and
    the logged ranges of its beams.  Each new detection is a marker in
    `world` (namespace `detections`, numbered from 0 in the order logged,
    no lifetime) at its detected pose, stamped at its capture time (the
    message itself at the tick's time; a capture time before 0 or after
    its tick is not a detection's and is left out), a box scaled by its measured extent
    (three values: the sizes along x, y, z; two, a height and a longer
    horizontal side: that side along x and y; one: a cube) or, without one,
    a sphere of 5 cm.  The filter's estimate is one marker (namespace
    `target_estimate`, id 0) at its position and angles, the box of its
    mean measured extent, republished each tick with a lifetime of 1 s, so
    it vanishes when the estimate does.  A log of schema 2 or older has
    none of these channels and exports without these topics.

    The scene is the world's record, not the robot's: the campaigns save
    it beside each run log as ``STEM.scene.json`` (``scenarios.scene_record``:
    every body but the robot, its visual shapes and its links' poses, then
    their moves), and the executor never sees it; a log without one exports
    without `/cogskills/scene`.  Its first message, at the first stamp,
    holds every shape as a marker in `world` (namespace `scene`, numbered
    in the file's order, no lifetime, `text` the body's or link's name): a
    box as `CUBE` scaled by its extents, a cylinder as `CYLINDER` (its
    length along the marker's z), a sphere as `SPHERE`, a convex mesh (a
    stone's hull) as `TRIANGLE_LIST` of its facets in the marker's frame,
    wound outward; each later message, at the time a link moved by more
    than 1 mm or 1 mrad (a valve turning, an object carried), re-adds the
    markers of the links that moved, at their new poses.

    The two arrays are plottable value by value (`.data[0]` ... in
    Foxglove and PlotJuggler); their one `layout.dim` names the values in
    order (`approach,reach,manipulation`; `force_x,force_y,force_z`).  The
    current estimate is in the frame the robot reports it in (the valve
    world's: the valve frame), so it is numbers, not a vector of a frame.

    Poses are `(x, y, z, roll, pitch, yaw)` in the Z-Y-X convention (the
    rotation `Rz(yaw) Ry(pitch) Rx(roll)`), written as quaternions
    `(x, y, z, w)`.  The vehicle command `(surge, sway, heave, yaw rate)`
    is the twist's linear x, y, z and angular z, in the base link's frame;
    the end-effector command `(vx, vy, vz, roll rate)` is a twist in
    `world`: its linear part the commanded tool-tip velocity, its angular
    part the roll rate times the tool's own x axis (from `ee_pose`), so a
    tick without the end-effector pose publishes no such command.  A tick
    whose values for a topic are not all finite (a target not seen, a
    channel the run did not fill) publishes nothing on that topic.  Stamps
    are the robot's time, `round(t * 1e9)` ns, both in the headers and as
    the log (receive) time; events keep their own time, and the run message
    has the first stamp.

    The MCAP file has the `ros2` profile (what ROS 2's own MCAP storage
    writes, so `ros2 bag play`, `rosbags` and `cogskills register` read it):
    every channel is CDR-encoded with its `ros2msg` schema (the ROS 2 Jazzy
    definitions), the JSON topics are `std_msgs/msg/String` holding JSON
    text, and the meta and outcome are also the metadata record
    `cogskills.run`.  The rosbag2 bag is format version 8 with SQLite
    storage (as written by ROS 2 Iron and later), the same messages, and
    its metadata's `custom_data` names the writer (`cogskills.writer`).
    NaN becomes `null`
    in JSON.  The messages are built one tick at a time and streamed to
    the writer, so memory does not grow with the length of the log.
    Writing is atomic: the export is built beside `out` and moved into
    place only when complete (see the file-writing rule in the reliability
    page of the user guide).
    """
    fmt = str(format).strip().lower()
    if fmt not in EXPORT_FORMATS:
        raise ValidationError(f"format {format!r} is not known; choose one of {', '.join(EXPORT_FORMATS)}")
    from ..execution import RunLog

    _check_out(Path(out), fmt, overwrite)  # before any work
    if isinstance(log, RunLog):
        _check_log(log, "given")
        the_log = log
    elif isinstance(log, (str, os.PathLike)):
        the_log = read_run_log(log)
    else:
        raise ValidationError(f"log must be a RunLog or the path of a saved one, got {type(log).__name__}")
    names, model = _checked(the_log, joint_names, None if isinstance(log, RunLog) else log)
    the_scene = _scene(scene, None if isinstance(log, RunLog) else log)
    store = _typestore()
    counts = _Counts()
    path = Path(out)

    _place(path, fmt, overwrite, lambda p: _write(fmt, the_log, names, model, store, p, counts, the_scene))
    return counts.result(path, fmt)


def _names_and_model(log: RunLog, joint_names: Sequence[str] | None) -> tuple[list[str], RobotModel | None]:
    """The joint names of the export and the log's checked URDF (None without one)."""
    width = log.arrays()["joints"].shape[1]
    model = robot_model(log.meta, width)
    names = joint_names if joint_names is not None else log.meta.get("joint_names")
    if names is None:
        names = list(model.joint_names) if model is not None else [f"joint_{i + 1}" for i in range(width)]
    if not isinstance(names, (list, tuple)) or not all(isinstance(s, str) and s.strip() for s in names):
        raise ValidationError(f"joint_names must be {width} non-empty strings, got {names!r}")
    names = [s.strip() for s in names]
    if len(names) != width or len(set(names)) != width:
        raise ValidationError(
            f"joint_names must be {width} distinct names (one per logged joint), got {len(names)}: {', '.join(names)}"
        )
    if model is not None and names != list(model.joint_names):
        raise ValidationError(
            f"joint_names {', '.join(names)} are not the joints the log's URDF names for its positions "
            f"({', '.join(model.joint_names)}); leave them out, the log has them"
        )
    return names, model


def _checked(
    log: RunLog, joint_names: Sequence[str] | None, where: str | os.PathLike[str] | None
) -> tuple[list[str], RobotModel | None]:
    """:func:`_names_and_model`, a refused robot description naming the log it is in."""
    try:
        return _names_and_model(log, joint_names)
    except ValidationError as exc:
        if where is None or not str(exc).startswith("meta."):
            raise
        raise ValidationError(f"RUN_LOG {_stem(where)}: {exc}") from None


def _scene(scene: str | os.PathLike[str] | None, log: str | os.PathLike[str] | None) -> Scene | None:
    """The checked scene: the file given, else the one beside the log's stem, else none."""
    if scene is not None:
        if not Path(scene).is_file():
            raise ValidationError(f"scene {scene}: no such file; give the STEM.scene.json saved beside the run log")
        return read_scene(scene)
    if log is not None and scene_file(_stem(log)).is_file():
        return read_scene(scene_file(_stem(log)))
    return None


# one argument per part of the export (format, log, joints, model, types, path, counts, scene)
def _write(
    fmt: str,
    log: RunLog,
    names: list[str],
    model: RobotModel | None,
    store: Any,
    path: Path,
    counts: _Counts,
    scene: Scene | None = None,
) -> None:
    """Stream the log's messages into ``path`` (counted afresh in ``counts``)."""
    counts.messages.clear()
    counts.start_ns = counts.end_ns = None
    messages = _messages(log, store, names, model, scene)
    if fmt == "mcap":
        _write_mcap(messages, store, path, _clean({"meta": log.meta, "outcome": log.outcome}), counts)
    else:
        _write_rosbag2(messages, store, path, counts)


def _run_logs(folder: Path) -> list[Path]:
    """The stems of the run logs in ``folder`` (each ``STEM.json`` beside its ``STEM.npz``), by name."""
    return sorted(
        p.with_suffix("")
        for p in folder.iterdir()
        if p.suffix == ".json" and p.is_file() and not p.is_symlink() and p.with_suffix(".npz").is_file()
    )


# long only by its docstring (the code is 40 lines)
def export_runs(
    logs: str | os.PathLike[str],
    out: str | os.PathLike[str],
    format: str = "mcap",
    *,
    overwrite: bool = False,
) -> list[RunExport]:
    """Write every run log of a folder as one MCAP file each, ``OUT/STEM.mcap``, all or nothing.

    Parameters
    ----------
    logs : str or path-like
        A folder of run logs (``STEM.npz`` + ``STEM.json`` pairs, as
        ``cogskills run --logs DIR`` and the campaigns keep them); other
        files in it are left alone.
    out : str or path-like
        The folder to write the MCAP files into; created when missing.
    format : str
        ``"mcap"``, the only format of a folder export (a rosbag2 bag is a
        folder per log: export those one by one with :func:`export_run`).
    overwrite : bool
        Replace existing ``OUT/STEM.mcap`` files that cogskills wrote
        (as in :func:`export_run`); other files in ``out`` are kept.

    Returns
    -------
    list of RunExport
        One per log, in the order of the stems' names.

    Raises
    ------
    ValidationError
        When ``logs`` is not a folder or holds no run log, a log is refused
        (as by :func:`export_run`), or a destination may not be written.
        Every log and every destination is checked before the first file
        is written, and the files are built in a private folder beside
        ``out`` and moved in together, so nothing is left on error.
    OSError
        When writing fails part way (a full disk); nothing is left.

    Notes
    -----
    Each log is read twice (checked, then written), so memory holds one
    log at a time whatever the folder's size.
    """
    fmt = str(format).strip().lower()
    if fmt != "mcap":
        raise ValidationError(
            f"format {format!r}: a folder of run logs exports as MCAP files (one per log); "
            f"give --format mcap, or export each log to a rosbag2 bag by its stem"
        )
    folder = Path(logs)
    if not folder.is_dir():
        raise ValidationError(f"RUN_LOG {logs}: not a folder of run logs; give a folder or the stem of one log")
    stems = _run_logs(folder)
    if not stems:
        raise ValidationError(
            f"RUN_LOG {logs}: no run log in this folder (no STEM.json beside its STEM.npz); "
            f"give the folder `cogskills run --logs DIR` wrote"
        )
    dest = check_out_folder(out, "a folder of run logs exports")
    targets = [dest / f"{stem.name}.mcap" for stem in stems]
    for target in targets:  # before any work
        _check_out(target, fmt, overwrite)
    for stem in stems:  # every log (and its scene) checked before the first is written
        _checked(read_run_log(stem), None, stem)
        _scene(None, stem)
    store = _typestore()
    done: list[RunExport] = []
    with staged_mcaps(dest, overwrite) as work:
        for stem, target in zip(stems, targets):
            log = read_run_log(stem)
            names, model = _checked(log, None, stem)
            counts = _Counts()
            with writing(out, target.name):
                _write(fmt, log, names, model, store, work / target.name, counts, _scene(None, stem))
            done.append(counts.result(target, fmt))
    return done
