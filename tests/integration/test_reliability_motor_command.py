"""Reliability of /mpc3/motor/command (std_msgs/Float64, rad/s) on the installed differential node, over DDS.

A test node plays the simulator (synthetic /joint_states, one torque reply awaited per stamp) and the user
(commands). Whatever comes in on the command topic, the node keeps answering, the motor torque stays within
`motor_torque_limit`, the limited setpoint within `max_speed`, and every refused or clamped value is logged with
the value and the reason, rate-limited.
"""

from __future__ import annotations

import math
import re
import signal
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import DIFFERENTIAL_DIAGNOSTICS, publish_until, send_command, wait_for
from mpc3_bringup.service_call import call_service

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params" / "differential.yaml"
TRACKS = ("track_a", "track_b", "track_c")
DT = 1.0 / 240.0
K, J = 20.0, 2.0             # the shipped params file's gear ratios
TORQUE_LIMIT = 0.25          # N m, motor_torque_limit in the shipped params file
MAX_SPEED = 20.0             # rad/s, max_speed in the shipped params file
WARN_PERIOD = 5.0            # s, the node's documented warning period

pytestmark = pytest.mark.ros


class FakeSim:
    """Publishes /joint_states and motor commands; records torque replies, motor states and diagnostics."""

    def __init__(self, context, command_publishers: int = 1):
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
        self.cmd_pubs = [self.node.create_publisher(Float64, "/mpc3/motor/command", qos)
                         for _ in range(command_publishers)]
        self.torques: dict[int, object] = {}
        self.motor: dict[int, object] = {}
        self.diagnostics: list = []
        self.subs = [
            self.node.create_subscription(JointState, "/mpc3/track_torque_command",
                                          lambda m: self.torques.__setitem__(self.key(m), m), deep),
            self.node.create_subscription(JointState, "/mpc3/motor/state",
                                          lambda m: self.motor.__setitem__(self.key(m), m), deep),
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, deep),
        ]
        self.n = 0
        self.commands_published = 0

    @staticmethod
    def key(msg) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def spin(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def wait_connected(self, proc: NodeProcess) -> None:
        wait_for(lambda: proc.proc.poll() is not None or (
            self.js_pub.get_subscription_count() >= 1
            and all(p.get_subscription_count() >= 1 for p in self.cmd_pubs)
            and all(s.get_publisher_count() >= 1 for s in self.subs)),
            30.0, self.spin, "the differential node to connect")
        assert proc.proc.poll() is None, proc.log()

    def command(self, value: float, publisher: int = 0) -> None:
        """Publish a motor command; the first of the test again every 2 s until the node's diagnostics show a
        command arrived (a repeated bad value is counted twice: no test counts the first one)."""
        def publish() -> None:
            self.cmd_pubs[publisher].publish(self.Float64(data=value))
            self.commands_published += 1

        send_command(publish, self.diagnostics, self.spin)

    def step(self, track_speed: float = 0.0):
        """One joint state with all three tracks at `track_speed` (rad/s); returns (torque reply, motor state)."""
        self.n += 1
        stamp_ns = round(self.n * DT * 1e9)
        msg = self.JointState(name=[*TRACKS, "module_a_slide"])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.position = [0.0] * 4
        msg.velocity = [track_speed] * 3 + [0.0]
        msg.effort = [0.0] * 4
        publish_until(lambda: self.js_pub.publish(msg), lambda: stamp_ns in self.torques and stamp_ns in self.motor,
                      10.0, self.spin, f"the reply to the joint state stamped {stamp_ns} ns")
        return self.torques.pop(stamp_ns), self.motor.pop(stamp_ns)

    def diag_values(self) -> dict[str, str] | None:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == DIFFERENTIAL_DIAGNOSTICS:
                    return {kv.key: kv.value for kv in status.values}
        return None

    def wait_diag(self, condition, what: str, timeout: float = 15.0, track_speed: float = 0.0) -> dict[str, str]:
        """Step (so the setpoint follows) until the newest diagnostics satisfy `condition`."""
        def ready() -> bool:
            values = self.diag_values()
            return values is not None and condition(values)

        wait_for(ready, timeout, lambda _: (self.step(track_speed), self.spin(0.01)), what)
        return self.diag_values()  # type: ignore[return-value]

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def fake_sim(rclpy_context):
    fake = FakeSim(rclpy_context, command_publishers=2)
    yield fake
    fake.close()


def start(node_env, tmp_path, **parameters) -> NodeProcess:
    return NodeProcess("mpc3_differential", "differential_node", node_env, tmp_path, params_files=[PARAMS],
                       parameters={"use_sim_time": False, "command_timeout": 0.0, "state_publish_divider": 1,
                                   **parameters})


def assert_within_limits(torque, motor, limit: float = TORQUE_LIMIT) -> None:
    """Motor torque within its limit and each track torque within k/(3j) of it (the 3-OOD split)."""
    tau_u = motor.effort[0]
    assert math.isfinite(tau_u) and abs(tau_u) <= limit * (1 + 1e-12), tau_u
    for tau in torque.effort:
        assert math.isfinite(tau) and abs(tau) <= K * limit / (3 * J) * (1 + 1e-9) + 1e-9, list(torque.effort)


def warnings(log: str, needle: str) -> list[str]:
    return [line for line in log.splitlines() if "WARN" in line and needle in line]


@pytest.mark.parametrize(("value", "text", "reason", "kept"), [
    (math.nan, "nan", "not finite", None),
    (math.inf, "inf", "not finite", None),
    (-math.inf, "-inf", "not finite", None),
    (1e9, "1e+09 rad/s", "beyond max_speed 20: clamped", MAX_SPEED),
    (-1e9, "-1e+09 rad/s", "beyond max_speed 20: clamped", -MAX_SPEED),
    (1.7976931348623157e308, "1.79769e+308 rad/s", "beyond max_speed 20: clamped", MAX_SPEED),
])
def test_each_bad_command_is_refused_or_clamped_logged_with_value_and_reason(node_env, tmp_path, fake_sim,
                                                                              value, text, reason, kept):
    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6) as proc:
        fake_sim.wait_connected(proc)
        fake_sim.command(5.0)
        fake_sim.wait_diag(lambda v: v["setpoint (rad/s)"] == "5", "the 5 rad/s command to be followed")
        fake_sim.command(value)
        expected = "5" if kept is None else f"{kept:g}"
        counter = "commands refused" if kept is None else "commands clamped"
        values = fake_sim.wait_diag(lambda v: v[counter] == "1" and v["setpoint (rad/s)"] == expected,
                                    f"{value!r} to be handled")
        assert values["command (rad/s)"] == expected
        for _ in range(20):
            assert_within_limits(*fake_sim.step(0.0))
        wait_for(lambda: warnings(proc.log(), f"motor command {text}"), 10.0, fake_sim.spin, "the warning")
        line = warnings(proc.log(), f"motor command {text}")[0]
        assert reason in line, line
        assert proc.proc.poll() is None
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_negative_and_zero_commands_are_followed_without_warnings(node_env, tmp_path, fake_sim):
    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6) as proc:
        fake_sim.wait_connected(proc)
        fake_sim.command(-7.5)
        fake_sim.wait_diag(lambda v: v["setpoint (rad/s)"] == "-7.5", "the reverse setpoint")
        torque, motor = fake_sim.step(0.0)
        assert motor.effort[0] < 0.0 and all(t < 0.0 for t in torque.effort)   # drives backwards
        assert_within_limits(torque, motor)
        fake_sim.command(0.0)
        fake_sim.wait_diag(lambda v: v["setpoint (rad/s)"] == "0", "the zero setpoint")
        # Shaft at rest and setpoint zero: the integral still holds the reverse push; it must not run away.
        for _ in range(50):
            assert_within_limits(*fake_sim.step(0.0))
        values = fake_sim.diag_values()
        assert values["commands refused"] == "0" and values["commands clamped"] == "0"
        assert not warnings(proc.log(), "motor command")
        assert proc.stop(signal.SIGINT) == 0


