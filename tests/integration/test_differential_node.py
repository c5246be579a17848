"""The installed differential node over real DDS, driven by synthetic joint states from an in-test node."""

from __future__ import annotations

import math
import signal
from collections import Counter
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import publish_until, send_command, set_node_parameter, wait_for

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params" / "differential.yaml"
TRACKS = ("track_a", "track_b", "track_c")
OTHER_JOINTS = [f"track_{x}_roller_{i}" for x in "abc" for i in range(3)] + \
    [f"module_{x}_{k}" for x in "abc" for k in ("slide", "tilt")]
DT = 1.0 / 240.0
K, J = 20.0, 2.0
W_IN = 12.566

pytestmark = pytest.mark.ros


class Harness:
    """Plays the simulator: publishes /joint_states and waits for the one torque reply with the same stamp."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        deep = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.JointState, self.Float64 = JointState, Float64
        self.node = rclpy.create_node("fake_sim", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.js_pub = self.node.create_publisher(JointState, "/joint_states", qos)
        self.cmd_pub = self.node.create_publisher(Float64, "/mpc3/motor/command", qos)
        self.torques: dict[int, object] = {}
        self.motor: dict[int, object] = {}
        self.gears: dict[int, object] = {}
        self.replies: list[int] = []
        self.diagnostics: list = []
        self.subs = [
            self.node.create_subscription(JointState, "/mpc3/track_torque_command", self._on_torque, deep),
            self.node.create_subscription(JointState, "/mpc3/motor/state",
                                          lambda m: self.motor.__setitem__(self.key(m), m), deep),
            self.node.create_subscription(JointState, "/mpc3/differential/gear_speeds",
                                          lambda m: self.gears.__setitem__(self.key(m), m), deep),
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, deep),
        ]
        self.n = 0
        self.sent: Counter[int] = Counter()    # joint states published, per stamp (a resend counts again)

    @staticmethod
    def key(msg) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_torque(self, msg) -> None:
        self.torques[self.key(msg)] = msg
        self.replies.append(self.key(msg))

    def spin(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def wait_connected(self) -> None:
        wait_for(lambda: self.js_pub.get_subscription_count() >= 1 and self.cmd_pub.get_subscription_count() >= 1
                 and all(s.get_publisher_count() >= 1 for s in self.subs),
                 30.0, self.spin, "the differential node to connect")

    def command(self, value: float) -> None:
        """Publish a motor command; the first one again every 2 s until the node's diagnostics show it arrived."""
        send_command(lambda: self.cmd_pub.publish(self.Float64(data=value)), self.diagnostics, self.spin)

    def joint_state(self, speeds, stamp_ns: int, names=None):
        msg = self.JointState(name=list(names if names is not None else [*OTHER_JOINTS[:4], *TRACKS,
                                                                          *OTHER_JOINTS[4:]]))
        vel = {"track_a": speeds[0], "track_b": speeds[1], "track_c": speeds[2]}
        msg.position = [0.0] * len(msg.name)
        msg.velocity = [float(vel.get(n, 0.3)) for n in msg.name]
        msg.effort = [0.0] * len(msg.name)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        return msg

    def step(self, speeds, stamp_ns: int | None = None):
        """Publish one joint state; return (torque reply, motor state) with its stamp."""
        if stamp_ns is None:
            self.n += 1
            stamp_ns = round(self.n * DT * 1e9)
        msg = self.joint_state(speeds, stamp_ns)

        def publish() -> None:
            self.js_pub.publish(msg)
            self.sent[stamp_ns] += 1

        publish_until(publish,
                      lambda: stamp_ns in self.torques and stamp_ns in self.motor and stamp_ns in self.gears,
                      10.0, self.spin, f"the reply to the joint state stamped {stamp_ns} ns")
        return self.torques[stamp_ns], self.motor[stamp_ns]

    def run_until(self, speeds, condition, what: str, limit: int = 2000):
        """Step at fixed speeds until condition(torque, motor) holds (bounded by `limit` steps)."""
        for _ in range(limit):
            torque, motor = self.step(speeds)
            if condition(torque, motor):
                return torque, motor
        raise AssertionError(f"not reached in {limit} steps: {what}")

    def set_parameter(self, name: str, value):
        return set_node_parameter(self.node, self.spin, "/mpc3_differential", name, value)

    def close(self) -> None:
        self.node.destroy_node()


