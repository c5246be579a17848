"""rclpy shell `mpc3_monitor`: per-track slip metrics and health from the sim's topics, and a rosbag2 of the run.

Every topic is discovered periodically and subscribed raw (serialized CDR): the bytes go unchanged into the bag
(timestamp = receive time on the node's clock, i.e. sim time with use_sim_time), and the few topics the metrics
need are deserialized from the same bytes. Diagnostics, discovery and flushing run on steady-clock timers, so
they go on when the sim (the clock source) is dead.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import datetime
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, MultiArrayDimension, String

from mpc3_common import interfaces as api
from mpc3_common.cli import EXIT_BUG, EXIT_OK, EXIT_USAGE, INPUT_ERRORS, one_line, report_bug
from mpc3_common.executors import make_executor
from mpc3_common.param_table import declare_validated, first_line, refuse_change
from mpc3_common.run_info import DifferentialRunInfo, SimRunInfo
from mpc3_common.wall_features import feature_label

from . import cdr_fields as cdr
from . import metrics as m
from .health import ERROR, OK, STALE, ContactLossWatch, PeerWatch, StallWatch, track_level
from .monitor_params import SPEC_BY_NAME, SPECS, MonitorParams, validate
from .recorder import BagRecorder, LogClock, RecorderError, default_bag_path, environment_custom_data, package_version
from .topic_discovery import is_hidden, message_class, subscription_qos, to_rosbags_qos

TRACKS = api.TRACK_NAMES
METRIC_FIELDS = api.MONITOR_TRACK_FIELDS.fields
PUB_QOS = api.DIAGNOSTICS_QOS.profile()
WARN_PERIOD = 2.0  # s wall between two warnings of one kind
SPIN_TIMEOUT = 0.1  # s wall: the main loop's wait (no busy loop)


class StartupError(Exception):
    """A broken config file, parameter or bag path at start-up: one line, exit code 2."""


def _stamp_s(stamp: TimeMsg) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def git_revision() -> str:
    """`git rev-parse HEAD` of the source tree: where this module lives (a build inside the repo) or the cwd."""
    for where in (Path(__file__).resolve().parent, Path.cwd()):
        try:
            out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5)
        except (OSError, subprocess.SubprocessError):
            continue
        rev = out.stdout.strip()
        if out.returncode == 0 and rev:
            return rev
    return "unknown"


class RateLimitedLog:
    def __init__(self, logger, period: float = WARN_PERIOD):
        self.logger, self.period, self.last = logger, period, {}

    def warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self.last.get(key, -math.inf) >= self.period:
            self.last[key] = now
            self.logger.warning(text)


class TrackInputs:
    """The latest raw signals of the three tracks (NaN until received)."""

    def __init__(self) -> None:
        nan3 = lambda: np.full(3, np.nan)  # noqa: E731
        self.omega, self.fx, self.fy, self.fz = nan3(), nan3(), nan3(), nan3()
        self.slide_x, self.slide_y, self.ground = nan3(), nan3(), nan3()
        self.progress: tuple[float, int, float] | None = None  # s, section, mu


class MonitorNode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__(api.MONITOR_NODE, **node_kwargs)
        self.params = self._declare_and_validate()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.log = RateLimitedLog(self.get_logger())
        self.network: Any = None   # the PipeNetwork of the theory speeds: from the sim's run info
        self.sim_run_info: SimRunInfo | None = None
        self.drivetrain: str | None = None   # from the differential's run info
        self.inputs = TrackInputs()
        self.contact = [ContactLossWatch(self.params.contact_min_force, self.params.contact_loss_debounce)
                        for _ in TRACKS]
        self.stall = StallWatch(self.params.stall_distance, self.params.stall_time)
        self.finished = False           # /mpc3/finished: the body has left the pipe
        self.finish_written_s = math.nan    # m, the s written into the bag as the finish (NaN: none yet)
        self.peers = PeerWatch(self.params.peer_timeout, time.monotonic())
        self.motor_command = 0.0
        self.latest: m.TrackMetrics | None = None
        self.latest_theory = np.full(3, np.nan)
        self.latest_ape = np.full(3, np.nan)
        self.last_metrics_t: float | None = None
        self.metrics_published = 0
        self.recorder_error: str | None = None
        self.subscriptions_: dict[str, Any] = {}
        self.skipped_topics: dict[str, str] = {}
        self.recorder = self._open_recorder() if self.params.record else None
        self.log_clock = LogClock()     # log times that never go back, over resets and restarted sims

        self.pub_tracks = self.create_publisher(Float64MultiArray, api.MONITOR_TRACKS, PUB_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, api.DIAGNOSTICS, PUB_QOS)
        self.tracks_msg = Float64MultiArray()
        self.tracks_msg.layout.dim = [
            MultiArrayDimension(label=",".join(TRACKS), size=3, stride=3 * len(METRIC_FIELDS)),
            MultiArrayDimension(label=",".join(METRIC_FIELDS), size=len(METRIC_FIELDS), stride=len(METRIC_FIELDS)),
        ]
        handlers: dict[str, Callable[[bytes], None]] = {
            api.CLOCK: self._on_clock, api.JOINT_STATES: self._on_joint_states,
            api.TRACK_TORQUE_COMMAND: self._on_torque, api.PROGRESS: self._on_progress,
            api.MOTOR_COMMAND: self._on_motor_command, api.SIM_RUN_INFO: self._on_sim_run_info,
            api.DIFFERENTIAL_RUN_INFO: self._on_differential_run_info, api.FINISHED: self._on_finished,
        }
        for i in range(len(TRACKS)):
            handlers[api.TRACK_CONTACTS[i]] = partial(self._on_contact, i)
            handlers[api.TRACK_CONTACT_VELOCITIES[i]] = partial(self._on_contact_velocity, i)
        # keyed by the names as this node resolves them (namespace, remaps)
        self.handlers = {self.resolve_topic_name(name): h for name, h in handlers.items()}
        ns = self.get_namespace().rstrip("/")
        self.own_prefix = f"{ns}/" if ns else "/"   # under a namespace only its topics are recorded

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.timers_ = [
            self.create_timer(self.params.diagnostics_period, self._publish_diagnostics, clock=self.steady),
            self.create_timer(self.params.discovery_period, self._discover, clock=self.steady),
        ]
        if self.recorder is not None:
            self.timers_.append(self.create_timer(self.params.flush_interval, self.flush_bag, clock=self.steady))
        self._discover()
        self.get_logger().info(
            f"monitoring; network and orientation from {self.resolve_topic_name(api.SIM_RUN_INFO)}; "
            + (f"recording {self.params.storage} bag {self.recorder.path}" if self.recorder else "not recording"))

    # ---- set-up ---------------------------------------------------------------------------------------------
    def _declare_and_validate(self) -> MonitorParams:
        try:
            return declare_validated(self, SPECS, validate)
        except ValueError as exc:
            raise StartupError(str(exc)) from None

    def _custom_data(self) -> dict[str, str]:
        p = self.params
        data = {
            "mpc3.scenario": p.scenario, "mpc3.version": package_version(api.MONITOR_NODE),
            "mpc3.git_revision": git_revision(), "mpc3.namespace": self.get_namespace(),
        }
        data.update(environment_custom_data())
        return data

    def _open_recorder(self) -> BagRecorder:
        p = self.params
        path = Path(p.bag_path) if p.bag_path else default_bag_path(p.runs_dir, p.scenario, datetime.now())
        if path.exists():
            raise StartupError(f"parameter bag_path: {path} exists already (a bag is never overwritten)")
        try:
            return BagRecorder(path, storage=p.storage, custom_data=self._custom_data()).open()
        except (RecorderError, OSError) as exc:
            raise StartupError(f"parameter bag_path: {path}: {first_line(exc)}") from None

    def _on_set_parameters(self, params) -> SetParametersResult:
        for param in params:
            reason = refuse_change(SPEC_BY_NAME, param.name, param.value, getattr(self.params, param.name, None))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        values = {**self.params.__dict__, **{p.name: p.value for p in params if p.name in SPEC_BY_NAME}}
        new, problems = validate(values)
        if new is None:
            name, reason = problems[0]
            return SetParametersResult(successful=False, reason=f"{name}: {reason}")
        self.params = new
        for watch in self.contact:
            watch.min_force, watch.debounce = new.contact_min_force, new.contact_loss_debounce
        self.stall.distance, self.stall.window = new.stall_distance, new.stall_time
        self.peers.timeout = new.peer_timeout
        return SetParametersResult(successful=True)

    # ---- recording ------------------------------------------------------------------------------------------
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscriptions_ or topic in self.skipped_topics or is_hidden(topic):
                continue
            if not topic.startswith(self.own_prefix):
                continue
            if not self.recorder and topic not in self.handlers:
                continue
            if len(types) != 1:
                self.log.warn(f"types:{topic}", f"not recording {topic}: several types {types}")
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # subscribers only: wait for a publisher to learn its QoS
            self._subscribe(topic, types[0], [i.qos_profile for i in infos])

    def _subscribe(self, topic: str, type_name: str, offered: list[QoSProfile]) -> None:
        try:
            cls = message_class(type_name)
            if self.recorder is not None:
                self.recorder.add_topic(topic, type_name, [to_rosbags_qos(q) for q in offered])
        except (ImportError, RecorderError) as exc:
            self.skipped_topics[topic] = first_line(exc)
            self.get_logger().warning(f"not recording {topic} ({type_name}): {first_line(exc)}")
            return
        qos = subscription_qos(offered, self.params.history_depth)
        self.subscriptions_[topic] = self.create_subscription(
            cls, topic, partial(self._on_raw, topic, self.handlers.get(topic)), qos, raw=True)

    def _on_raw(self, topic: str, handler: Callable[[bytes], None] | None, data: bytes) -> None:
        if self.recorder is not None and self.recorder.is_open:
            try:
                self.recorder.write(topic, self.log_clock(self.get_clock().now().nanoseconds), data)
            except Exception as exc:  # a full disk must not kill the metrics
                self.recorder_error = first_line(exc)
                self.log.warn("write", f"bag write failed: {self.recorder_error}")
        if handler is not None:
            try:
                handler(data)
            except Exception as exc:  # malformed input: warn, never crash
                self.log.warn(f"handle:{topic}", f"cannot use a message on {topic}: {first_line(exc)}")

    def flush_bag(self) -> None:
        """Make what is recorded so far durable (every flush_interval, and first thing on SIGINT / SIGTERM)."""
        if self.recorder is None or not self.recorder.is_open:
            return
        try:
            self.recorder.flush()
        except Exception as exc:
            self.recorder_error = first_line(exc)
            self.log.warn("flush", f"bag flush failed: {self.recorder_error}")

    def close_bag(self) -> None:
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.close()
            self.get_logger().info(f"bag closed: {self.recorder.path} ({self.recorder.message_count} messages)")

    # ---- inputs ---------------------------------------------------------------------------------------------
    def _sim_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_clock(self, data: bytes) -> None:
        try:
            ns = cdr.clock_ns(data)
        except ValueError:
            c = deserialize_message(data, ClockMsg).clock
            ns = c.sec * 1_000_000_000 + c.nanosec
        self.peers.on_clock(time.monotonic(), ns)

    def _on_sim_run_info(self, data: bytes) -> None:
        """The sim's facts of the run: the theory's network, and the bag's record of network, robot and mu."""
        info = SimRunInfo.from_json(deserialize_message(data, String).data)
        self.network = info.pipe_network()
        self.sim_run_info = info
        features = "; ".join(feature_label(f) for f in self.network.features) or "none"
        self._set_custom_data({"mpc3.network_config": info.network_config, "mpc3.robot_config": info.robot_config,
                               "mpc3.orientation_deg": f"{info.orientation_deg:g}", api.BAG_WALL_FEATURES: features})

    def _on_differential_run_info(self, data: bytes) -> None:
        info = DifferentialRunInfo.from_json(deserialize_message(data, String).data)
        self.drivetrain = info.drivetrain
        self._set_custom_data({api.BAG_DRIVETRAIN: info.drivetrain,
                               **{key: f"{value:g}" for key, value in ((api.BAG_GEAR_K, info.k),
                                                                      (api.BAG_GEAR_J, info.j)) if value is not None}})

    def _on_finished(self, data: bytes) -> None:
        """The end of the run, written into the bag's metadata: when (sim time) and where (s) it happened."""
        self.finished = bool(deserialize_message(data, Bool).data)
        if not self.finished:
            return                                      # a reset run starts over: its end is still to come
        self._write_finish()

    def _out_of_pipe(self, s: float) -> bool:
        """The body's centre at arc length `s` is past either end of the network (False for NaN)."""
        return s > self.network.length or s < 0.0

    def _write_finish(self) -> None:
        s = self.inputs.progress[0] if self.inputs.progress is not None else math.nan
        self.finish_written_s = s
        self._set_custom_data({api.BAG_FINISHED_SIM_TIME: f"{self._sim_now():.6f}", api.BAG_FINISHED_S: f"{s:.6f}"})

    def _set_custom_data(self, values: dict[str, str]) -> None:
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.set_custom_data(values)

    def _on_torque(self, data: bytes) -> None:
        self.peers.on_torque(time.monotonic())

    def _on_motor_command(self, data: bytes) -> None:
        try:
            value = cdr.float64(data)
        except ValueError:
            value = deserialize_message(data, Float64).data
        if not math.isfinite(value):
            self.log.warn("motor", f"ignoring a non-finite motor command {value}")
            return
        self.motor_command = value

    def _on_progress(self, data: bytes) -> None:
        values = deserialize_message(data, Float64MultiArray).data
        if len(values) < 3 or not all(math.isfinite(v) for v in values[:3]):
            self.log.warn("progress", f"ignoring a malformed {api.PROGRESS} {list(values)[:4]}")
            return
        fields = api.PROGRESS_LAYOUT.read(values)
        s, section, mu = fields["s"], int(fields["section_index"]), fields["mu"]
        self.inputs.progress = (s, section, mu)
        if not self.finished:       # out of the pipe the robot stops by design (the sim's at_end)
            self.stall.update(self._sim_now(), s, self.motor_command != 0.0)
        elif self.network is not None and not self._out_of_pipe(self.finish_written_s) and self._out_of_pipe(s):
            # /mpc3/finished came in before the same step's progress sample (another topic, another writer): the
            # end is where that sample says
            self._write_finish()

    def _on_contact(self, i: int, data: bytes) -> None:
        try:
            t, (fx, fy, fz) = cdr.wrench_stamped_force(data)
        except ValueError:
            msg = deserialize_message(data, WrenchStamped)
            t, (fx, fy, fz) = _stamp_s(msg.header.stamp), (msg.wrench.force.x, msg.wrench.force.y,
                                                          msg.wrench.force.z)
        self.inputs.fx[i], self.inputs.fy[i], self.inputs.fz[i] = fx, fy, fz
        self.contact[i].update(t, fz)

    def _on_contact_velocity(self, i: int, data: bytes) -> None:
        try:
            _, linear, angular = cdr.twist_stamped(data)
        except ValueError:
            tw = deserialize_message(data, TwistStamped).twist
            linear, angular = (tw.linear.x, tw.linear.y, tw.linear.z), (tw.angular.x, tw.angular.y, tw.angular.z)
        self.inputs.slide_x[i], self.inputs.slide_y[i], self.inputs.ground[i] = linear[0], linear[1], angular[0]

    def _on_joint_states(self, data: bytes) -> None:
        try:
            t, names, velocity = cdr.joint_state_velocities(data)
        except ValueError:
            msg = deserialize_message(data, JointState)
            t, names, velocity = _stamp_s(msg.header.stamp), list(msg.name), tuple(msg.velocity)
        last = self.last_metrics_t
        if last is None or t < last or t - last >= 1.0 / self.params.metrics_rate_hz - 1e-9:
            for k, name in enumerate(names):
                if name in TRACKS and k < len(velocity):
                    self.inputs.omega[TRACKS.index(name)] = velocity[k]
            self.last_metrics_t = t
            self._publish_metrics()

    # ---- outputs --------------------------------------------------------------------------------------------
    def _publish_metrics(self) -> None:
        x = self.inputs
        thresholds = m.SlipThresholds(slip_ratio=self.params.slip_warn_threshold,
                                      min_normal_force=self.params.contact_min_force)
        tm = m.evaluate_tracks(x.omega, x.ground, x.slide_x, x.slide_y, x.fx, x.fy, x.fz, thresholds)
        theory = np.full(3, np.nan)
        if self.network is not None and x.progress is not None and np.all(np.isfinite(tm.ground_speed)):
            s, _, mu = x.progress
            theory = m.theoretical_speeds(self.network, s, mu, m.reference_speed(tm.ground_speed))
        ape = m.absolute_percentage_error(tm.ground_speed, theory)
        self.latest, self.latest_theory, self.latest_ape = tm, theory, ape
        rows = np.column_stack([tm.track_speed, tm.ground_speed, tm.slip, tm.state.astype(float), tm.skid_speed,
                                theory, ape, tm.normal_force])
        self.tracks_msg.data = rows.ravel().tolist()
        self.pub_tracks.publish(self.tracks_msg)
        self.metrics_published += 1

    def _status(self, name: str, level: int, message: str, values: dict[str, object]) -> DiagnosticStatus:
        return DiagnosticStatus(level=bytes([level]), name=api.MONITOR_STATUS_PREFIX + name, message=message,
                                hardware_id="mpc3",
                                values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        statuses = []
        stalled = self.stall.stalled
        for i, name in enumerate(TRACKS):
            tm = self.latest
            state = None if tm is None else int(tm.state[i])
            slip = math.nan if tm is None else float(tm.slip[i])
            level, message = track_level(state, slip, self.contact[i].lost, stalled)
            if self.finished:           # out of the pipe: no contact, no progress, and rightly so
                level, message = OK, "finished: the body has left the pipe"
            values: dict[str, object] = {"slip_ratio": slip, "normal_force": float(self.inputs.fz[i]),
                                         "state": m.ContactState(state).name.lower() if state is not None else "",
                                         "theory_speed": float(self.latest_theory[i]),
                                         "ape_percent": float(self.latest_ape[i]), "stalled": stalled}
            if tm is not None:
                values.update(track_speed=float(tm.track_speed[i]), ground_speed=float(tm.ground_speed[i]),
                              lateral_skid=float(tm.skid_speed[i]))
            statuses.append(self._status(name, level, message, values))
        level, message = self.peers.differential(now)
        statuses.append(self._status("differential", level, message, {}))
        level, message = self.peers.sim(now)
        statuses.append(self._status("sim", level, message, {"clock_ns": self.peers.last_clock_value}))
        statuses.append(self._recorder_status())
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def _recorder_status(self) -> DiagnosticStatus:
        if self.recorder is None:
            return self._status("recorder", OK, "not recording", {})
        values: dict[str, object] = {api.KEY_RECORDER_BAG: str(self.recorder.path), "storage": self.recorder.storage,
                                     api.KEY_RECORDER_MESSAGES: self.recorder.message_count,
                                     api.KEY_RECORDER_FLUSHED: self.recorder.flushed_count}
        values.update({api.recorder_count_key(t): n for t, n in self.recorder.counts.items()})
        values.update({f"skipped {t}": why for t, why in self.skipped_topics.items()})
        if self.recorder_error:
            return self._status("recorder", ERROR, f"recording failed: {self.recorder_error}", values)
        if not self.recorder.is_open:
            return self._status("recorder", STALE, "bag closed", values)
        return self._status("recorder", OK, f"recording {len(self.recorder.counts)} topics", values)

    @property
    def messages_recorded(self) -> int:
        return self.recorder.message_count if self.recorder is not None else 0


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return "" if value is None else str(value)


DRAIN_QUIET = 0.25   # s wall without a recorded message: the queues are empty


def drain(node: MonitorNode, executor: Any, timeout: float, quiet: float = DRAIN_QUIET,
          clock: Callable[[], float] = time.monotonic) -> None:
    """Record what is still queued: spin until nothing was recorded for `quiet` s, at most `timeout` s (wall, by
    `clock`).

    Quiet is measured in time, not in spins: a spin may serve a callback that records nothing (the clock of
    use_sim_time, a timer), and counting those as quiet closed a bag about 1,300 messages (7 s of sim time)
    short when the monitor had fallen behind a fast lockstep run."""
    now = clock()
    deadline, last = now + timeout, now
    before = node.messages_recorded
    while now < deadline and now - last < quiet:
        executor.spin_once(timeout_sec=0.05)
        now = clock()
        if node.messages_recorded != before:
            before, last = node.messages_recorded, now


def main(args: list[str] | None = None) -> int:
    stop = {"requested": False}

    def on_signal(signum, frame) -> None:
        stop["requested"] = True

    # Our own handlers for both signals: the loop then drains the queues and closes the bag before shutdown.
    rclpy.init(args=api.with_clock_remap(sys.argv if args is None else args),
               signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node: MonitorNode | None = None
    executor: Any = None
    code = EXIT_OK
    try:
        try:
            node = MonitorNode()
        except (StartupError, *INPUT_ERRORS) as exc:
            rclpy.logging.get_logger(api.MONITOR_NODE).error(one_line(exc))
            return EXIT_USAGE
        executor = make_executor(node.params.executor, node.context)
        executor.add_node(node)
        while not stop["requested"] and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        if rclpy.ok():
            # durable before the drain: a SIGKILL during it (a second, harder stop) then loses only what the drain
            # adds, not all since the last periodic flush
            node.flush_bag()
            drain(node, executor, node.params.drain_timeout)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a bug: the bag is still closed below, then the report
        report_bug(api.MONITOR_NODE, exc)
        code = EXIT_BUG
    finally:
        if node is not None:
            node.close_bag()
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