def test_setpoint_is_held_at_max_speed_even_against_a_huge_command(node_env, tmp_path, fake_sim):
    """With the shaft turning 1 rad/s faster than max_speed, a +1e9 command must make the servo brake."""
    shaft = MAX_SPEED + 1.0
    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6) as proc:
        fake_sim.wait_connected(proc)
        fake_sim.command(1e9)
        track = shaft * J / K
        fake_sim.wait_diag(lambda v: v["setpoint (rad/s)"] == "20", "the clamped setpoint", track_speed=track)
        for _ in range(10):
            torque, motor = fake_sim.step(track)
            assert motor.velocity[0] == pytest.approx(shaft)
            assert motor.effort[0] < 0.0, "the servo follows a setpoint above max_speed"
            assert_within_limits(torque, motor)
        # The limit is a run-time parameter: lowering it lowers the setpoint at once.
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = fake_sim.node.create_client(SetParameters, "/mpc3_differential/set_parameters")
        reply = call_service(client, SetParameters.Request(
            parameters=[Parameter("max_speed", value=3.0).to_parameter_msg()]), fake_sim.spin, timeout=20.0)
        assert reply.results[0].successful
        fake_sim.command(1e9)
        fake_sim.wait_diag(lambda v: v["setpoint (rad/s)"] == "3", "the new clamp", track_speed=track)
        assert proc.stop(signal.SIGTERM) == 0


