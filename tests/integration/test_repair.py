"""repair: a bag whose writer was SIGKILLed after some flushes is readable again, with every flushed message."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mpc3_monitor.repair import main as repair_main
from mpc3_monitor.repair import repair_bag

REPO = Path(__file__).resolve().parents[2]
TS = get_typestore(Stores.ROS2_JAZZY)

# Writes batches of 40 messages on /x (Float64 data = index) and 1 on /latched per batch, flushes after
# each batch (prints the flushed count), writes UNFLUSHED more messages and then waits to be killed.
WRITER = textwrap.dedent("""
    import sys, time
    from mpc3_monitor.recorder import BagRecorder
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    F, S = ts.types["std_msgs/msg/Float64"], ts.types["std_msgs/msg/String"]
    inf = QosTime(9223372036, 854775807)
    qos = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, inf, inf,
              QosLiveliness.AUTOMATIC, inf, False)
    bag, storage, batches, unflushed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    rec = BagRecorder(bag, storage=storage, custom_data={"mpc3.scenario": "killed"}).open()
    rec.add_topic("/x", "std_msgs/msg/Float64", [qos])
    rec.add_topic("/latched", "std_msgs/msg/String", [qos])
    k = 0
    for b in range(batches):
        for _ in range(40):
            rec.write("/x", 1000 + k, ts.serialize_cdr(F(data=float(k)), F.__msgtype__)); k += 1
        rec.write("/latched", 1000 + k, ts.serialize_cdr(S(data=f"batch {b}"), S.__msgtype__))
        rec.flush()
        print("flushed", k, flush=True)
    for _ in range(unflushed):
        rec.write("/x", 1000 + k, ts.serialize_cdr(F(data=float(k)), F.__msgtype__)); k += 1
    print("written", k, flush=True)
    time.sleep(600)
""")


def killed_bag(tmp_path: Path, storage: str, batches: int = 3, unflushed: int = 25) -> tuple[Path, int]:
    """Run the writer, SIGKILL it once it has written everything; returns (bag, /x messages flushed)."""
    bag = tmp_path / "bag"
    from conftest import SOURCE_PATH

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SOURCE_PATH, os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(bag), storage, str(batches), str(unflushed)],
                            stdout=subprocess.PIPE, text=True, env=env)
    flushed = 0
    try:
        for line in proc.stdout:  # bounded: the writer ends its output after `written`
            word, count = line.split()
            if word == "flushed":
                flushed = int(count)
            if word == "written":
                break
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(20) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert flushed == 40 * batches
    assert not (bag / "metadata.yaml").exists()
    return bag, flushed


def x_values(bag: Path) -> list[float]:
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/x"]
        return [TS.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages(conns)]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_killed_bag_is_repaired_up_to_the_last_flush(tmp_path, storage):
    bag, flushed = killed_bag(tmp_path, storage)
    with pytest.raises(Exception):  # noqa: B017 - any failure: without metadata.yaml rosbags cannot open it
        Reader(bag).open()
    report = repair_bag(bag)
    assert report.action == "repaired"
    assert report.counts == {"/x": flushed, "/latched": 3}
    assert x_values(bag) == [float(k) for k in range(flushed)]
    with Reader(bag) as reader:
        assert reader.message_count == flushed + 3
        assert reader.storage.metadata.custom == {"mpc3.scenario": "killed"}
        conn = {c.topic: c for c in reader.connections}
        assert conn["/latched"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        assert conn["/x"].digest == TS.hash_rihs01("std_msgs/msg/Float64")
        assert reader.start_time == 1000
        assert reader.end_time == 1000 + flushed + 1  # last /latched stamp 1000 + flushed; end is exclusive
    if storage == "mcap":
        assert (bag / "bag.mcap.orig").is_file()
        with (bag / "bag.mcap").open("rb") as f:
            decoded = [(c.topic, m.data) for _, c, _, m in
                       make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
        assert [d for t, d in decoded if t == "/latched"] == ["batch 0", "batch 1", "batch 2"]
        assert len(decoded) == flushed + 3
    assert repair_bag(bag).action == "complete"  # a second repair changes nothing


def test_torn_tail_is_cut_at_the_last_intact_chunk(tmp_path):
    bag, flushed = killed_bag(tmp_path, "mcap", batches=4, unflushed=0)
    data = (bag / "bag.mcap").read_bytes()
    (bag / "bag.mcap").write_bytes(data[:-30])  # a write torn inside the last chunk's message index / chunk
    report = repair_bag(bag)
    assert 120 <= report.counts["/x"] <= flushed
    assert x_values(bag) == [float(k) for k in range(report.counts["/x"])]


def test_cli_reports_and_fails_cleanly(tmp_path, capsys):
    bag, _ = killed_bag(tmp_path, "mcap", batches=1, unflushed=3)
    assert repair_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "repaired (mcap), 41 messages in 2 topics" in out
    assert repair_main([str(tmp_path / "missing")]) == 2                 # bad input: one line, exit 2
    assert "not a bag directory" in capsys.readouterr().err


def test_a_file_cut_anywhere_repairs_to_a_prefix_of_what_was_flushed(tmp_path):
    """Wherever a kill tears the file, the repaired bag holds the messages before the tear, each one whole."""
    bag, _ = killed_bag(tmp_path, "mcap", batches=3, unflushed=0)
    data = (bag / "bag.mcap").read_bytes()
    kept = []
    for k, cut in enumerate(range(8, len(data), 97)):
        copy = tmp_path / f"cut{k}"
        copy.mkdir()
        (copy / "bag.mcap").write_bytes(data[:cut])
        repair_bag(copy)
        values = x_values(copy)
        assert values == [float(i) for i in range(len(values))]
        kept.append(len(values))
    assert kept == sorted(kept) and kept[-1] >= 80