@pytest.fixture
def harness(rclpy_context):
    h = Harness(rclpy_context)
    yield h
    h.close()


def start(node_env, tmp_path, **parameters) -> NodeProcess:
    """The node with the shipped params file; the motor state and gear speeds on every step (the tests check
    each reply against them), unless a test says otherwise."""
    parameters = {"state_publish_divider": 1, **parameters}
    return NodeProcess("mpc3_differential", "differential_node", node_env, tmp_path, params_files=[PARAMS],
                       parameters=parameters)


def efforts(msg) -> list[float]:
    assert list(msg.name) == list(TRACKS)
    return list(msg.effort)


def test_ood3_torques_are_equal_and_k_tau_u_over_3j_under_any_track_speeds(node_env, tmp_path, harness):
    with start(node_env, tmp_path, side_gear_inertia=0.0) as proc:
        harness.wait_connected()
        torque, motor = harness.step((0.0, 0.0, 0.0))
        assert efforts(torque) == [0.0, 0.0, 0.0]          # no command yet: hold zero speed, at rest
        harness.command(W_IN)
        # The servo drives the input shaft, seen through the tracks: torques positive once the command arrived.
        harness.run_until((1.0, 1.0, 1.0), lambda t, m: m.effort[0] > 0.0, "the command to take effect")
        for speeds in ((1.0, 1.0, 1.0), (0.0, 1.5, 1.5), (1.0, 1.0, 3.0), (1.2566, 1.2566, 1.2566)):
            for _ in range(5):
                torque, motor = harness.step(speeds)
                tau_u = motor.effort[0]
                assert efforts(torque) == pytest.approx([K * tau_u / (3 * J)] * 3, rel=1e-12, abs=1e-15)
                assert motor.name == ["input_shaft"]
                assert motor.velocity[0] == pytest.approx(K / J * sum(speeds) / 3, rel=1e-12)
                assert list(torque.velocity) == pytest.approx(list(speeds))
        gears = harness.gears[harness.key(torque)]
        assert "side_s12" in gears.name and "ring_r4" in gears.name and len(gears.name) == 22
        speed = dict(zip(gears.name, gears.velocity, strict=True))
        assert speed["ring_r1"] == pytest.approx(motor.velocity[0] / K)
        assert speed["output_o1"] == pytest.approx(1.2566)
        # One reply per joint state, each with its stamp (a resent state may be answered once more, never more).
        wait_for(lambda: set(harness.replies) >= set(harness.sent), 5.0, harness.spin, "all replies")
        # One more state as a marker: replies come in order on one topic, so any late extra reply to an earlier
        # state has arrived once the marker's has (no guessed wait).
        sent = Counter(harness.sent)
        marker, _ = harness.step((1.2566, 1.2566, 1.2566))
        replies = Counter(s for s in harness.replies if s != harness.key(marker))
        harness.sent = sent
        assert set(replies) == set(harness.sent)
        assert all(replies[stamp] <= harness.sent[stamp] for stamp in replies), replies - harness.sent
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_rigid_held_track_gets_more_torque_than_the_free_ones(node_env, tmp_path, harness):
    with start(node_env, tmp_path, drivetrain="rigid") as proc:
        harness.wait_connected()
        harness.step((0.0, 0.0, 0.0))
        harness.command(W_IN)
        torque, _ = harness.run_until((0.0, 1.2566, 1.2566), lambda t, m: t.effort[0] > 0.5,
                                      "the held track to be loaded")
        tau = efforts(torque)
        assert tau[0] > tau[1] and tau[0] > tau[2]
        assert proc.stop(signal.SIGINT) == 0
        assert "Traceback" not in proc.log()


def test_mrinspect_gives_track_a_half_the_torque(node_env, tmp_path, harness):
    with start(node_env, tmp_path, drivetrain="mrinspect", side_gear_inertia=0.0) as proc:
        harness.wait_connected()
        harness.command(W_IN)
        torque, motor = harness.run_until((1.0, 1.0, 1.0), lambda t, m: m.effort[0] > 0.0, "the command")
        tau = efforts(torque)
        assert tau[0] == pytest.approx(2 * tau[1]) and tau[1] == pytest.approx(tau[2])
        assert sum(tau) == pytest.approx(K / J * motor.effort[0])
        assert proc.stop(signal.SIGTERM) == 0


