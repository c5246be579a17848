"""rclpy shell of the drivetrain: `ros2 run mpc3_differential differential_node`.

Answers every /joint_states with exactly one /mpc3/track_torque_command carrying the same stamp (the simulator
waits for it in lockstep), follows /mpc3/motor/command with the motor, and reports /mpc3/motor/state,
/mpc3/differential/gear_speeds and /diagnostics. All mechanics live in the pure modules of this package.
"""

from __future__ import annotations

import math
import signal
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String

from mpc3_common import interfaces as api
from mpc3_common.cli import EXIT_BUG, EXIT_OK, EXIT_USAGE, INPUT_ERRORS, one_line, report_bug
from mpc3_common.executors import make_executor
from mpc3_common.param_table import declare, refuse_change
from mpc3_common.run_info import DifferentialRunInfo, RunInfoError, SimRunInfo

from .drivetrains import TRACKS, Drivetrain, PredefinedDrivetrain, kim_schedule, make_drivetrain
from .params import SPEC, SPECS, check, drivetrain_params

WARN_PERIOD = 5.0  # s between repeats of one kind of warning
COMMAND_QOS = api.COMMAND_QOS.profile()
STREAM_QOS = api.STREAM_QOS.profile()
LATCHED_QOS = api.LATCHED_QOS.profile()


class StartupError(Exception):
    """A parameter or config that makes the node unusable: one line, exit code 2."""


