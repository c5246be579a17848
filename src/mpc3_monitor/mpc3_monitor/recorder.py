"""rosbag2 writer on top of rosbags: raw CDR in, MCAP or sqlite3 out, flushed at an interval (no rclpy here).

Crash safety: `flush()` ends the pending MCAP chunk (rosbags buffers up to 1 MiB per chunk in memory) and
fsyncs the file, or commits the sqlite3 transaction, so a SIGKILL loses at most what came after the last flush.
A sidecar file (SIDECAR_NAME) written at open and on every new topic keeps what the storage file lacks
(custom data, type hashes), so `repair` can rebuild metadata.yaml of a bag that was never closed.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as dist_version
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

BAG_VERSION = 9  # the metadata version rosbag2 of ROS 2 Jazzy writes
SIDECAR_NAME = "mpc3_recording.json"
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


class RecorderError(RuntimeError):
    """The bag cannot be created or written."""


class BagExistsError(RecorderError):
    """The target bag path exists already: a bag is never overwritten."""


@dataclass(frozen=True)
class TopicRecord:
    """What the sidecar keeps of one recorded topic."""

    name: str
    msgtype: str
    digest: str
    offered_qos_profiles: list[dict]


def jazzy_typestore() -> Typestore:
    return get_typestore(Stores.ROS2_JAZZY)


def package_version(dist: str) -> str:
    try:
        return dist_version(dist)
    except PackageNotFoundError:
        return "unknown"


def environment_custom_data() -> dict[str, str]:
    """Versions of the tools that wrote the bag (for the bag's custom data)."""
    return {
        "mpc3.python_version": sys.version.split()[0],
        "mpc3.rosbags_version": package_version("rosbags"),
    }


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or "run"


def default_bag_path(runs_dir: str | os.PathLike[str], scenario: str, now: datetime | None = None) -> Path:
    """`<runs_dir>/<YYYYmmdd-HHMMSS>_<scenario>`, with `_2`, `_3` .. appended while that path is taken."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    base = Path(runs_dir) / f"{stamp}_{_safe_name(scenario)}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}_{n}")
    return candidate


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json_atomically(path: Path, data: Mapping) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as f:
        json.dump(data, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)
    _fsync_dir(path.parent)


class LogClock:
    """Log times for a bag recorded on sim time: the clock's time, shifted so that they only ever increase.

    A sim reset, or a sim started again while the monitor records, sends /clock back to 0; logged as it is, the
    second run's messages would interleave with the first's in any reader (readers order a bag by log time).
    Shifted, the runs follow each other in the bag as they were recorded, and each message keeps its own stamp.
    Each log time is at least 1 ns after the one before it, so the order of the messages is the order received.
    """

    def __init__(self) -> None:
        self.offset_ns = 0      # added to the clock since it last went back
        self.last_clock_ns: int | None = None
        self.last_ns: int | None = None

    def __call__(self, clock_ns: int) -> int:
        if self.last_clock_ns is not None and self.last_ns is not None and clock_ns < self.last_clock_ns:
            self.offset_ns = self.last_ns - clock_ns        # the clock went back: carry on from the last log time
        self.last_clock_ns = clock_ns
        log = clock_ns + self.offset_ns
        if self.last_ns is not None and log <= self.last_ns:
            log = self.last_ns + 1
        self.last_ns = log
        return log


class BagRecorder:
    """One rosbag2 being written. add_topic() once per topic, then write() raw serialized messages."""

    def __init__(self, path: str | os.PathLike[str], storage: str = "mcap",
                 custom_data: Mapping[str, str] | None = None, typestore: Typestore | None = None):
        if storage not in STORAGES:
            raise RecorderError(f"storage must be one of {sorted(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise BagExistsError(f"{self.path} exists already, not overwriting")
        self.storage = storage
        self.typestore = typestore or jazzy_typestore()
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._topics: list[TopicRecord] = []
        self.counts: dict[str, int] = {}
        self._unflushed = 0
        self.flushed_count = 0  # messages durable on disk (written before the last flush)

    # -- life cycle -------------------------------------------------------------------------------------------
    def open(self) -> BagRecorder:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[self.storage])
        try:
            writer.open()
        except Exception as exc:  # WriterError or OSError
            raise BagExistsError(str(exc)) if self.path.exists() else RecorderError(str(exc)) from exc
        for key, value in self.custom_data.items():
            writer.set_custom_data(key, value)
        self._writer = writer
        self._write_sidecar()
        self.flush()
        return self

    def set_custom_data(self, values: Mapping[str, str]) -> None:
        """Add or change custom data of the open bag (metadata.yaml at close; the sidecar for repair at once)."""
        writer = self._require_open()
        for key, value in values.items():
            self.custom_data[str(key)] = str(value)
            writer.set_custom_data(str(key), str(value))
        self._write_sidecar()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    @property
    def storage_file(self) -> Path:
        return self.path / f"{self.path.name}.{'mcap' if self.storage == 'mcap' else 'db3'}"

    def close(self) -> None:
        """Write the summary/index and metadata.yaml; the bag is then complete."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
            _fsync_dir(self.path)

    def __enter__(self) -> BagRecorder:
        return self.open() if not self.is_open else self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- topics and messages ----------------------------------------------------------------------------------
    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  msgdef: str | None = None, digest: str | None = None) -> None:
        """Register a topic; the message definition and RIHS01 hash come from the typestore unless given."""
        writer = self._require_open()
        if topic in self._connections:
            raise RecorderError(f"topic {topic} is recorded already")
        if (msgdef is None or digest is None) and msgtype not in self.typestore.fielddefs:
            raise RecorderError(f"no message definition for {msgtype} (topic {topic})")
        conn = writer.add_connection(topic, msgtype, typestore=self.typestore, msgdef=msgdef, rihs01=digest,
                                     offered_qos_profiles=list(offered_qos))
        self._connections[topic] = conn
        self.counts[topic] = 0
        self._topics.append(TopicRecord(topic, msgtype, conn.digest, dump_qos_v9(list(offered_qos))))
        self._write_sidecar()

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        writer = self._require_open()
        conn = self._connections.get(topic)
        if conn is None:
            raise RecorderError(f"topic {topic} was not added")
        writer.write(conn, int(timestamp_ns), data)
        self.counts[topic] += 1
        self._unflushed += 1

    def flush(self) -> None:
        """Make everything written so far durable: end the MCAP chunk and fsync, or commit sqlite3."""
        writer = self._require_open()
        storage = writer.storage
        if self.storage == "mcap":
            if self._unflushed:
                storage.close_chunk()  # type: ignore[union-attr]
            storage.bio.flush()  # type: ignore[union-attr]
            os.fsync(storage.bio.fileno())  # type: ignore[union-attr]
        else:
            storage.conn.commit()  # type: ignore[union-attr]
        self._unflushed = 0
        self.flushed_count = self.message_count

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise RecorderError(f"bag {self.path} is not open")
        return self._writer

    def _write_sidecar(self) -> None:
        write_json_atomically(self.path / SIDECAR_NAME, {
            "version": BAG_VERSION,
            "storage": self.storage,
            "custom_data": self.custom_data,
            "topics": [t.__dict__ for t in self._topics],
        })


def read_sidecar(bag: str | os.PathLike[str]) -> dict:
    """The sidecar of a bag, or an empty description when it has none (a bag not written by BagRecorder) or it
    is unreadable (torn or overwritten): the storage file alone still gives the topics and counts."""
    path = Path(bag) / SIDECAR_NAME
    empty: dict = {"custom_data": {}, "topics": []}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):           # missing, unreadable, not UTF-8, not JSON
        return empty
    if not isinstance(data, dict) or not isinstance(data.get("custom_data", {}), dict) \
            or not isinstance(data.get("topics", []), list):
        return empty
    return data