def test_bad_commands_and_joint_states_are_refused_and_the_node_keeps_running(node_env, tmp_path, harness):
    # servo_kii 0: a plain PI, whose torque stays put while the shaft is at the setpoint (the leaky second
    # integrator would still be working off the angle lost while the shaft ran up)
    # command_timeout 0: no staleness (a loaded machine could make the last good command 2 s old mid-test)
    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6, servo_kii=0.0,
               command_timeout=0.0) as proc:
        harness.wait_connected()
        harness.command(W_IN)
        harness.run_until((0.0, 0.0, 0.0), lambda t, m: m.effort[0] > 0.0, "the command")
        # Shaft at the setpoint: no error; a NaN must not replace the 12.566 rad/s setpoint.
        speeds = (1.2566, 1.2566, 1.2566)
        torque_before, _ = harness.step(speeds)
        harness.command(math.nan)
        harness.command(math.inf)
        wait_for(lambda: "refused" in proc.log(), 10.0, harness.spin, "the refusal warning")
        torque_after, motor = harness.step(speeds)
        assert efforts(torque_after) == pytest.approx(efforts(torque_before), abs=1e-6)
        # Beyond max_speed (20 rad/s): clamped, with a warning; reverse is allowed.
        harness.command(-1e6)
        wait_for(lambda: "clamped" in proc.log(), 10.0, harness.spin, "the clamp warning")
        harness.run_until(speeds, lambda t, m: m.effort[0] < 0.0, "the reverse command")
        # A joint state without the drive joints gets no reply; the next good one does.
        stamp_bad = round(9000 * DT * 1e9)
        harness.js_pub.publish(harness.joint_state((0, 0, 0), stamp_bad, names=OTHER_JOINTS))
        harness.step(speeds)            # replies come in order: one to the bad state would have come before this
        assert stamp_bad not in harness.torques
        wait_for(lambda: "without velocities" in proc.log(), 10.0, harness.spin, "the missing-track warning")
        # A stamp that goes backwards is a sim reset: the drivetrain starts again from rest.
        _, motor = harness.step(speeds, stamp_ns=round(0.5 * DT * 1e9))
        assert motor.position[0] == 0.0
        assert proc.proc.poll() is None
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_parameters_are_validated_at_run_time(node_env, tmp_path, harness):
    with start(node_env, tmp_path) as proc:
        harness.wait_connected()
        result = harness.set_parameter("drivetrain", "rigid")
        assert not result.successful and "cannot change while the node runs" in result.reason
        result = harness.set_parameter("motor_torque_limit", 1000.0)
        assert not result.successful and "motor_torque_limit" in result.reason
        result = harness.set_parameter("servo_kp", 0.01)
        assert result.successful
        result = harness.set_parameter("motor_torque_limit", 0.001)
        assert result.successful
        harness.command(W_IN)
        harness.run_until((0.0, 0.0, 0.0), lambda t, m: m.effort[0] > 0.0, "the command")
        _, motor = harness.step((0.0, 0.0, 0.0))
        assert motor.effort[0] == pytest.approx(0.001)
        assert proc.stop(signal.SIGTERM) == 0


def test_diagnostics_name_the_drivetrain(node_env, tmp_path, harness):
    with start(node_env, tmp_path) as proc:
        harness.wait_connected()
        harness.step((0.0, 0.0, 0.0))
        wait_for(lambda: any(s.name.startswith("mpc3_differential") for d in harness.diagnostics
                             for s in d.status), 10.0, harness.spin, "diagnostics")
        status = next(s for d in harness.diagnostics for s in d.status if s.name.startswith("mpc3_differential"))
        values = {kv.key: kv.value for kv in status.values}
        assert values["drivetrain"] == "ood3" and values["command age (s)"] == "never"
        assert status.level in (1, b"\x01")    # WARN: no command yet
        assert proc.stop(signal.SIGTERM) == 0