class DifferentialNode(Node):
    def __init__(self, **kwargs):
        super().__init__(api.DIFFERENTIAL_NODE, **kwargs)
        self.values: dict[str, object] = {}
        for spec in SPECS:
            try:
                value = declare(self, spec)
            except ValueError as exc:
                raise StartupError(str(exc)) from None
            reason = check(spec.name, value)
            if reason:
                raise StartupError(f"parameter {spec.name}: {reason}")
            self.values[spec.name] = value
        self.drivetrain = self._build_drivetrain()
        # predefined: no torque reply until the sim's network is known (_on_sim_run_info)
        self._waiting_for_network = isinstance(self.drivetrain, PredefinedDrivetrain)

        self._torque_msg = JointState(name=list(TRACKS))
        self._motor_msg = JointState(name=[api.INPUT_SHAFT_JOINT])
        self._gear_msg = JointState()
        self._w = np.zeros(3)
        self._names_key: list[str] | None = None
        self._track_index: tuple[int, int, int] | None = None
        self._last_stamp: float | None = None
        self._steps = 0
        self._resets = 0
        self._missing = 0
        self._received = 0
        self._refused = 0
        self._clamped = 0
        self._command = 0.0
        self._command_time: float | None = None
        self._divider = int(self.values["state_publish_divider"])
        self._timeout = float(self.values["command_timeout"])

        self._torque_pub = self.create_publisher(JointState, api.TRACK_TORQUE_COMMAND, STREAM_QOS)
        self._motor_pub = self.create_publisher(JointState, api.MOTOR_STATE, STREAM_QOS)
        self._gear_pub = self.create_publisher(JointState, api.GEAR_SPEEDS, STREAM_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, api.DIAGNOSTICS, api.DIAGNOSTICS_QOS.profile())
        self._run_info_pub = self.create_publisher(String, api.DIFFERENTIAL_RUN_INFO, LATCHED_QOS)
        self._run_info_pub.publish(String(data=DifferentialRunInfo(
            self.drivetrain.name, float(self.values["k"]), float(self.values["j"])).to_json()))
        self.create_subscription(JointState, api.JOINT_STATES, self._on_joint_states, COMMAND_QOS)
        self.create_subscription(Float64, api.MOTOR_COMMAND, self._on_command, COMMAND_QOS)
        if isinstance(self.drivetrain, PredefinedDrivetrain):
            self.create_subscription(Float64MultiArray, api.PROGRESS, self._on_progress, COMMAND_QOS)
            self.create_subscription(String, api.SIM_RUN_INFO, self._on_sim_run_info, LATCHED_QOS)
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(f"drivetrain {self.drivetrain.name} ready")

    def _build_drivetrain(self) -> Drivetrain:
        name = str(self.values["drivetrain"])
        params = drivetrain_params(self.values)
        try:
            return make_drivetrain(name, params)
        except ValueError as exc:
            raise StartupError(f"drivetrain '{name}': {exc}") from None

    # --- callbacks (hot path: /joint_states) --------------------------------------------------------------
    def _on_sim_run_info(self, msg: String) -> None:
        """predefined: the bend speeds along the network the sim runs in (its owner publishes it, latched)."""
        try:
            network = SimRunInfo.from_json(msg.data).pipe_network()
        except RunInfoError as exc:
            self.get_logger().error(f"cannot compute the predefined bend speeds: {exc}")
            return
        assert isinstance(self.drivetrain, PredefinedDrivetrain)
        self.drivetrain.schedule = kim_schedule(network, self.drivetrain.params.design_orientation)
        self._waiting_for_network = False
        self.get_logger().info("predefined: bend speeds computed for the sim's network")

    def _on_joint_states(self, msg: JointState) -> None:
        if self._waiting_for_network:
            self.get_logger().warning(f"predefined: no network from {api.SIM_RUN_INFO} yet: no torque reply",
                                      throttle_duration_sec=WARN_PERIOD)
            return
        names = msg.name
        if names != self._names_key:
            self._names_key = list(names)
            try:
                self._track_index = tuple(names.index(t) for t in TRACKS)  # type: ignore[assignment]
            except ValueError:
                self._track_index = None
        idx = self._track_index
        vel = msg.velocity
        if idx is None or len(vel) <= max(idx):
            self._missing += 1
            self.get_logger().warning(
                f"{api.JOINT_STATES} without velocities of {', '.join(TRACKS)}: no torque reply",
                throttle_duration_sec=WARN_PERIOD)
            return
        w = self._w
        w[0], w[1], w[2] = vel[idx[0]], vel[idx[1]], vel[idx[2]]
        stamp = msg.header.stamp
        t = stamp.sec + 1e-9 * stamp.nanosec
        out = self._torque_msg
        out.header.stamp = stamp
        if not (math.isfinite(w[0]) and math.isfinite(w[1]) and math.isfinite(w[2])):
            self.get_logger().warning(f"{api.JOINT_STATES} track velocities not finite {w.tolist()}: zero torques",
                                      throttle_duration_sec=WARN_PERIOD)
            out.effort = [0.0, 0.0, 0.0]
            out.velocity = [0.0, 0.0, 0.0]
            self._torque_pub.publish(out)
            return
        last = self._last_stamp
        if last is None or t < last:
            if last is not None:
                self.drivetrain.reset()
                self._resets += 1
            dt = 0.0
            eff = msg.effort
            if len(eff) > max(idx):
                # the sim's effort at its start is the load that held the tracks while it settled the robot
                self.drivetrain.start_from_load(np.array([eff[idx[0]], eff[idx[1]], eff[idx[2]]]))
        else:
            dt = t - last
        self._last_stamp = t
        torques = self.drivetrain.step(w, self._current_command(), dt)
        out.effort = torques.tolist()
        out.velocity = self.drivetrain.output_speed_estimate.tolist()
        self._torque_pub.publish(out)
        self._steps += 1
        if self._steps % self._divider == 0:
            self._publish_state(stamp)

    def _command_stale(self, now: float) -> bool:
        """No command for longer than command_timeout (wall clock), or none yet; never with a timeout of 0."""
        return self._timeout > 0.0 and (self._command_time is None or now - self._command_time > self._timeout)

    def _current_command(self) -> float:
        if self._command_time is None or self._command_stale(time.monotonic()):
            return 0.0
        return self._command

    def _publish_state(self, stamp) -> None:
        m = self.drivetrain.motor_state
        msg = self._motor_msg
        msg.header.stamp = stamp
        msg.position = [m.position]
        msg.velocity = [m.velocity]
        msg.effort = [m.effort]
        self._motor_pub.publish(msg)
        report = self.drivetrain.gear_report()
        g = self._gear_msg
        g.header.stamp = stamp
        g.name = list(report.names)
        g.velocity = report.speeds.tolist()
        g.effort = report.torques.tolist()
        self._gear_pub.publish(g)

    def _on_command(self, msg: Float64) -> None:
        value = msg.data
        self._received += 1
        if not math.isfinite(value):
            self._refused += 1
            self.get_logger().warning(f"motor command {value!r} refused: not finite; keeping {self._command:g} rad/s",
                                      throttle_duration_sec=WARN_PERIOD)
            return
        limit = float(self.values["max_speed"])
        if abs(value) > limit:
            self._clamped += 1
            self.get_logger().warning(f"motor command {value:g} rad/s beyond max_speed {limit:g}: clamped",
                                      throttle_duration_sec=WARN_PERIOD)
            value = math.copysign(limit, value)
        now = time.monotonic()
        # the first command (or the first after a stale spell) is reported at once, not at the next 1 Hz
        # update: whoever started the motor can see it was taken before it lets the sim run
        news = self._command_time is None or self._command_stale(now)
        self._command = value
        self._command_time = now
        if news:
            self._publish_diagnostics()

    def _on_progress(self, msg: Float64MultiArray) -> None:
        s = api.PROGRESS_LAYOUT.read(msg.data)["s"]
        if not math.isfinite(s):
            self.get_logger().warning(f"{api.PROGRESS} without a finite s: ignored", throttle_duration_sec=WARN_PERIOD)
            return
        assert isinstance(self.drivetrain, PredefinedDrivetrain)
        self.drivetrain.set_arc_length(s)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        new = dict(self.values)
        for p in parameters:
            if p.name not in SPEC:
                continue
            reason = refuse_change(SPEC, p.name, p.value, self.values[p.name])
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            new[p.name] = SPEC[p.name].typed(p.value)
        self.values = new
        self._divider = int(new["state_publish_divider"])
        self._timeout = float(new["command_timeout"])
        self.drivetrain.retune(drivetrain_params(new))
        return SetParametersResult(successful=True)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=api.DIFFERENTIAL_STATUS, hardware_id=api.DIFFERENTIAL_NODE)
        m = self.drivetrain.motor_state
        now = time.monotonic()
        age = math.inf if self._command_time is None else now - self._command_time
        stale = self._command_stale(now)
        if self._steps == 0:
            status.level, status.message = DiagnosticStatus.WARN, f"no {api.JOINT_STATES} yet"
        elif stale:
            status.level, status.message = DiagnosticStatus.WARN, "no recent motor command: holding zero speed"
        elif m.saturated:
            status.level, status.message = DiagnosticStatus.WARN, "motor torque saturated"
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        pairs = {
            "drivetrain": self.drivetrain.name,
            "command (rad/s)": f"{self._command:.6g}",
            api.KEY_COMMAND_AGE: api.COMMAND_AGE_NEVER if self._command_time is None else f"{age:.3f}",
            "setpoint (rad/s)": f"{m.setpoint:.6g}",
            "input shaft speed (rad/s)": f"{m.velocity:.6g}",
            "motor torque (N m)": f"{m.effort:.6g}",
            "motor saturated": str(m.saturated).lower(),
            "steps": str(self._steps),
            "resets": str(self._resets),
            "joint states without tracks": str(self._missing),
            "commands received": str(self._received),
            "commands refused": str(self._refused),
            "commands clamped": str(self._clamped),
        }
        status.values = [KeyValue(key=k, value=v) for k, v in pairs.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    # Our own SIGINT/SIGTERM handlers only raise a flag the loop checks; rclpy's default handlers would shut the
    # context down under our feet (a signal during start-up then fails inside create_publisher).
    rclpy.init(args=api.with_clock_remap(sys.argv if args is None else args),
               signal_handler_options=SignalHandlerOptions.NO)
    stop = False

    def on_signal(signum, frame) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    code = EXIT_OK
    try:
        try:
            node = DifferentialNode()
        except (StartupError, *INPUT_ERRORS) as exc:
            rclpy.logging.get_logger(api.DIFFERENTIAL_NODE).error(one_line(exc))
            return EXIT_USAGE
        executor = make_executor(str(node.values["executor"]), node.context)
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a bug: its traceback and a request for a report, then a clean exit
        report_bug(api.DIFFERENTIAL_NODE, exc)
        code = EXIT_BUG
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
