"""`ros2 run mpc3_monitor repair BAG [BAG ...]`: make a bag that was never closed (SIGKILL, crash) readable.

MCAP: every intact chunk of the storage file is re-read and written to a new, complete MCAP file (summary,
indexes, footer); the original is kept next to it as `<file>.mcap.orig`. sqlite3: the committed rows are what
survived; the database is checked and left as is. Both: metadata.yaml is rebuilt from the storage file(s)
(topics, types, QoS, counts, start, duration) plus the custom data and type hashes of the recorder's sidecar.
"""

from __future__ import annotations

import os
import sqlite3
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from mpc3_common.cli import EXIT_OK, EXIT_USAGE, ArgumentParser, cli_main, one_line

from .bag_metadata import TopicSummary, dump_yaml, metadata_document, write_metadata
from .mcap_scan import NotMcapError, ScanResult, scan_mcap
from .recorder import jazzy_typestore, read_sidecar


class RepairError(RuntimeError):
    pass


@dataclass
class RepairReport:
    bag: Path
    storage: str = ""
    action: str = ""  # "complete" (nothing to do) or "repaired"
    counts: dict[str, int] = field(default_factory=dict)
    originals: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


@dataclass
class _TopicAcc:
    msgtype: str
    qos: list[dict]
    count: int = 0


def _normalise_qos(text: str) -> list[dict]:
    return dump_qos_v9(parse_qos(text)) if text else []


def bag_is_readable(bag: Path) -> bool:
    if not (bag / "metadata.yaml").is_file():
        return False
    try:
        with Reader(bag) as reader:
            _ = reader.message_count
        return True
    except Exception:  # any reader failure means: not readable as it is
        return False


def _digests(sidecar: dict, topics: dict[str, _TopicAcc]) -> dict[str, str]:
    known = {t["name"]: str(t.get("digest", "")) for t in sidecar.get("topics", [])
             if isinstance(t, dict) and isinstance(t.get("name"), str)}
    store = jazzy_typestore()
    out: dict[str, str] = {}
    for name, acc in topics.items():
        digest = known.get(name, "")
        if not digest and acc.msgtype in store.fielddefs:
            digest = store.hash_rihs01(acc.msgtype)
        out[name] = digest
    return out


def _rewrite_mcap(scan: ScanResult, target: Path, serialized_metadata: str) -> None:
    tmp = target.with_name(target.name + ".tmp")
    with tmp.open("wb") as stream:
        writer = McapFileWriter(stream, compression=CompressionType.NONE)
        writer.start(profile=scan.profile or "ros2", library="mpc3_monitor repair")
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in sorted(scan.schemas.items())}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                    c.metadata)
                       for cid, c in sorted(scan.channels.items())}
        for m in scan.messages:
            if m.channel_id in channel_ids:
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        writer.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata})
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    tmp.replace(target)


def _repair_mcap(bag: Path, files: list[Path], report: RepairReport, sidecar: dict) -> dict:
    topics: dict[str, _TopicAcc] = {}
    start, end = 2**63 - 1, 0
    plans: list[tuple[Path, ScanResult]] = []
    for path in files:
        orig = path.with_name(path.name + ".orig")
        source = orig if orig.exists() else path  # an .orig left by an interrupted repair is the source
        scan = scan_mcap(source)
        if not scan.complete:
            report.notes.append(f"{source.name}: kept {scan.valid_bytes} of {scan.file_size} bytes "
                                f"({scan.stop_reason})")
            plans.append((path, scan))
        counts: Counter[int] = Counter()
        for m in scan.messages:
            if m.channel_id in scan.channels:
                counts[m.channel_id] += 1
                start, end = min(start, m.log_time), max(end, m.log_time)
        for cid, ch in scan.channels.items():  # a topic without a message still belongs in metadata
            schema = scan.schemas.get(ch.schema_id)
            acc = topics.setdefault(ch.topic, _TopicAcc(schema.name if schema else "",
                                                        _normalise_qos(ch.metadata.get("offered_qos_profiles", ""))))
            acc.count += counts[cid]
    document = _document(bag, "mcap", [f.name for f in files], topics, start, end, sidecar)
    info_text = dump_yaml(document["rosbag2_bagfile_information"]).strip()
    for path, scan in plans:
        orig = path.with_name(path.name + ".orig")
        if not orig.exists():
            path.replace(orig)
        _rewrite_mcap(scan, path, info_text)
        report.originals.append(orig)
    report.counts = {name: acc.count for name, acc in topics.items()}
    return document


