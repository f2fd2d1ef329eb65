"""The writers of an export: an MCAP file, a rosbag2 bag, and the rule for replacing one.

The messages stream from :func:`._export_messages.messages` into the
writer; an existing destination is replaced only when it is what these
writers write (an MCAP file whose header names cogskills, a rosbag2 bag
whose metadata does), and the export is built beside it and moved into
place (:mod:`cogskills._atomic`).
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..validation import ValidationError
from ._export_topics import EXPORT_TOPICS, JSON, STRING, Counts

__all__ = ["check_out", "is_our_bag", "is_our_mcap", "place", "typestore", "write_mcap", "write_rosbag2"]

#: the key of a bag's ``custom_data`` naming its writer
_BAG_MARK = "cogskills.writer"

#: topics a late subscriber must still get (ROS 2 publishes them transient-local)
_LATCHED = ("/robot_description", "/tf_static")


def _latched_qos() -> list[Any]:
    """The offered QoS of a latched topic: reliable, transient local, keep last 1."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL,
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )
    ]


def typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


# ---------------------------------------------------------------- writers
def write_mcap(
    messages: Iterable[tuple[int, str, Any]],
    store: Any,
    path: Path,
    run_doc: dict[str, Any],
    counts: Counts,
    *,
    topics: Mapping[str, str] = EXPORT_TOPICS,
    record: str = "cogskills.run",
) -> None:
    """Stream ``messages`` into the MCAP file ``path``: the ``ros2`` profile, CDR, one metadata ``record``.

    ``topics`` maps each topic to its message type (``"json"``: JSON text in
    a ``std_msgs/msg/String``); ``run_doc`` is the metadata record's content.
    """
    from mcap.writer import CompressionType, Writer
    from rosbags.rosbag2.metadata import dump_qos_v8

    from .. import __version__

    String = store.types["std_msgs/msg/String"]
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library=f"cogskills {__version__}")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for ns, topic, msg in messages:
            typ = topics[topic]
            wire = STRING if typ == JSON else typ
            if topic not in channels:  # registered with the topic's first message
                if wire not in schemas:
                    msgdef, _ = store.generate_msgdef(wire, ros_version=2)
                    schemas[wire] = w.register_schema(name=wire, encoding="ros2msg", data=msgdef.encode())
                qos = {"offered_qos_profiles": dump_qos_v8(_latched_qos())} if topic in _LATCHED else {}
                channels[topic] = w.register_channel(
                    topic=topic, message_encoding="cdr", schema_id=schemas[wire], metadata=qos
                )
            if typ == JSON:
                msg = String(data=json.dumps(msg, allow_nan=False))
            data = bytes(store.serialize_cdr(msg, wire))
            seq = counts.add(topic, ns)
            w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns, data=data, sequence=seq)
        w.add_metadata(name=record, data={k: json.dumps(v, allow_nan=False) for k, v in run_doc.items()})
        w.finish()  # type: ignore[no-untyped-call]


def write_rosbag2(messages: Iterable[tuple[int, str, Any]], store: Any, path: Path, counts: Counts) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .. import __version__

    String = store.types[STRING]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        w.set_custom_data(_BAG_MARK, f"cogskills {__version__}")
        conns = {}
        for ns, topic, msg in messages:
            typ = EXPORT_TOPICS[topic]
            wire = STRING if typ == JSON else typ
            if topic not in conns:  # added with the topic's first message
                qos = _latched_qos() if topic in _LATCHED else []
                conns[topic] = w.add_connection(topic, wire, typestore=store, offered_qos_profiles=qos)
            if typ == JSON:
                msg = String(data=json.dumps(msg, allow_nan=False))
            w.write(conns[topic], ns, store.serialize_cdr(msg, wire))
            counts.add(topic, ns)


def is_our_mcap(path: Path) -> bool:
    """An MCAP file that cogskills wrote (its header names the library) and that reads."""
    from mcap.reader import make_reader

    if not path.is_file() or path.is_symlink():
        return False
    try:
        with open(path, "rb") as fh:
            return str(make_reader(fh).get_header().library).startswith("cogskills")
    except Exception:  # anything that does not read as MCAP is not ours
        return False


