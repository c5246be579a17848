"""The installed sim node over real DDS, answered in lockstep by an in-test node (the differential's role)."""

from __future__ import annotations

import math
import re
import signal
from pathlib import Path

import numpy as np
import pytest
from nodeproc import NodeProcess

from conftest import set_node_parameter, wait_for
from mpc3_bringup.service_call import call_service
from mpc3_sim.sim_params import SPEC_BY_NAME as SIM_SPECS

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params" / "sim.yaml"
HORIZONTAL = "networks/elbow_horizontal.yaml"   # starts with a 0.6 m level straight
TRACKS = ("track_a", "track_b", "track_c")
# the shipped rates: a control step every PHYSICS / CONTROL physics steps, stamped round(8 n / 240 s) in ns
PHYSICS, CONTROL, STATE = (SIM_SPECS[k].default for k in ("physics_rate_hz", "control_rate_hz",
                                                           "state_publish_rate_hz"))
SUBSTEPS = round(PHYSICS / CONTROL)
STEP_NS = [(2 * SUBSTEPS * n * 10**9 + round(PHYSICS)) // (2 * round(PHYSICS)) for n in range(2000)]

pytestmark = pytest.mark.ros


def stamp_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


class Replier:
    """Answers every /joint_states with `law(n_replied) -> 3 torques` (None: no reply) and records topics.

    A state sent again with the same stamp (the sim resends its first one until answered) is answered again with
    the same torques and kept once in `joints` (counted in `repeats`). `lose_first` drops that many states
    unanswered, as a reply lost in discovery would be."""

    def __init__(self, context, law=lambda n: (0.0, 0.0, 0.0), armed: bool = True, lose_first: int = 0):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String
        from std_srvs.srv import Trigger
        from visualization_msgs.msg import MarkerArray

        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.law = law
        self.node = rclpy.create_node("sim_test_replier", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.JointState = JointState
        self.pub = None
        if armed:
            self.arm()
        self.joints: list = []
        self.replied = 0
        self.repeats = 0
        self.lose = lose_first
        self.answered_ns: int | None = None
        self.topics: dict[str, list] = {}
        self.joint_sub = self.node.create_subscription(JointState, "/joint_states", self._on_joints, deep)
        for topic, kind, qos in (("/clock", Clock, deep), ("/odom", Odometry, deep),
                                 ("/mpc3/track_a/contact", WrenchStamped, deep),
                                 ("/mpc3/track_b/contact_velocity", TwistStamped, deep),
                                 ("/mpc3/progress", Float64MultiArray, deep),
                                 ("/mpc3/robot_markers", MarkerArray, deep),
                                 ("/diagnostics", DiagnosticArray, deep),
                                 ("/robot_description", String, latched),
                                 ("/mpc3/pipe_markers", MarkerArray, latched)):
            self.topics[topic] = []
            self.node.create_subscription(kind, topic, self.topics[topic].append, qos)
        self.clients = {name: self.node.create_client(Trigger, f"/mpc3_sim/{name}")
                        for name in ("reset", "pause", "resume")}
        self.Trigger = Trigger

    def arm(self) -> None:
        """Create the torque publisher (the sim holds until it has matched one)."""
        self.pub = self.node.create_publisher(self.JointState, "/mpc3/track_torque_command", 10)

    def _on_joints(self, msg) -> None:
        repeat = bool(self.joints) and stamp_ns(self.joints[-1].header.stamp) == stamp_ns(msg.header.stamp)
        if repeat:
            self.repeats += 1
        else:
            self.joints.append(msg)
        if self.lose > 0:
            self.lose -= 1
            return
        again = stamp_ns(msg.header.stamp) == self.answered_ns    # answered already: the same torques
        n = self.replied - 1 if again else self.replied
        torques = self.law(n)
        if torques is None or self.pub is None:
            return
        self.pub.publish(self.JointState(header=msg.header, name=list(TRACKS), effort=[float(t) for t in torques]))
        if not again:
            self.replied += 1
            self.answered_ns = stamp_ns(msg.header.stamp)

    def matched(self) -> bool:
        """This node's own side of the lockstep is connected: the sim's /joint_states reach it and its torque
        publisher reaches the sim (the sim checks only its own side, so a reply could otherwise be lost)."""
        return (self.pub is not None and self.pub.get_subscription_count() > 0
                and self.joint_sub.get_publisher_count() > 0)

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def wait(self, condition, timeout: float = 30.0, what: str = "condition") -> None:
        wait_for(condition, timeout, spin=self.spin, what=what)

    def call(self, name: str):
        # reset, pause and resume are idempotent: a copy sent again after a lost reply does no harm
        return call_service(self.clients[name], self.Trigger.Request(), self.spin, timeout=30.0)

    def last_diagnostics(self) -> dict[str, str]:
        status = self.topics["/diagnostics"][-1].status[0]
        return {kv.key: kv.value for kv in status.values}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def joint(msg, name: str, field: str) -> float:
    return getattr(msg, field)[list(msg.name).index(name)]


def start_sim(node_env, tmp_path, **parameters) -> NodeProcess:
    """The sim with the shipped params file (its rates: control 30 Hz, state 30 Hz), on a level start."""
    params = {"network_config": HORIZONTAL, **parameters}
    return NodeProcess("mpc3_sim", "sim_node", node_env, tmp_path, params_files=[PARAMS], parameters=params)


def test_topics_stamps_and_rates(node_env, tmp_path, rclpy_context):
    with start_sim(node_env, tmp_path, torque_timeout=5.0) as sim:
        r = Replier(rclpy_context, armed=False)   # subscribed, but no torque publisher yet: the sim holds
        try:
            r.wait(lambda: "mpc3_sim" in r.node.get_node_names(), what="node mpc3_sim in the graph")
            r.wait(lambda: r.topics["/diagnostics"], what="/diagnostics")
            diag = r.last_diagnostics()
            assert diag["state"] == "waiting for a torque publisher" and diag["steps"] == "0"
            r.arm()
            r.wait(lambda: len(r.joints) >= 100, what="100 joint states")
            r.wait(lambda: r.topics["/robot_description"] and r.topics["/mpc3/pipe_markers"], what="latched")
            assert "<robot" in r.topics["/robot_description"][0].data
            wall, centre = r.topics["/mpc3/pipe_markers"][0].markers
            assert len(wall.points) % 3 == 0 and len(wall.points) > 1000 and len(centre.points) > 100
            # stamps: joint states are exactly one control step apart, consecutive, and /clock carries the same
            js = [stamp_ns(m.header.stamp) for m in r.joints]
            start = STEP_NS.index(js[0])
            assert js[:90] == STEP_NS[start:start + 90]
            clocks = {stamp_ns(m.clock) for m in r.topics["/clock"]}
            assert set(js[:90]) <= clocks
            names = list(r.joints[0].name)
            assert names[:3] == list(TRACKS) and {"module_a_slide", "module_c_tilt", "track_b_roller_0"} <= set(names)
            assert len(r.joints[0].position) == len(r.joints[0].velocity) == len(r.joints[0].effort) == len(names)
            # rates per sim second [t0, t0 + 1): the state topics at the state rate, 10 Hz markers, /clock at the
            # control rate
            t0 = js[0]
            counted = {"/odom": lambda m: m.header.stamp, "/mpc3/track_a/contact": lambda m: m.header.stamp,
                       "/mpc3/track_b/contact_velocity": lambda m: m.header.stamp,
                       "/mpc3/robot_markers": lambda m: m.markers[0].header.stamp, "/clock": lambda m: m.clock}
            # each topic comes on its own writer: wait until every one of them has passed the window
            r.wait(lambda: all(r.topics[t] and stamp_ns(key(r.topics[t][-1])) >= t0 + 10**9 + 10**8
                               for t, key in counted.items()), what="1.1 s of sim on every counted topic")

            def count(topic, key=lambda m: m.header.stamp):
                return sum(t0 <= stamp_ns(key(m)) < t0 + 10**9 for m in r.topics[topic])

            assert count("/odom") == pytest.approx(STATE, abs=1)
            assert count("/mpc3/track_a/contact") == pytest.approx(STATE, abs=1)
            assert count("/mpc3/track_b/contact_velocity") == pytest.approx(STATE, abs=1)
            assert count("/mpc3/robot_markers", key=lambda m: m.markers[0].header.stamp) == pytest.approx(10, abs=1)
            assert count("/clock", key=lambda m: m.clock) == pytest.approx(CONTROL, abs=1)
            assert len(r.topics["/mpc3/progress"]) >= STATE and len(r.topics["/mpc3/progress"][-1].data) == 5
            # its last element is the step's sim time: the progress of the step /odom was published for
            odom_stamps = {stamp_ns(m.header.stamp) for m in r.topics["/odom"]}
            progress_stamps = [ns for ns in (round(m.data[4] * 1e9) for m in r.topics["/mpc3/progress"])
                               if ns <= max(odom_stamps)]      # the newest ones' /odom may still be on its way
            assert sum(ns in odom_stamps for ns in progress_stamps) >= len(progress_stamps) - 2
            assert r.topics["/odom"][-1].header.frame_id == "world"
            assert r.topics["/mpc3/track_a/contact"][-1].header.frame_id == "track_a_contact"
            assert r.topics["/mpc3/track_a/contact"][-1].wrench.force.z > 1.0     # pressed against the wall
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0, sim.log()
        assert "Traceback" not in sim.log()


def _run(node_env, tmp_path, rclpy_context, law, steps: int, **parameters):
    """`steps` joint states of a lockstep sim answered by `law`; the wait for each reply is long (5 s of wall) so
    that a loaded machine's late reply is no limp step."""
    parameters.setdefault("torque_timeout", 5.0)
    with start_sim(node_env, tmp_path, start_paused=True, **parameters) as sim:
        r = Replier(rclpy_context, law=law)
        try:
            r.wait(r.matched, what="the lockstep topics matched from this side")
            assert r.call("resume").success
            r.wait(lambda: len(r.joints) >= steps, timeout=60.0, what=f"{steps} joint states")
        finally:
            r.close()
        assert sim.stop(signal.SIGINT) == 0, sim.log()
        return r.joints, sim.log()


def test_torque_on_track_a_turns_track_a_only(node_env, tmp_path, rclpy_context):
    # Level straight: track A spins up at once; B and C only roll along once the body gets going, so compare
    # after EARLY control steps, when the body has barely moved.
    early = 1
    joints, _ = _run(node_env, tmp_path, rclpy_context, lambda n: (2.0, 0.0, 0.0), 20)
    va, vb, vc = (joint(joints[early], t, "velocity") for t in TRACKS)
    first = [round(joint(m, "track_a", "velocity"), 3) for m in joints[:3]]
    print(f"track speeds at step {early}: {va:.3f} {vb:.3f} {vc:.3f}; track A over the first steps {first}")
    assert va > 5.0 and abs(vb) < va / 3 and abs(vc) < va / 3, (va, vb, vc)
    # A keeps accelerating. 2 N m spins it in place, and a spinning track's drive joint jumps by 20-35 rad/s for a
    # single physics step now and then (with either model of the grip across, docs/model.md)
    assert first[2] > first[1] > first[0], first
    assert [joint(joints[early], t, "effort") for t in TRACKS] == [2.0, 0.0, 0.0]


def test_torques_are_clamped(node_env, tmp_path, rclpy_context):
    joints, log = _run(node_env, tmp_path, rclpy_context, lambda n: (100.0, -100.0, 0.5), 30, max_track_torque=1.5)
    assert [joint(joints[-1], t, "effort") for t in TRACKS] == [1.5, -1.5, 0.5]
    assert "clamped" in log


def test_lockstep_runs_repeat_bit_for_bit(node_env, tmp_path, rclpy_context):
    law = lambda n: (0.3, 0.2 * np.sin(n / 20.0), -0.1)  # noqa: E731
    runs = []
    for run in range(2):
        (tmp_path / str(run)).mkdir()
        # a reply later than torque_timeout would make that step limp: bounded waits, not limp steps, here
        joints, _ = _run(node_env, tmp_path / str(run), rclpy_context, law, 200, torque_timeout=5.0)
        runs.append([(stamp_ns(m.header.stamp), bytes(m.position), bytes(m.velocity), bytes(m.effort))
                     for m in joints[:200]])
    assert runs[0] == runs[1]
    assert runs[0][-1][2] != runs[0][0][2]                  # something moved


def test_limp_on_timeout_keeps_stepping(node_env, tmp_path, rclpy_context):
    with start_sim(node_env, tmp_path, torque_timeout=0.02) as sim:
        r = Replier(rclpy_context, law=lambda n: (1.0, 1.0, 1.0) if n < 50 else None)
        try:
            r.wait(lambda: len(r.joints) >= 100, what="100 joint states (50 answered, then limp)")
            efforts = [joint(r.joints[-1], t, "effort") for t in TRACKS]
            assert efforts == [0.0, 0.0, 0.0]
            # (on a loaded machine some of the first 50 replies may miss 20 ms too: a report from then says live)
            r.wait(lambda: r.topics["/diagnostics"] and int(r.last_diagnostics()["torque_timeouts"]) >= 20
                   and r.last_diagnostics()["torques_live"] == "false", what="timeouts reported, torques not live")
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0
        assert "stepping limp" in sim.log()


def test_a_nan_torque_reply_is_refused_and_that_step_runs_limp(node_env, tmp_path, rclpy_context):
    """A reply with a NaN effort (over DDS, in lockstep) is counted, warned about and stepped limp; the next
    replies drive again."""
    nan_reply = 20
    with start_sim(node_env, tmp_path, torque_timeout=5.0) as sim:
        r = Replier(rclpy_context, law=lambda n: (math.nan, 1.0, 1.0) if n == nan_reply else (1.0, 1.0, 1.0))
        try:
            r.wait(lambda: len(r.joints) >= nan_reply + 10, what="the steps after the NaN reply")
            applied = [[joint(m, t, "effort") for t in TRACKS] for m in r.joints]
            # joint_states carry the torque applied in the step that led to them: the NaN step's is all zero
            limp = [i for i, e in enumerate(applied) if e == [0.0, 0.0, 0.0]]
            assert nan_reply + 1 in limp and applied[nan_reply + 2] == [1.0, 1.0, 1.0], applied[nan_reply - 2:]
            r.wait(lambda: r.topics["/diagnostics"] and int(r.last_diagnostics()["refused_commands"]) == 1,
                   what="the refusal counted on /diagnostics")
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0
        assert "torque command refused" in sim.log() and "Traceback" not in sim.log()


def test_a_lost_first_reply_is_recovered_by_resending_the_first_state(node_env, tmp_path, rclpy_context):
    """Discovery is per side: the sim can see the differential's torque writer before that writer reaches the
    sim, and the first reply is then lost. The sim sends its first state again until it is answered, so the run
    starts on commanded torques, not with a limp step."""
    with start_sim(node_env, tmp_path, torque_timeout=5.0) as sim:
        r = Replier(rclpy_context, law=lambda n: (1.0, 1.0, 1.0), lose_first=2)
        try:
            r.wait(lambda: len(r.joints) >= 30, what="30 joint states")
            r.wait(lambda: r.topics["/diagnostics"] and int(r.last_diagnostics()["steps"]) >= 20,
                   what="diagnostics after 20 steps")
            diag = r.last_diagnostics()
            assert int(diag["first_state_resends"]) >= 2 and r.repeats >= 2
            assert diag["torque_timeouts"] == "0" and diag["limp_steps"] == "0" and diag["stale_replies"] == "0"
            js = [stamp_ns(m.header.stamp) for m in r.joints[:30]]
            start = STEP_NS.index(js[0])
            assert js == STEP_NS[start:start + 30]          # consecutive steps, none lost or repeated in between
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0
        assert "stepping limp" not in sim.log() and "stale" not in sim.log()


def test_pause_resume_reset(node_env, tmp_path, rclpy_context):
    with start_sim(node_env, tmp_path) as sim:
        r = Replier(rclpy_context)
        try:
            r.wait(lambda: len(r.joints) >= 50, what="50 joint states")
            reply = r.call("pause")
            assert reply.success
            # where it holds, from its reply ("paused at t = 1.666667 s", to the microsecond): the last state sent
            # may still be on its way when the reply arrives, so the test reads the stamps after two diagnostics
            held = round(float(re.search(r"paused at t = ([0-9.]+) s", reply.message).group(1)) * 1e9)
            n_diag = len(r.topics["/diagnostics"])
            r.wait(lambda: len(r.topics["/diagnostics"]) >= n_diag + 2, what="two diagnostics while paused")
            assert r.last_diagnostics()["state"] == "paused"
            last = stamp_ns(r.joints[-1].header.stamp)
            assert abs(last - held) < 1000, (last, held)
            assert max(stamp_ns(m.clock) for m in r.topics["/clock"]) == last
            held = last
            assert r.call("resume").success
            r.wait(lambda: stamp_ns(r.joints[-1].header.stamp) > held + 10**8, what="time to advance again")
            n = len(r.joints)
            assert r.call("reset").success
            r.wait(lambda: any(stamp_ns(m.header.stamp) == 0 for m in r.joints[n:]), what="a state at t = 0")
            after = [stamp_ns(m.header.stamp) for m in r.joints[n:]]
            zero = after.index(0)
            r.wait(lambda: len(r.joints) >= n + zero + 20, what="steps after the reset")
            after = [stamp_ns(m.header.stamp) for m in r.joints[n + zero:n + zero + 20]]
            assert after == STEP_NS[:20]
        finally:
            r.close()
        assert sim.stop(signal.SIGINT) == 0


def test_broken_config_exits_2_naming_the_file(node_env, tmp_path):
    sim = start_sim(node_env, tmp_path, network_config="networks/does_not_exist.yaml")
    with sim:
        sim.proc.wait(60)
        log = sim.log()
    assert sim.proc.returncode == 2, log
    assert "does_not_exist.yaml" in log and "Traceback" not in log


@pytest.mark.parametrize("breakage", ["too_wide", "not_utf8", "directory"])
def test_a_network_the_robot_cannot_use_exits_2_in_one_line(node_env, tmp_path, breakage):
    """A pipe too wide for the modules (a file both loaders accept), bytes that are no text, a folder."""
    network = tmp_path / "network.yaml"
    text = (REPO / "config" / HORIZONTAL).read_text()
    if breakage == "too_wide":
        network.write_text(text.replace("inner_radius: 0.1379", "inner_radius: 0.3").replace("0.4188", "0.9"))
    elif breakage == "not_utf8":
        network.write_bytes(text.encode()[:50] + b"\xff\xfe")
    else:
        network.mkdir()
    sim = start_sim(node_env, tmp_path, network_config=str(network))
    with sim:
        sim.proc.wait(60)
        log = sim.log()
    assert sim.proc.returncode == 2, log
    errors = [line for line in log.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1 and str(network) in errors[0] and "Traceback" not in log, log
    if breakage == "too_wide":
        assert "network.inner_radius: the robot does not fit the pipe" in errors[0]


def test_bad_parameter_exits_2_with_the_range(node_env, tmp_path):
    sim = start_sim(node_env, tmp_path, control_rate_hz=100.0)
    with sim:
        sim.proc.wait(60)
        log = sim.log()
    assert sim.proc.returncode == 2, log
    assert "control_rate_hz" in log and "Traceback" not in log


def test_realtime_mode_applies_latest_torques(node_env, tmp_path, rclpy_context):
    # A loaded machine can delay the replier past the shipped 0.25 s hold, and realtime then rightly steps limp;
    # a long hold keeps this test about which torques are applied, not about that timeout.
    with start_sim(node_env, tmp_path, mode="realtime", real_time_factor=4.0, torque_timeout=10.0) as sim:
        # equal and opposite on A and B: the robot does not travel, so it is still in the pipe when judged
        r = Replier(rclpy_context, law=lambda n: (0.5, -0.5, 0.0))
        try:
            # the first steps go limp until the sim has discovered the replier: wait for applied torques
            def applied() -> bool:
                return bool(r.joints) and [joint(r.joints[-1], t, "effort") for t in TRACKS] == [0.5, -0.5, 0.0]

            r.wait(lambda: len(r.joints) >= 120 and applied(), what="120 joint states, the last with the torques")
            n = len(r.joints)
            r.wait(lambda: len(r.joints) >= n + 30, what="30 more joint states")
            assert all([joint(m, t, "effort") for t in TRACKS] == [0.5, -0.5, 0.0] for m in r.joints[n:n + 30])
            r.wait(lambda: r.topics["/diagnostics"] and r.last_diagnostics()["steps"] != "0", what="diagnostics")
            assert r.last_diagnostics()["mode"] == "realtime"
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0


def test_parameters_at_run_time(node_env, tmp_path, rclpy_context):
    with start_sim(node_env, tmp_path) as sim:
        r = Replier(rclpy_context)
        try:
            def set_one(name, value):
                return set_node_parameter(r.node, r.spin, "/mpc3_sim", name, value)

            assert set_one("torque_timeout", 0.5).successful
            assert set_one("marker_rate_hz", 0.0).successful
            refused = set_one("physics_rate_hz", 1000.0)
            assert not refused.successful and "cannot change while the node runs" in refused.reason
            refused = set_one("real_time_factor", -1.0)
            assert not refused.successful
            refused = set_one("use_sim_time", True)
            assert not refused.successful and "clock source" in refused.reason
        finally:
            r.close()
        assert sim.stop(signal.SIGTERM) == 0
