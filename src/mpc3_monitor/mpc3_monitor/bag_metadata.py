"""metadata.yaml of a rosbag2 (version 9, as rosbag2 of ROS 2 Jazzy and rosbags write it), built from counts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from io import StringIO
from pathlib import Path

from ruamel.yaml import YAML

from .recorder import BAG_VERSION


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    offered_qos_profiles: list[dict]  # version-9 form: list of mappings with lower-case policy names
    digest: str
    message_count: int
    serialization_format: str = "cdr"


def metadata_document(storage: str, files: Sequence[str], topics: Sequence[TopicSummary], start_ns: int,
                      end_ns: int, custom_data: Mapping[str, str] | None) -> dict:
    """The `rosbag2_bagfile_information` mapping; start/end are the first and last message timestamps."""
    count = sum(t.message_count for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    return {
        "rosbag2_bagfile_information": {
            "version": BAG_VERSION,
            "storage_identifier": storage,
            "relative_file_paths": list(files),
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": t.offered_qos_profiles,
                        "type_description_hash": t.digest,
                    },
                    "message_count": t.message_count,
                }
                for t in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {"path": f, "starting_time": {"nanoseconds_since_epoch": start}, "duration": {"nanoseconds": duration},
                 "message_count": count}
                for f in files
            ],
            "custom_data": dict(custom_data) if custom_data else None,
            "ros_distro": "rosbags",
        }
    }


def dump_yaml(document: Mapping) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump(dict(document), out)
    return out.getvalue()


def write_metadata(bag: Path, document: Mapping) -> Path:
    path = Path(bag) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(dump_yaml(document), encoding="utf-8")
    tmp.replace(path)
    return path
