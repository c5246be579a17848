"""The installed monitor node over real DDS: metrics, diagnostics states, and a complete bag on every way out."""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import set_node_parameter, wait_for
from mpc3_common import interfaces as api

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params" / "monitor.yaml"
TRACKS = ("track_a", "track_b", "track_c")
FIELDS = ("track_speed", "ground_speed", "slip_ratio", "state", "lateral_skid", "theory_speed", "ape",
          "normal_force")
R, r, V = 0.4188, 0.1379, 0.05
# Kim et al. in the paper's elbow at mu = 0: A on the inner side, B and C at +-120 deg.
ELBOW = (V * (R - r) / R, V * (R + 0.5 * r) / R, V * (R + 0.5 * r) / R)
DT = 1.0 / 240.0
OK, WARN, ERROR, STALE = 0, 1, 2, 3

pytestmark = pytest.mark.ros


class FakePeers:
    """Publishes what the sim and the differential would, with known values, on the documented topics."""

    def __init__(self, context):
        import rclpy
        from geometry_msgs.msg import TwistStamped, WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, Float64MultiArray, String

        # The tests count every message in the bag, so none may be lost: a deep history, so none is overwritten
        # before it is acknowledged, and transient local, so the monitor's recorder (which subscribes with the
        # offered durability) also gets what was sent while only our side had matched it. DDS discovery is one
        # match per side, and a volatile reader drops what came before its own (conftest.publish_until).
        stream = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node = rclpy.create_node("fake_peers", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.types = dict(Clock=Clock, JointState=JointState, Wrench=WrenchStamped, Twist=TwistStamped,
                          Float64=Float64, Array=Float64MultiArray)
        p = self.node.create_publisher
        self.pubs = {"/clock": p(Clock, "/clock", stream), "/joint_states": p(JointState, "/joint_states", stream),
                     "/mpc3/track_torque_command": p(JointState, "/mpc3/track_torque_command", stream),
                     "/mpc3/progress": p(Float64MultiArray, "/mpc3/progress", stream),
                     "/mpc3/motor/command": p(Float64, "/mpc3/motor/command", stream),
                     "/robot_description": p(String, "/robot_description", latched),
                     "/mpc3/sim/run_info": p(String, "/mpc3/sim/run_info", latched),
                     "/mpc3/differential/run_info": p(String, "/mpc3/differential/run_info", latched)}
        for n in TRACKS:
            self.pubs[f"/mpc3/{n}/contact"] = p(WrenchStamped, f"/mpc3/{n}/contact", stream)
            self.pubs[f"/mpc3/{n}/contact_velocity"] = p(TwistStamped, f"/mpc3/{n}/contact_velocity", stream)
        self.published = dict.fromkeys(self.pubs, 0)
        self.k = 0
        self.tracks: list[list[float]] = []
        self.diagnostics: list = []
        self.node.create_subscription(Float64MultiArray, "/mpc3/monitor/tracks",
                                      lambda msg: self.tracks.append(list(msg.data)), 100)
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 100)
        self.publish("/robot_description", String(data="<robot name='mpc3'/>"))  # before the monitor exists
        # what the sim and the differential own, latched: the monitor takes the run's facts from them
        from mpc3_common.run_info import DifferentialRunInfo, SimRunInfo

        self.sim_info = SimRunInfo.from_files("networks/paper.yaml", "robot.yaml", 0.0)
        self.publish("/mpc3/sim/run_info", String(data=self.sim_info.to_json()))
        self.publish("/mpc3/differential/run_info", String(data=DifferentialRunInfo("ood3").to_json()))

    def publish(self, topic: str, msg) -> None:
        self.pubs[topic].publish(msg)
        self.published[topic] += 1

    def spin(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def matched(self) -> bool:
        return all(pub.get_subscription_count() >= 1 for pub in self.pubs.values())

    def step(self, ground=ELBOW, track=ELBOW, fz=(40.0, 40.0, 40.0), s: float | None = None, command=12.566,
             torque=True, clock=True) -> None:
        """One control step k: /clock, contacts, progress, /joint_states and (optionally) the torque reply.
        s: arc length on /mpc3/progress; by default the body advances at V through the elbow."""
        t = self.types
        self.k += 1
        s = 0.6 + self.k * DT * V if s is None else s
        stamp_ns = 1_000_000_000 + round(self.k * DT * 1e9)
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        if clock:
            c = t["Clock"]()
            c.clock.sec, c.clock.nanosec = sec, nsec
            self.publish("/clock", c)
        for i, n in enumerate(TRACKS):
            w = t["Wrench"]()
            w.header.stamp.sec, w.header.stamp.nanosec = sec, nsec
            w.wrench.force.z, w.wrench.force.x = fz[i], 0.5
            self.publish(f"/mpc3/{n}/contact", w)
            v = t["Twist"]()
            v.header.stamp.sec, v.header.stamp.nanosec = sec, nsec
            v.twist.linear.x, v.twist.linear.y = track[i] - ground[i], 0.002 * (i + 1)
            v.twist.angular.x = ground[i]
            self.publish(f"/mpc3/{n}/contact_velocity", v)
        self.publish("/mpc3/progress", t["Array"](data=[s, 1.0, 0.0, 0.001]))
        self.publish("/mpc3/motor/command", t["Float64"](data=command))
        js = t["JointState"]()
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        js.name = [*TRACKS, "module_a_slide"]
        js.position = [0.0, 0.0, 0.0, 0.001]
        js.velocity = [v / 0.04 for v in track] + [0.0]  # omega = v_t / (D_s / 2)
        js.effort = [0.1, 0.1, 0.1, 0.0]
        self.publish("/joint_states", js)
        if torque:
            cmd = t["JointState"]()
            cmd.header = js.header
            cmd.name, cmd.effort, cmd.velocity = list(TRACKS), [0.1] * 3, list(js.velocity[:3])
            self.publish("/mpc3/track_torque_command", cmd)
        self.spin(0.002)

    def last_metric(self, track: int, field: str) -> float:
        return self.tracks[-1][track * len(FIELDS) + FIELDS.index(field)]

    def status(self, name: str):
        for array in reversed(self.diagnostics):
            for st in array.status:
                if st.name == f"mpc3_monitor: {name}":
                    return st
        return None

    def level(self, name: str) -> int | None:
        st = self.status(name)
        return None if st is None else (st.level[0] if isinstance(st.level, bytes) else st.level)

    def recorder_value(self, key: str) -> str | None:
        st = self.status("recorder")
        return None if st is None else next((kv.value for kv in st.values if kv.key == key), None)

    def recorded_all(self, key: str = "count") -> bool:
        """The monitor's recorder reports every message this test published, per topic."""
        return all(self.recorder_value(f"{key} {topic}") == str(n) for topic, n in self.published.items())

    def flushed_at_least(self, n: int) -> bool:
        flushed = self.recorder_value(api.KEY_RECORDER_FLUSHED)
        return flushed is not None and int(flushed) >= n

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def peers(rclpy_context):
    fake = FakePeers(rclpy_context)
    yield fake
    fake.close()


def start_monitor(node_env, tmp_path, bag: Path, **extra) -> NodeProcess:
    parameters = {"bag_path": str(bag), "scenario": "dds_test", "diagnostics_period": 0.1, "peer_timeout": 1.0,
                  "flush_interval": 0.2, "metrics_rate_hz": 1000.0, "contact_loss_debounce": 0.05,
                  "discovery_period": 0.1, "stall_time": 0.5, **extra}
    return NodeProcess("mpc3_monitor", "monitor_node", node_env, tmp_path, params_files=[PARAMS],
                       parameters=parameters)


def set_parameters(peers: FakePeers, **values) -> list[bool]:
    """Set the monitor's parameters one by one over its parameter service; whether each was accepted."""
    return [set_node_parameter(peers.node, peers.spin, "/mpc3_monitor", name, value).successful
            for name, value in values.items()]


def read_counts(bag: Path) -> tuple[dict[str, int], dict[str, str]]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        counted: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            counted[conn.topic] = counted.get(conn.topic, 0) + 1
        assert counted == {c.topic: c.msgcount for c in reader.connections if c.msgcount}
        return counted, dict(reader.storage.metadata.custom or {})


def test_metrics_diagnostics_and_clean_sigint(node_env, tmp_path, peers):
    bag = tmp_path / "bag"
    # the peers step only when this test steps them: a long peer timeout keeps a loaded machine's pause between two
    # steps from making the sim an ERROR (test_peer_errors_stall_and_sigterm judges the timeout)
    with start_monitor(node_env, tmp_path, bag, peer_timeout=30.0) as mon:
        wait_for(lambda: peers.matched() or mon.proc.poll() is not None, 30, peers.spin, "monitor subscriptions")
        assert mon.proc.poll() is None, mon.log()
        # rolling in the elbow at Kim's speeds: slip 0, theory = measured, all OK
        for _ in range(30):
            peers.step()
        # the first rows may precede some track's first contact message: wait for a row with every track's inputs
        def rolling_inputs_seen() -> bool:
            return bool(peers.tracks) and all(abs(peers.last_metric(i, "ground_speed") - ELBOW[i]) < 1e-12
                                              and abs(peers.last_metric(i, "track_speed") - ELBOW[i]) < 1e-12
                                              and peers.last_metric(i, "normal_force") == 40.0 for i in range(3))

        wait_for(rolling_inputs_seen, 20, peers.spin, "rolling metrics of all three tracks")
        for i in range(3):
            assert peers.last_metric(i, "slip_ratio") == pytest.approx(0.0, abs=1e-9)
            assert peers.last_metric(i, "state") == 1.0  # ContactState.ROLL
            assert peers.last_metric(i, "theory_speed") == pytest.approx(ELBOW[i], rel=1e-3)
            assert peers.last_metric(i, "ape") < 0.1
            assert peers.last_metric(i, "lateral_skid") == pytest.approx(0.002 * (i + 1))
            assert peers.last_metric(i, "normal_force") == 40.0
        wait_for(lambda: all(peers.level(n) == OK for n in (*TRACKS, "sim", "differential")), 20, peers.spin,
                 "all OK")

        # track A spins 0.08 m/s over a ground speed of 0.05: slip ratio 0.375, WARN on A only
        for _ in range(10):
            peers.step(ground=(0.05, V, V), track=(0.08, V, V))
        wait_for(lambda: abs(peers.last_metric(0, "slip_ratio") - 0.375) < 1e-9, 20, peers.spin, "slip metric")
        assert peers.last_metric(0, "state") == 2.0  # ContactState.SLIP
        # one condition: a row that mixed this step's joint states with the last step's contacts could flag B a moment
        wait_for(lambda: peers.level("track_a") == WARN and peers.level("track_b") == OK
                 and peers.level("track_c") == OK, 20, peers.spin, "WARN on slip, on A only")

        # track B loses contact for 30 steps (0.125 s > debounce 0.05 s): ERROR on B
        for _ in range(30):
            peers.step(fz=(40.0, 0.0, 40.0))
        wait_for(lambda: peers.level("track_b") == ERROR, 20, peers.spin, "ERROR on lost contact")
        assert "contact" in peers.status("track_b").message
        assert peers.level("track_a") == OK

        wait_for(peers.recorded_all, 20, peers.spin, "recorder counts equal to what was published")
        assert mon.stop(signal.SIGINT) == 0, mon.log()
    assert "Traceback" not in mon.log()
    counts, custom = read_counts(bag)
    for topic, n in peers.published.items():
        assert counts.get(topic) == n, topic
    assert counts["/robot_description"] == 1  # latched before the monitor started: transient local
    assert counts["/diagnostics"] > 0 and counts["/mpc3/monitor/tracks"] > 0
    assert custom["mpc3.scenario"] == "dds_test" and custom["mpc3.drivetrain"] == "ood3"
    assert custom["mpc3.orientation_deg"] == "0" and custom[api.BAG_WALL_FEATURES] == "none"
    assert custom["mpc3.network_config"] == peers.sim_info.network_config   # the sim's resolved file
    assert custom["mpc3.network_config"].endswith("networks/paper.yaml")
    assert {"mpc3.git_revision", "mpc3.version", "mpc3.python_version", "mpc3.rosbags_version"} <= set(custom)
    version = re.search(r"<version>(.+)</version>", (REPO / "src/mpc3_monitor/package.xml").read_text()).group(1)
    assert custom["mpc3.version"] == version
    if (REPO / ".git").exists():  # the node ran with the repo as cwd
        assert re.fullmatch(r"[0-9a-f]{40}", custom["mpc3.git_revision"])


def test_peer_errors_stall_and_sigterm(node_env, tmp_path, peers):
    bag = tmp_path / "bag"
    with start_monitor(node_env, tmp_path, bag, storage="sqlite3") as mon:
        wait_for(lambda: peers.matched() or mon.proc.poll() is not None, 30, peers.spin, "monitor subscriptions")
        assert mon.proc.poll() is None, mon.log()
        assert set_parameters(peers, slip_warn_threshold=0.5) == [True]
        results = set_parameters(peers, storage="mcap", slip_warn_threshold=5.0)  # read-only; out of range
        assert results == [False, False]
        # the robot does not advance while the motor is commanded: after stall_time (0.5 s sim) ERROR
        for _ in range(150):
            peers.step(s=0.8)
        wait_for(lambda: peers.level("track_a") == ERROR, 20, peers.spin, "stall ERROR")
        assert "stalled" in peers.status("track_a").message

        # /clock advances without torque replies: the differential is an ERROR after peer_timeout (1 s wall)
        def clock_without_torque(_):
            peers.step(torque=False, s=0.8)
            peers.spin(0.01)
        wait_for(lambda: peers.level("differential") == ERROR, 20, clock_without_torque, "differential ERROR")
        assert peers.level("sim") == OK

        # the sim dies: no /clock; diagnostics keep coming (steady-clock timer) and report the sim ERROR
        wait_for(lambda: peers.level("sim") == ERROR, 20, peers.spin, "sim ERROR")
        n = len(peers.diagnostics)
        wait_for(lambda: len(peers.diagnostics) >= n + 3, 20, peers.spin, "diagnostics without /clock")

        wait_for(peers.recorded_all, 20, peers.spin, "recorder counts")
        assert mon.stop(signal.SIGTERM) == 0, mon.log()
    counts, _ = read_counts(bag)
    for topic, n in peers.published.items():
        assert counts.get(topic) == n, topic


def test_sigkill_then_repair_keeps_everything_up_to_the_last_flush(node_env, tmp_path, peers):
    from mpc3_monitor.repair import repair_bag

    bag = tmp_path / "bag"
    with start_monitor(node_env, tmp_path, bag) as mon:
        wait_for(lambda: peers.matched() or mon.proc.poll() is not None, 30, peers.spin, "monitor subscriptions")
        assert mon.proc.poll() is None, mon.log()
        for _ in range(40):
            peers.step()
        wait_for(peers.recorded_all, 20, peers.spin, "first batch recorded")
        # messages are written in arrival order: once `flushed` reaches the total of that moment, ours are durable
        total = int(peers.recorder_value("messages"))
        wait_for(lambda: peers.flushed_at_least(total), 20, peers.spin, "first batch flushed")
        flushed = dict(peers.published)
        for _ in range(40):
            peers.step()
        mon.proc.send_signal(signal.SIGKILL)
        assert mon.proc.wait(10) == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    report = repair_bag(bag)
    assert report.action == "repaired"
    counts, custom = read_counts(bag)
    assert custom["mpc3.scenario"] == "dds_test"
    for topic, n in flushed.items():
        assert n <= counts.get(topic, 0) <= peers.published[topic], topic


@pytest.mark.parametrize("parameters, expect", [
    ({"storage": "zip"}, "parameter storage"),
    ({"flush_interval": -1.0}, "parameter flush_interval"),
    ({"metrics_rate_hz": 0.0}, "parameter metrics_rate_hz"),
])
def test_bad_start_up_exits_2_with_one_line(node_env, tmp_path, ros_domain, parameters, expect):
    with start_monitor(node_env, tmp_path, tmp_path / "bag", **parameters) as mon:
        code = mon.proc.wait(30)
    assert code == 2, mon.log()
    assert expect in mon.log() and "Traceback" not in mon.log()
    assert not (tmp_path / "bag").exists()


def test_existing_bag_is_never_overwritten(node_env, tmp_path, ros_domain):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "keep.txt").write_text("mine")
    with start_monitor(node_env, tmp_path, bag) as mon:
        code = mon.proc.wait(30)
    assert code == 2 and "exists already" in mon.log() and "Traceback" not in mon.log()
    assert [p.name for p in bag.iterdir()] == ["keep.txt"]