def test_a_burst_of_thousands_of_bad_commands_keeps_the_node_bounded_and_the_log_short(node_env, tmp_path,
                                                                                       fake_sim):
    import time

    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6) as proc:
        fake_sim.wait_connected(proc)
        fake_sim.step(0.0)
        bad = (math.nan, math.inf, -math.inf, 1e12, -1e12, 5e3)
        sent, steps = 0, 0
        start_t = time.monotonic()
        while sent < 6000:                       # 6000 commands, 30 between two joint states
            for i in range(30):
                fake_sim.command(bad[(sent + i) % len(bad)])
            sent += 30
            torque, motor = fake_sim.step(0.0)
            steps += 1
            assert_within_limits(torque, motor)
        burst = time.monotonic() - start_t
        rate = sent / burst
        # The node is still consistent: it answers, its setpoint is within the limit, it counted what it got.
        values = fake_sim.wait_diag(lambda v: int(v["steps"]) >= steps, "diagnostics after the burst")
        assert abs(float(values["setpoint (rad/s)"])) <= MAX_SPEED
        # every command that arrived was bad: each one counted as refused (not finite) or clamped (too large)
        received, refused, clamped = (int(values[f"commands {k}"]) for k in ("received", "refused", "clamped"))
        # (received <= what was published: send_command sends the first one again until the node reports it)
        assert 0 < received <= fake_sim.commands_published and refused + clamped == received, values
        assert refused > 0 and clamped > 0, values
        assert proc.proc.poll() is None
        log = proc.log()
        # One warning per kind per 5 s at most (throttled), plus one for the start of each period.
        bound = 2 * (int(burst / WARN_PERIOD) + 2)
        lines = warnings(log, "motor command")
        print(f"burst: {sent} commands in {burst:.2f} s ({rate:.0f}/s), {len(lines)} warning lines "
              f"(bound {bound}); node counted refused {values['commands refused']}, "
              f"clamped {values['commands clamped']}")
        assert 1 <= len(lines) <= bound, "\n".join(lines)
        for line in lines:
            assert re.search(r"motor command \S+ (rad/s beyond max_speed 20: clamped|refused: not finite)", line)
        assert proc.stop(signal.SIGTERM) == 0
        assert "Traceback" not in proc.log()


def test_two_command_publishers_at_once_the_latest_wins_within_limits(node_env, tmp_path, fake_sim):
    with start(node_env, tmp_path, side_gear_inertia=0.0, max_acceleration=1e6) as proc:
        fake_sim.wait_connected(proc)
        seen: set[str] = set()
        first = len(fake_sim.diagnostics)
        for _ in range(20000):                   # until 3 diagnostics came in while both publish
            fake_sim.command(4.0, publisher=0)
            fake_sim.command(-9.0, publisher=1)
            torque, motor = fake_sim.step(0.0)
            assert_within_limits(torque, motor)
            if len(fake_sim.diagnostics) > first:
                seen.add(fake_sim.diag_values()["command (rad/s)"])
            if len(fake_sim.diagnostics) >= first + 3:
                break
        # Only ever one of the two values, never a mix or garbage.
        assert seen and seen <= {"4", "-9"}, seen
        # One publisher stops: the other one's value is followed (sent on every step: a last -9 of the other
        # publisher may still arrive after a few of these, from its own writer)
        def remaining_publisher_followed() -> bool:
            fake_sim.command(4.0, publisher=0)
            values = fake_sim.diag_values()
            return values is not None and values["setpoint (rad/s)"] == "4"

        fake_sim.wait_diag(lambda v: remaining_publisher_followed(), "the remaining publisher's command")
        assert not warnings(proc.log(), "motor command")
        assert proc.stop(signal.SIGTERM) == 0
