"""BagRecorder: raw CDR in, a rosbag2 out; rosbags and mcap_ros2 read back counts, contents, QoS, custom data."""

from __future__ import annotations

import itertools
from datetime import datetime

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mpc3_monitor.mcap_scan import scan_mcap
from mpc3_monitor.recorder import SIDECAR_NAME, BagExistsError, BagRecorder, default_bag_path, read_sidecar

TS = get_typestore(Stores.ROS2_JAZZY)
Float64 = TS.types["std_msgs/msg/Float64"]
String = TS.types["std_msgs/msg/String"]
JointState = TS.types["sensor_msgs/msg/JointState"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]

INF = QosTime(9223372036, 854775807)
RELIABLE_VOLATILE = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE, INF, INF,
                        QosLiveliness.AUTOMATIC, INF, False)
LATCHED = RELIABLE_VOLATILE._replace(durability=QosDurability.TRANSIENT_LOCAL)


def joint_state(k: int) -> object:
    import numpy as np

    return JointState(header=Header(stamp=Time(sec=k // 100, nanosec=(k % 100) * 10_000_000), frame_id=""),
                      name=["track_a", "track_b", "track_c"], position=np.array([k, 2.0 * k, 3.0 * k]),
                      velocity=np.array([0.1 * k, 0.2, 0.3]), effort=np.array([], dtype=np.float64))


def record_sample(path, storage: str, n: int = 50) -> BagRecorder:
    rec = BagRecorder(path, storage=storage, custom_data={"mpc3.scenario": "unit", "mpc3.orientation_deg": "30.0"})
    rec.open()
    rec.add_topic("/robot_description", "std_msgs/msg/String", [LATCHED])
    rec.add_topic("/mpc3/motor/command", "std_msgs/msg/Float64", [RELIABLE_VOLATILE])
    rec.add_topic("/joint_states", "sensor_msgs/msg/JointState", [RELIABLE_VOLATILE, RELIABLE_VOLATILE])
    rec.write("/robot_description", 0, TS.serialize_cdr(String(data="<robot name='mpc3'/>"), String.__msgtype__))
    for k in range(n):
        t = 1_000_000 + k * 4_166_667
        rec.write("/joint_states", t, TS.serialize_cdr(joint_state(k), JointState.__msgtype__))
        if k % 10 == 0:
            rec.write("/mpc3/motor/command", t, TS.serialize_cdr(Float64(data=0.5 * k), Float64.__msgtype__))
        if k % 7 == 0:
            rec.flush()
    rec.close()
    return rec


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_rosbags_reads_counts_contents_qos_and_custom_data(tmp_path, storage):
    bag = tmp_path / "bag"
    rec = record_sample(bag, storage)
    assert rec.counts == {"/robot_description": 1, "/mpc3/motor/command": 5, "/joint_states": 50}
    with Reader(bag) as reader:
        assert reader.message_count == 56
        topics = reader.topics
        assert {t: info.msgcount for t, info in topics.items()} == rec.counts
        assert topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        conn = {c.topic: c for c in reader.connections}
        assert conn["/robot_description"].ext.offered_qos_profiles == [LATCHED]
        assert conn["/joint_states"].ext.offered_qos_profiles == [RELIABLE_VOLATILE, RELIABLE_VOLATILE]
        assert conn["/joint_states"].digest == TS.hash_rihs01("sensor_msgs/msg/JointState")
        assert reader.storage.metadata.custom["mpc3.scenario"] == "unit"
        assert reader.storage.metadata.custom["mpc3.orientation_deg"] == "30.0"
        positions, commands = [], []
        for c, t, raw in reader.messages():
            msg = TS.deserialize_cdr(raw, c.msgtype)
            if c.topic == "/joint_states":
                positions.append((t, list(msg.position)))
            elif c.topic == "/mpc3/motor/command":
                commands.append(msg.data)
            else:
                assert msg.data == "<robot name='mpc3'/>"
        assert [p for _, p in positions] == [[k, 2.0 * k, 3.0 * k] for k in range(50)]
        assert [t for t, _ in positions] == [1_000_000 + k * 4_166_667 for k in range(50)]
        assert commands == [0.5 * k for k in range(0, 50, 10)]
        assert reader.start_time == 0


def test_mcap_ros2_decodes_the_bag(tmp_path):
    bag = tmp_path / "bag"
    record_sample(bag, "mcap")
    with (bag / "bag.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 56
        seen: dict[str, list] = {}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((message.log_time, decoded))
        assert "offered_qos_profiles" in channel.metadata
    assert [list(m.position) for _, m in seen["/joint_states"]] == [[k, 2.0 * k, 3.0 * k] for k in range(50)]
    assert [m.name for _, m in seen["/joint_states"]][3] == ["track_a", "track_b", "track_c"]
    assert [m.data for _, m in seen["/mpc3/motor/command"]] == [0.0, 5.0, 10.0, 15.0, 20.0]
    assert seen["/robot_description"][0][1].data == "<robot name='mpc3'/>"


def test_flush_makes_messages_durable_before_close(tmp_path):
    bag = tmp_path / "bag"
    rec = BagRecorder(bag, storage="mcap")
    rec.open()
    rec.add_topic("/x", "std_msgs/msg/Float64", [RELIABLE_VOLATILE])
    for k in range(20):
        rec.write("/x", k, TS.serialize_cdr(Float64(data=float(k)), Float64.__msgtype__))
    assert len(scan_mcap(rec.storage_file).messages) == 0  # still in the writer's pending chunk
    rec.flush()
    scan = scan_mcap(rec.storage_file)
    assert not scan.complete
    assert [TS.deserialize_cdr(m.data, "std_msgs/msg/Float64").data for m in scan.messages] == [float(k)
                                                                                                for k in range(20)]
    rec.write("/x", 99, TS.serialize_cdr(Float64(data=99.0), Float64.__msgtype__))
    assert len(scan_mcap(rec.storage_file).messages) == 20
    rec.close()
    assert scan_mcap(rec.storage_file).complete


def test_sidecar_keeps_custom_data_and_topics(tmp_path):
    bag = tmp_path / "bag"
    rec = BagRecorder(bag, storage="sqlite3", custom_data={"mpc3.drivetrain": "ood3"})
    rec.open()
    rec.add_topic("/x", "std_msgs/msg/Float64", [LATCHED])
    side = read_sidecar(bag)
    assert (bag / SIDECAR_NAME).is_file()
    assert side["custom_data"] == {"mpc3.drivetrain": "ood3"}
    assert side["topics"][0]["name"] == "/x"
    assert side["topics"][0]["offered_qos_profiles"][0]["durability"] == "transient_local"
    rec.close()


def test_never_overwrites(tmp_path):
    bag = tmp_path / "bag"
    record_sample(bag, "mcap", n=3)
    before = (bag / "bag.mcap").read_bytes()
    with pytest.raises(BagExistsError):
        BagRecorder(bag)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagExistsError):
        BagRecorder(tmp_path / "empty")
    assert (bag / "bag.mcap").read_bytes() == before


def test_default_bag_path_adds_a_suffix_when_taken(tmp_path):
    now = datetime(2026, 1, 2, 3, 4, 5)
    first = default_bag_path(tmp_path, "paper mu/30", now)
    assert first == tmp_path / "20260102-030405_paper_mu_30"
    first.mkdir()
    second = default_bag_path(tmp_path, "paper mu/30", now)
    assert second.name == "20260102-030405_paper_mu_30_2"
    second.mkdir()
    assert default_bag_path(tmp_path, "paper mu/30", now).name.endswith("_3")


def test_unknown_type_and_unknown_topic_are_refused(tmp_path):
    from mpc3_monitor.recorder import RecorderError

    rec = BagRecorder(tmp_path / "bag")
    rec.open()
    with pytest.raises(RecorderError):
        rec.add_topic("/y", "nosuch_msgs/msg/Thing")
    with pytest.raises(RecorderError):
        rec.write("/not_added", 0, b"\x00\x01\x00\x00")
    rec.close()


def test_log_times_only_increase_over_a_clock_that_goes_back():
    """A sim reset or restarted sends the clock back to 0: the log times carry on after the last one, so that the
    second run follows the first in the bag; messages at the same clock time keep the order received."""
    from mpc3_monitor.recorder import LogClock

    clock = LogClock()
    logs = [clock(t) for t in (0, 10, 10, 20, 5, 5, 15, 30)]
    assert logs[:4] == [0, 10, 11, 20]
    assert logs[4:] == [21, 22, 30, 45]      # back to 5: carried on from 20, then the clock's own steps
    assert all(b > a for a, b in itertools.pairwise(logs))