def is_our_bag(path: Path) -> bool:
    """A rosbag2 bag that cogskills wrote: its metadata names cogskills and it holds only the bag's files."""
    from ruamel.yaml import YAML

    meta = path / "metadata.yaml"
    if not path.is_dir() or path.is_symlink() or not meta.is_file() or meta.is_symlink():
        return False
    try:
        info = YAML(typ="safe", pure=True).load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        files = {str(f) for f in info["relative_file_paths"]}
        ours = str((info.get("custom_data") or {}).get(_BAG_MARK, "")).startswith("cogskills")
    except Exception:  # metadata that does not parse as a bag's is not ours
        return False
    allowed = {"metadata.yaml"} | {f + sfx for f in files for sfx in ("", "-wal", "-shm", "-journal")}
    return ours and all(p.name in allowed and p.is_file() and not p.is_symlink() for p in path.iterdir())


def check_out(out: Path, fmt: str, overwrite: bool) -> None:
    """Refuse, before any work, an ``out`` that may not be replaced or whose nearest folder cannot be written."""
    if out.is_symlink():
        raise ValidationError(f"OUT {out} is a symbolic link; give the path of the file itself")
    if out.exists():
        if not overwrite:
            raise ValidationError(f"OUT {out} exists; remove it, choose another path or pass overwrite=True (--force)")
        if fmt == "mcap" and out.is_dir():
            raise ValidationError(f"OUT {out} is a directory; an MCAP export is one file, give a file path")
        ours = is_our_mcap(out) if fmt == "mcap" else is_our_bag(out)
        if not ours:
            what = "an MCAP file cogskills wrote" if fmt == "mcap" else "a rosbag2 bag cogskills wrote"
            raise ValidationError(f"OUT {out} exists and is not {what}; not replacing it (remove it yourself)")
    parent = out.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ValidationError(
            f"OUT {out}: cannot write there ({parent} is not a writable folder); choose a writable path"
        )


def place(out: Path, fmt: str, overwrite: bool, write: Callable[[Path], None]) -> None:
    """Write the export beside ``out`` and move it into place (see `cogskills._atomic`)."""
    from .._atomic import atomic_path, staged_dir

    check_out(out, fmt, overwrite)

    def failed(exc: OSError | sqlite3.Error) -> OSError:
        # a full disk, a failing device: not the input's fault (exit 1)
        text = str(exc).strip()
        reason = getattr(exc, "strerror", None) or (text.splitlines()[0] if text else type(exc).__name__)
        return OSError(
            f"OUT {out}: writing failed ({reason}); nothing was left at OUT; free some space or choose another path"
        )

    if fmt == "mcap":
        with atomic_path(
            out, overwrite=overwrite, is_ours=is_our_mcap, flag="OUT", what="an MCAP file cogskills wrote"
        ) as part:
            try:
                write(part)
            except (OSError, sqlite3.Error) as exc:
                raise failed(exc) from exc
    else:
        with staged_dir(
            out,
            overwrite=overwrite,
            is_ours=is_our_bag,
            flag="OUT",
            what="a rosbag2 bag cogskills wrote",
            create=False,
        ) as part:
            try:
                write(part)
            except (OSError, sqlite3.Error) as exc:
                raise failed(exc) from exc


def check_out_folder(out: Any, exports: str) -> Path:
    """The folder ``out`` that a one-file-each export writes into; refuse a file or a symbolic link.

    ``exports`` completes the message, e.g. ``"demonstrations export"``."""
    dest = Path(out)
    if dest.exists() and not dest.is_dir():
        raise ValidationError(f"OUT {out} is a file; {exports} into a folder, give a folder path")
    if dest.is_symlink():
        raise ValidationError(f"OUT {out} is a symbolic link; give the path of the folder itself")
    return dest


@contextmanager
def staged_mcaps(dest: Path, overwrite: bool) -> Iterator[Path]:
    """A staging folder for MCAP files moved into ``dest`` together (see `cogskills._atomic`)."""
    from .._atomic import staged_dir

    with staged_dir(
        dest, overwrite=overwrite, is_ours=is_our_mcap, merge=True, flag="OUT", what="an MCAP file cogskills wrote"
    ) as work:
        yield work


@contextmanager
def writing(out: Any, name: str) -> Iterator[None]:
    """Turn a failure to write file ``name`` of a folder export (a full disk, a failing device: not
    the input's fault, exit 1) into one ``OSError`` naming it; the staging folder leaves nothing."""
    try:
        yield
    except (OSError, sqlite3.Error) as exc:
        reason = getattr(exc, "strerror", None) or type(exc).__name__
        raise OSError(
            f"OUT {out}: writing {name} failed ({reason}); nothing was left at OUT; "
            f"free some space or choose another path"
        ) from exc