@pytest.mark.parametrize(("parameters", "needle", "allowed"), [
    ({"k": -1.0}, "parameter k:", "[1, 1000]"),
    ({"drivetrain": "tank"}, "parameter drivetrain:", "one of ood3, rigid, mrinspect, predefined"),
    ({"max_acceleration": 0.0}, "parameter max_acceleration:", "[0.01, 1e+06] rad/s^2"),
    ({"servo_kp": 11.0}, "parameter servo_kp:", "[0, 10] N m s/rad"),
])
def test_invalid_parameters_at_start_up_exit_2_with_one_clear_line(node_env, tmp_path, parameters, needle,
                                                                   allowed):
    proc = NodeProcess("mpc3_differential", "differential_node", node_env, tmp_path, params_files=[PARAMS],
                       parameters=parameters)
    with proc:
        assert proc.proc.wait(30) == 2
        log = proc.log()
        errors = [line for line in log.splitlines() if "ERROR" in line]
        assert len(errors) == 1 and needle in errors[0] and allowed in errors[0]
        assert "Traceback" not in log


def test_a_non_finite_joint_state_gets_zero_torques_and_a_warning(node_env, tmp_path, harness):
    """A NaN track velocity is answered with zero torques (the lockstep goes on), the next good one normally."""
    with start(node_env, tmp_path) as proc:
        harness.wait_connected()
        harness.command(W_IN)
        harness.n += 1                  # only the torque reply answers it (no motor state, no gear speeds)
        stamp = round(harness.n * DT * 1e9)
        bad = harness.joint_state((math.nan, 1.2566, 1.2566), stamp)
        publish_until(lambda: harness.js_pub.publish(bad), lambda: stamp in harness.torques, 10.0, harness.spin,
                      "the reply to the NaN joint state")
        assert efforts(harness.torques[stamp]) == [0.0, 0.0, 0.0]
        wait_for(lambda: "track velocities not finite" in proc.log(), 10.0, harness.spin, "the NaN warning")
        reply, _ = harness.step((1.2566, 1.2566, 1.2566))     # still answering, with finite torques
        assert all(math.isfinite(e) for e in efforts(reply)) and any(e != 0.0 for e in efforts(reply))
        assert proc.proc.poll() is None
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_a_progress_without_a_finite_s_is_ignored_by_predefined(node_env, tmp_path, harness):
    from std_msgs.msg import Float64MultiArray

    with start(node_env, tmp_path, drivetrain="predefined") as proc:
        progress = harness.node.create_publisher(Float64MultiArray, "/mpc3/progress", 10)
        wait_for(lambda: progress.get_subscription_count() >= 1, 30.0, harness.spin, "the progress subscription")
        # NaN s, and no fields at all; sent again until the node has them (a sample sent before the node's side
        # of the match is complete is dropped: conftest.publish_until)
        def publish_both() -> None:
            for data in ([math.nan, 1.0, 0.0, 0.0, 0.0], []):
                progress.publish(Float64MultiArray(data=data))

        publish_until(publish_both, lambda: "without a finite s" in proc.log(), 10.0, harness.spin,
                      "the progress warning")
        assert proc.proc.poll() is None
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_the_servo_starts_from_the_load_the_sim_held_the_tracks_with(node_env, tmp_path, harness):
    """The sim settles the robot with its tracks held and sends the holding torques as the drive joints' effort in
    its first joint state: the node's first reply holds the same load (the 3-OOD: their mean on every track), with
    no command yet; after a reset (the stamp goes back) it starts again from the new state's load."""
    held = {"track_a": 0.27, "track_b": 0.30, "track_c": 0.29}

    def first_state(stamp_ns: int):
        msg = harness.joint_state((0.0, 0.0, 0.0), stamp_ns)
        msg.effort = [held.get(n, 0.0) for n in msg.name]
        return msg

    with start(node_env, tmp_path, side_gear_inertia=0.0) as proc:
        harness.wait_connected()
        for stamp_ns in (0, round(DT * 1e9)):
            if stamp_ns:   # a second start, after a step: the node resets and takes the load again
                harness.step((0.0, 0.0, 0.0), 2 * stamp_ns)
                held = {k: 0.8 * v for k, v in held.items()}
            msg = first_state(stamp_ns)
            publish_until(lambda msg=msg: harness.js_pub.publish(msg), lambda s=stamp_ns: s in harness.torques,
                          10.0, harness.spin, "the reply to the first joint state")
            mean = sum(held.values()) / 3.0
            assert efforts(harness.torques[stamp_ns]) == pytest.approx([mean] * 3, rel=1e-9)
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()