def _repair_sqlite3(bag: Path, files: list[Path], report: RepairReport, sidecar: dict) -> dict:
    topics: dict[str, _TopicAcc] = {}
    start, end = 2**63 - 1, 0
    for path in files:
        conn = sqlite3.connect(f"file:{path}", uri=True)  # opening rolls back a torn transaction (hot journal)
        try:
            check = conn.execute("PRAGMA integrity_check").fetchone()[0]
            if check != "ok":
                raise RepairError(f"{path}: sqlite3 integrity check failed: {check}")
            names = {tid: (name, msgtype, qos) for tid, name, msgtype, qos in
                     conn.execute("SELECT id, name, type, offered_qos_profiles FROM topics")}
            for name, msgtype, qos in names.values():
                topics.setdefault(name, _TopicAcc(msgtype, _normalise_qos(qos)))
            for tid, count, t0, t1 in conn.execute(
                    "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id"):
                if tid in names:
                    topics[names[tid][0]].count += count
                    start, end = min(start, t0), max(end, t1)
        finally:
            conn.close()
    report.counts = {name: acc.count for name, acc in topics.items()}
    return _document(bag, "sqlite3", [f.name for f in files], topics, start, end, sidecar)


def _document(bag: Path, storage: str, files: list[str], topics: dict[str, _TopicAcc], start: int, end: int,
              sidecar: dict) -> dict:
    digests = _digests(sidecar, topics)
    summaries = [TopicSummary(name, acc.msgtype, acc.qos, digests[name], acc.count) for name, acc in topics.items()]
    custom = {str(k): str(v) for k, v in sidecar.get("custom_data", {}).items()}
    return metadata_document(storage, files, summaries, start, end, custom or None)


def repair_bag(bag: str | os.PathLike[str]) -> RepairReport:
    """Make `bag` readable by rosbags, ros2 bag and mcap readers; a complete bag is left untouched."""
    bag = Path(bag)
    report = RepairReport(bag)
    if not bag.is_dir():
        raise RepairError(f"{bag}: not a bag directory")
    if bag_is_readable(bag):
        report.action = "complete"
        with Reader(bag) as reader:
            report.storage = "sqlite3" if any(bag.glob("*.db3")) else "mcap"
            report.counts = {c.topic: c.msgcount for c in reader.connections}
        return report
    mcaps = sorted(p for p in bag.glob("*.mcap"))
    mcaps += sorted(p.with_suffix("") for p in bag.glob("*.mcap.orig") if not p.with_suffix("").exists())
    dbs = sorted(bag.glob("*.db3"))
    if mcaps and dbs:
        raise RepairError(f"{bag}: both .mcap and .db3 files, cannot tell which is the bag")
    if not mcaps and not dbs:
        raise RepairError(f"{bag}: no storage file (*.mcap or *.db3)")
    sidecar = read_sidecar(bag)
    try:
        if mcaps:
            report.storage = "mcap"
            document = _repair_mcap(bag, sorted(set(mcaps)), report, sidecar)
        else:
            report.storage = "sqlite3"
            document = _repair_sqlite3(bag, dbs, report, sidecar)
    except NotMcapError as exc:
        raise RepairError(f"{exc}: nothing to recover") from None
    except sqlite3.Error as exc:
        raise RepairError(f"{bag}: the sqlite3 storage cannot be read ({exc}): nothing to recover") from None
    write_metadata(bag, document)
    report.action = "repaired"
    return report


@cli_main("repair")
def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(prog="repair", description=__doc__.splitlines()[0])
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories")
    args = parser.parse_args(argv)
    status = EXIT_OK
    for bag in args.bags:
        try:
            report = repair_bag(bag)
        except RepairError as exc:
            print(f"repair: error: {one_line(exc)}", file=sys.stderr)
            status = EXIT_USAGE
            continue
        print(f"{bag}: {report.action} ({report.storage}), {report.message_count} messages "
              f"in {len(report.counts)} topics")
        for note in report.notes:
            print(f"  {note}")
        for orig in report.originals:
            print(f"  original kept as {orig}")
    return status


if __name__ == "__main__":
    sys.exit(main())
