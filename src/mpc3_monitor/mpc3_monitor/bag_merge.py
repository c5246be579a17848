"""One bag from the parts a run was recorded in (a monitor restarted mid-run writes a new part): every message of
every part, in the order of the parts, and the custom data of all of them (a later part's value wins)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from .recorder import BAG_VERSION, jazzy_typestore
from .repair import bag_is_readable, repair_bag


class MergeError(RuntimeError):
    """No parts to merge, or an output that exists already (a part that cannot be repaired raises RepairError)."""


def merge_bags(parts: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str], storage: str = "mcap") -> int:
    """Write every message of `parts` (repaired first where a recorder was killed) into the new bag `out`; the
    number of messages written. A topic keeps the type, QoS and definition of the first part that has it."""
    out = Path(out)
    if out.exists():
        raise MergeError(f"{out} exists already, not overwriting")
    if not parts:
        raise MergeError("no parts to merge")
    for part in parts:
        if not bag_is_readable(Path(part)):
            repair_bag(part)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    written = 0
    store = jazzy_typestore()
    with Writer(out, version=BAG_VERSION, storage_plugin=plugin) as writer:
        connections = {}
        custom: dict[str, str] = {}
        for part in parts:
            with Reader(part) as reader:
                custom.update(reader.storage.metadata.custom or {})   # type: ignore[union-attr]
                for conn in reader.connections:
                    if conn.topic not in connections:
                        known = bool(conn.msgdef.data and conn.digest)
                        connections[conn.topic] = writer.add_connection(
                            conn.topic, conn.msgtype, typestore=store, msgdef=conn.msgdef.data if known else None,
                            rihs01=conn.digest if known else None,
                            serialization_format=conn.ext.serialization_format,
                            offered_qos_profiles=conn.ext.offered_qos_profiles)
                for conn, timestamp, data in reader.messages():
                    writer.write(connections[conn.topic], timestamp, data)
                    written += 1
        for key, value in custom.items():
            writer.set_custom_data(key, value)
    return written
