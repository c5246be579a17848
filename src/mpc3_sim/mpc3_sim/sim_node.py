"""`ros2 run mpc3_sim sim_node`: the ROS shell around the PyBullet world (mpc3_sim.world.SimWorld).

The node is the clock source: every stamp is step_count / physics_rate as integer nanoseconds. It runs its own
loop (no timers): per control step publish /clock and /joint_states, collect the torque command (lockstep: the
reply to that stamp, bounded by torque_timeout; realtime: the latest one, paced by the wall clock), step the
physics `substeps` times, and publish the decimated topics on their ticks of sim time.
"""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from mpc3_common import interfaces as api
from mpc3_common.cli import EXIT_BUG, EXIT_OK, EXIT_USAGE, INPUT_ERRORS, one_line, report_bug
from mpc3_common.executors import make_executor
from mpc3_common.param_table import declare_validated, refuse_change

from . import sim_messages as sm
from .lockstep import (
    Decimator,
    FactorMeter,
    LatestTorques,
    RateLimiter,
    RealtimePacer,
    ReplyInbox,
    RoundTripStats,
    SimClock,
    SteppingWall,
    parse_torque_command,
)
from .markers import RobotMarkers, pipe_markers
from .sim_params import SPEC_BY_NAME, SPECS, SimParams, validate, world_settings_values

STREAM_QOS = api.STREAM_QOS.profile()
LATCHED_QOS = api.LATCHED_QOS.profile()
WARN_PERIOD = 2.0          # s wall, between two warnings of one kind
DIAGNOSTICS_PERIOD = 1.0   # s wall
IDLE_SPIN = 0.05           # s wall, executor wait while holding or paused
# s wall: the first state after arming is sent again this often until it is answered. Discovery is per side: the
# sim sees the differential's torque writer before that writer has matched the sim's reader, and a reply
# written into that gap is lost (volatile). The differential answers a repeated stamp with dt = 0.
FIRST_REPLY_RESEND = 0.05
# s wall: before the first step the sim waits until every node that the contract names as a subscriber of
# /joint_states (interfaces.TOPICS: the differential, the monitor) and that is in the graph has subscribed to it,
# and until its state publishers have matched every subscription the graph shows: a monitor started first looks for
# new topics every discovery_period (and then subscribes to all it finds at once) and would otherwise miss the
# start. No longer than this: a subscription whose QoS cannot match (a latched echo of a volatile topic) never does.
MATCH_WAIT = 2.0
CENTRELINE_STEP = 0.01     # m between centreline marker points


class StartupError(Exception):
    """A broken config file or parameter at start-up: one line, exit code 2."""


@dataclass
class Counters:
    steps: int = 0              # control steps done since start (not reset)
    timeouts: int = 0           # lockstep replies that did not come in time / realtime torques too old
    refused: int = 0            # torque commands refused (non-finite, malformed)
    limp_steps: int = 0         # control steps run with zero torque
    first_state_resends: int = 0  # the first state after arming sent again (its reply lost in discovery)


def build_world(params: SimParams) -> Any:
    """The SimWorld for these parameters; config problems raise ConfigError (file, key, reason)."""
    from mpc3_common.config import load_robot, resolve_config_path
    from mpc3_common.config.fit import check_robot_fits
    from mpc3_common.config.network import load_network
    from mpc3_common.geometry import PipeNetwork

    from .world import SimWorld, WorldSettings

    robot_file, network_file = resolve_config_path(params.robot_config), resolve_config_path(params.network_config)
    robot = load_robot(robot_file)
    network = PipeNetwork.from_config(load_network(network_file))
    check_robot_fits(robot, network, str(network_file), str(robot_file))
    settings = WorldSettings(**world_settings_values(params.__dict__))
    return SimWorld(robot, network, params.orientation_deg, settings), robot, network


class SimNode(Node):
    """Node `mpc3_sim`. `world_factory(params) -> (world, robot_config, network)` is build_world unless a test
    injects a fake world."""

    def __init__(self, world_factory=build_world, **node_kwargs) -> None:
        super().__init__("mpc3_sim", **node_kwargs)
        self.params = self._declare_and_validate()
        if self.get_parameter("use_sim_time").value:
            raise StartupError("parameter use_sim_time: true: the sim is the clock source and must run on "
                               "the wall clock (set it false)")
        self.world, robot, self.network = world_factory(self.params)
        from mpc3_common.run_info import SimRunInfo

        self.run_info = SimRunInfo.from_files(self.params.network_config, self.params.robot_config,
                                              self.params.orientation_deg)
        self.clock_ns = SimClock(self.params.physics_rate_hz)
        self.substeps = self.params.substeps
        self.zero = np.zeros(3)
        self.count = Counters()
        self.epoch = 0                       # bumped by ~/reset: a wait in progress restarts
        self.paused = self.params.start_paused
        self.finished = False
        self.stop_requested = False
        self.armed = False                   # a torque publisher has matched at least once (lockstep)
        self.first_reply_pending = False     # the first state after arming: resent until answered
        self.resent_ns: int | None = None    # its stamp, once resent (a late second answer is no stale reply)
        self.live = False                    # the last control step ran on commanded torques
        self.published_ns: int | None = None  # stamp of the state published and awaiting its step
        self.inbox = ReplyInbox()
        self.round_trips = RoundTripStats()
        self.stepping = SteppingWall()           # wall time stepping since the differential matched, pauses out
        self.joints_published_at = 0.0
        self.latest = LatestTorques()
        self.pacer = RealtimePacer(self.params.real_time_factor)
        self.held_pacer = RealtimePacer(1.0)     # lockstep, body held at the exit (at_end hold): real time
        self.meter = FactorMeter()
        self.achieved_factor = 0.0
        self.state_tick = Decimator(self.params.state_publish_rate_hz, self.params.physics_rate_hz)
        self.marker_tick = Decimator(self.params.marker_rate_hz, self.params.physics_rate_hz)
        self.limits = {k: RateLimiter(WARN_PERIOD)
                       for k in ("timeout", "refused", "names", "clamp", "stale", "match")}
        self.match_wait_since: float | None = None
        self.next_diagnostics = time.monotonic()
        self.wait_started = 0.0

        self._make_interfaces(robot)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.executor_ = make_executor(self.params.executor, self.context)
        self.executor_.add_node(self)
        self.get_logger().info(
            f"{self.params.mode} mode, physics {self.params.physics_rate_hz:g} Hz, control "
            f"{self.params.control_rate_hz:g} Hz ({self.substeps} substeps), network {self.params.network_config}"
            f", orientation {self.params.orientation_deg:g} deg{', paused' if self.paused else ''}")

    # ---- set-up ---------------------------------------------------------------------------------------------
    def _declare_and_validate(self) -> SimParams:
        try:
            return declare_validated(self, SPECS, validate)
        except ValueError as exc:
            raise StartupError(str(exc)) from None

    def _publisher(self, msg_type, topic: str, qos: QoSProfile):
        # Without the default QoS-event handlers: each adds a waitable that every spin_once walks in Python
        # (about a third of the loop's cost with 14 publishers). The torque subscription keeps its handlers.
        return self.create_publisher(msg_type, topic, qos,
                                     event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    def _make_interfaces(self, robot) -> None:
        self.pub_clock = self._publisher(sm.Clock, api.CLOCK, STREAM_QOS)
        self.pub_joints = self._publisher(sm.JointState, api.JOINT_STATES, STREAM_QOS)
        self.pub_odom = self._publisher(sm.Odometry, api.ODOM, STREAM_QOS)
        self.pub_wrench = [self._publisher(sm.WrenchStamped, t, STREAM_QOS) for t in api.TRACK_CONTACTS]
        self.pub_twist = [self._publisher(sm.TwistStamped, t, STREAM_QOS) for t in api.TRACK_CONTACT_VELOCITIES]
        self.pub_progress = self._publisher(sm.Float64MultiArray, api.PROGRESS, STREAM_QOS)
        self.pub_finished = self._publisher(Bool, api.FINISHED, LATCHED_QOS)
        self.pub_description = self._publisher(String, api.ROBOT_DESCRIPTION, LATCHED_QOS)
        self.pub_run_info = self._publisher(String, api.SIM_RUN_INFO, LATCHED_QOS)
        self.pub_pipe = self._publisher(MarkerArray, api.PIPE_MARKERS, LATCHED_QOS)
        self.pub_robot_markers = self._publisher(MarkerArray, api.ROBOT_MARKERS, STREAM_QOS)
        self.state_publishers = (self.pub_clock, self.pub_joints, self.pub_odom, *self.pub_wrench, *self.pub_twist,
                                 self.pub_progress)
        self.joint_state_subscribers = frozenset(api.published_by(api.SIM_NODE)[api.JOINT_STATES].subscribers)
        self.pub_diag = self._publisher(sm.DiagnosticArray, api.DIAGNOSTICS, api.DIAGNOSTICS_QOS.profile())
        self.sub_torque = self.create_subscription(sm.JointState, api.TRACK_TORQUE_COMMAND,
                                                   self._on_torque, STREAM_QOS)
        self.create_service(Trigger, api.RESET_SERVICE, self._on_reset)
        self.create_service(Trigger, api.PAUSE_SERVICE, self._on_pause)
        self.create_service(Trigger, api.RESUME_SERVICE, self._on_resume)

        self.msg_clock = sm.ClockBuilder()
        self.msg_joints = sm.JointStateBuilder(self.world.joint_names)
        self.msg_odom = sm.OdometryBuilder()
        self.msg_contacts = [sm.ContactBuilder(f) for f in api.CONTACT_FRAMES]
        self.msg_progress = sm.ProgressBuilder()
        m = robot.module
        self.msg_robot_markers = RobotMarkers(
            (robot.body.length, robot.body.width, robot.body.width),
            (m.roller_span + 2 * m.track.roller_radius, 0.02, 2 * m.track.roller_radius))

        self.pub_description.publish(String(data=self.world.urdf))
        self.pub_run_info.publish(String(data=self.run_info.to_json()))
        self.pub_finished.publish(Bool(data=False))      # latched: a monitor that saw an earlier sim finish hears it
        vertices, triangles = self.world.pipe_mesh()
        centreline = self.network.positions(self.network.sample(CENTRELINE_STEP))
        self.pub_pipe.publish(pipe_markers(vertices, triangles, centreline))

    # ---- callbacks ------------------------------------------------------------------------------------------
    def _warn(self, kind: str, text: str) -> None:
        ok, dropped = self.limits[kind].ready()
        if ok:
            self.get_logger().warning(text + (f" ({dropped} more like it since the last warning)" if dropped else ""))

    def _on_torque(self, msg) -> None:
        stamp_ns = SimClock.join(msg.header.stamp.sec, msg.header.stamp.nanosec)
        parsed = parse_torque_command(msg.name, msg.effort, self.params.max_track_torque)
        if parsed.unknown or parsed.missing:
            self._warn("names", f"torque command: ignoring unknown names {list(parsed.unknown)}"
                                f"{'' if not parsed.missing else f', no torque for {list(parsed.missing)} (zero)'}")
        torques = parsed.torques
        if torques is None:
            self.count.refused += 1
            self._warn("refused", f"torque command refused: {parsed.error}; limp for that step")
            torques = self.zero
        elif parsed.clamped:
            self._warn("clamp", f"torque command: {list(parsed.clamped)} clamped to "
                                f"+-{self.params.max_track_torque:g} N m")
        if self.params.mode == "lockstep":
            if stamp_ns == self.resent_ns and stamp_ns != self.inbox.expected_ns:
                return    # a second answer to the resent first state, after the first answer was taken
            if not self.inbox.offer(stamp_ns, torques) and self.inbox.expected_ns is not None:
                self._warn("stale", f"stale torque reply for t = {stamp_ns * 1e-9:.6f} s ignored "
                                    f"(waiting for t = {self.inbox.expected_ns * 1e-9:.6f} s)")
        else:
            self.latest.update(torques, time.monotonic())

    def _on_reset(self, request, response):
        self.world.reset()
        self.epoch += 1
        self.published_ns = None
        self.inbox.clear()
        self.latest.clear()
        self.state_tick.restart()
        self.marker_tick.restart()
        self.pacer.set_factor(self.params.real_time_factor)
        self.meter.restart(0.0)
        if self.stepping.started:   # the closing "stepped ..." line counts from sim time 0 again
            self.stepping.start(paused=self.paused)
        if self.finished:
            self.pub_finished.publish(Bool(data=False))
        self.finished = False
        response.success = True
        response.message = "reset to t = 0"
        self.get_logger().info("reset: back to the insertion state, sim time 0")
        return response

    def _on_pause(self, request, response):
        was = self.paused
        self.paused = True
        self.stepping.pause()
        response.success = True
        response.message = f"{'already ' if was else ''}paused at t = {self._sim_time():.6f} s"
        return response

    def _on_resume(self, request, response):
        was = self.paused
        if was:    # a resume sent again to a running sim (service_call's resend) leaves its clocks alone
            self.paused = False
            self.stepping.resume()
            self.wait_started = time.monotonic()
            self.pacer.set_factor(self.params.real_time_factor)
        response.success = True
        response.message = f"{'already running' if not was else 'resumed'} at t = {self._sim_time():.6f} s"
        return response

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for p in parameters:
            if p.name == "use_sim_time":
                if p.value:
                    return SetParametersResult(successful=False,
                                               reason="use_sim_time: the sim is the clock source, it stays false")
                continue
            reason = refuse_change(SPEC_BY_NAME, p.name, p.value, getattr(self.params, p.name, None))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        self._apply(parameters)
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = {p.name: float(p.value) for p in parameters
                   if p.name in ("real_time_factor", "torque_timeout", "marker_rate_hz", "max_track_torque")}
        if not changes:
            return
        self.params = SimParams(**{**self.params.__dict__, **changes})
        if "real_time_factor" in changes:
            self.pacer.set_factor(self.params.real_time_factor)
        if "marker_rate_hz" in changes:
            self.marker_tick.set_rate(self.params.marker_rate_hz)

    # ---- the loop -------------------------------------------------------------------------------------------
    def _sim_time(self) -> float:
        return self.clock_ns.stamp_ns(self.world.step_count) * 1e-9

    def run(self) -> None:
        """Until shutdown (or the end, with at_end = shutdown)."""
        lockstep = self.params.mode == "lockstep"
        if lockstep and not self.paused:
            self.get_logger().info("holding until a torque publisher (the differential) is matched on "
                                   f"{self.resolve_topic_name(api.TRACK_TORQUE_COMMAND)}")
        while not self.stop_requested and self.context.ok():
            if self.paused:
                self._spin(IDLE_SPIN)
            elif lockstep:
                self._lockstep_cycle()
            else:
                self._realtime_cycle()
            self._housekeeping()

    def _spin(self, timeout: float) -> None:
        """Serve callbacks for up to `timeout` s (never longer than the diagnostics period), then housekeeping."""
        self.executor_.spin_once(timeout_sec=min(timeout, DIAGNOSTICS_PERIOD))
        self._housekeeping()

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if now >= self.next_diagnostics:
            self.next_diagnostics = now + DIAGNOSTICS_PERIOD
            self._publish_diagnostics()

    def _publish_state(self) -> int:
        """Publish /clock and /joint_states of the current step (and the decimated topics on their ticks)."""
        stamp = self.clock_ns.stamp_ns(self.world.step_count)
        js = self.world.joint_state()
        # /joint_states first: the differential's reply (the lockstep's critical path) waits for it, not /clock
        self.joints_published_at = time.monotonic()
        self.pub_joints.publish(self.msg_joints.build(stamp, js.position, js.velocity, js.effort))
        self.pub_clock.publish(self.msg_clock.build(stamp))
        state_due = self.state_tick.due(self.world.step_count)
        marker_due = self.marker_tick.due(self.world.step_count)
        if state_due or marker_due:
            contacts = self.world.contacts()
            body = self.world.body_state()
            if state_due:
                self.pub_odom.publish(self.msg_odom.build(stamp, body))
                for builder, pw, pt, c in zip(self.msg_contacts, self.pub_wrench, self.pub_twist, contacts,
                                              strict=True):
                    wrench, twist = builder.build(stamp, c)
                    pw.publish(wrench)
                    pt.publish(twist)
                progress = self.world.progress()
                self.pub_progress.publish(self.msg_progress.build(progress, stamp))
                if progress.out_of_pipe and not self.finished:
                    self._on_finished(progress)
            if marker_due:
                self.pub_robot_markers.publish(
                    self.msg_robot_markers.build(stamp, body, self.world.module_poses(), contacts))
        self.published_ns = stamp
        return stamp

    def _on_finished(self, progress) -> None:
        self.finished = True
        self.pub_finished.publish(Bool(data=True))
        at_end = self.params.at_end
        then = {"hold": "holding the body at the exit, the tracks free", "pause": "paused (~/resume goes on)",
                "continue": "going on", "shutdown": "shutting down"}[at_end]
        end = "far end" if progress.finished else "near end, backing out"
        self.get_logger().info(f"finished: the body left the {end} at t = {self._sim_time():.3f} s "
                               f"(s = {progress.s:.4f} m); at_end {at_end}: {then}")
        if at_end == "hold":
            self.world.hold_body()
            self.held_pacer.set_factor(1.0)     # anchored at the first held step
        elif at_end == "pause":
            self.paused = True
            self.stepping.pause()
        elif at_end == "shutdown":
            self.pub_finished.wait_for_all_acked(Duration(seconds=1.0))
            self.stop_requested = True

    def _step(self, torques: np.ndarray | None) -> None:
        self.live = torques is not None
        if torques is None:
            self.count.limp_steps += 1
            torques = self.zero
        elif self.world.body_held:       # at the exit: the lockstep goes on, the tracks are left free
            torques = self.zero
        self.world.step(torques, self.substeps)
        self.count.steps += 1
        self.published_ns = None

    def _lockstep_cycle(self) -> None:
        if not self.armed:
            # Hold at the current step, publishing nothing, until the differential is there: the first state it
            # gets is then the one it answers (no lost or duplicated first step).
            self._spin(IDLE_SPIN)
            self._try_arm()
            return
        if self.published_ns is None:
            self.inbox.expect(self._publish_state())
            self.wait_started = time.monotonic()
            if self.stop_requested:
                return
        epoch = self.epoch
        while not self.inbox.answered:
            now = time.monotonic()
            remaining = self.params.torque_timeout - (now - self.wait_started)
            if remaining <= 0.0:
                self.count.timeouts += 1
                self._warn("timeout", f"no torque reply for t = {self.published_ns * 1e-9:.6f} s within "
                                      f"{self.params.torque_timeout:g} s: stepping limp")
                break
            if self.first_reply_pending:
                resend_in = self.joints_published_at + FIRST_REPLY_RESEND - now
                if resend_in <= 0.0:
                    self.joints_published_at = now
                    self.pub_joints.publish(self.msg_joints.msg)
                    self.resent_ns = self.published_ns
                    self.count.first_state_resends += 1
                    continue
                remaining = min(remaining, resend_in)
            self._spin(remaining)
            if self.epoch != epoch or self.paused or self.stop_requested or not self.context.ok():
                return    # reset: start over at t = 0; paused: the reply (if any) waits in the inbox
        self.first_reply_pending = False      # only the first state: by its timeout discovery is long done
        if self.inbox.answered:
            self.round_trips.record(time.monotonic() - self.joints_published_at)
        self._step(self.inbox.torques)
        self.inbox.clear()
        if self.world.body_held:
            self._hold_pace(epoch)

    def _hold_pace(self, epoch: int) -> None:
        """Held at the exit nothing is left to compute fast: the clock goes on at real time (saving the CPU and
        the bag that a lockstep sim running as fast as it can would spend on a robot standing still)."""
        due = self.held_pacer.deadline(self._sim_time())
        while time.monotonic() < due:
            self._spin(due - time.monotonic())
            if self.epoch != epoch or self.paused or self.stop_requested or not self.context.ok():
                return

    def _unmatched_state_topics(self) -> list[str]:
        """/joint_states while a node of its contract's subscribers is in the graph but has not subscribed to it,
        and the state topics with a subscription in the graph that their publisher has not matched yet."""
        ns = self.get_namespace()
        present = {name for name, node_ns in self.get_node_names_and_namespaces() if node_ns == ns}
        pending = []
        for pub in self.state_publishers:
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            awaited = self.joint_state_subscribers & present if pub is self.pub_joints else frozenset()
            if awaited - {i.node_name for i in infos if i.node_namespace == ns} or \
                    pub.get_subscription_count() < len(infos):
                pending.append(pub.topic_name)
        return pending

    def _try_arm(self) -> bool:
        if self.sub_torque.get_publisher_count() > 0 and self.pub_joints.get_subscription_count() > 0:
            pending = self._unmatched_state_topics()
            if pending:
                now = time.monotonic()
                self.match_wait_since = self.match_wait_since or now
                if now - self.match_wait_since < MATCH_WAIT:
                    return False
                self._warn("match", f"stepping although {', '.join(pending)} did not match every subscription "
                                    f"in the graph within {MATCH_WAIT:g} s (a subscriber with a QoS that cannot "
                                    "match?)")
            self.armed = True
            self.first_reply_pending = True
            self.stepping.start()
            self.get_logger().info("torque publisher matched: stepping in lockstep")
        return self.armed

    def _realtime_cycle(self) -> None:
        if self.published_ns is None:
            self._publish_state()
        dt_control = self.substeps / self.params.physics_rate_hz
        due = self.pacer.deadline(self.published_ns * 1e-9 + dt_control)
        epoch = self.epoch
        while True:   # at least one pass, so a sim running behind the wall clock still takes its commands
            self._spin(max(due - time.monotonic(), 0.0))
            if self.epoch != epoch or self.paused or self.stop_requested or not self.context.ok():
                return
            if time.monotonic() >= due:
                break
        torques = self.latest.current(time.monotonic(), self.params.torque_timeout)
        if torques is None and self.latest.torques is not None:
            self.count.timeouts += 1
            self._warn("timeout", f"torques older than {self.params.torque_timeout:g} s: stepping limp")
        self._step(torques)

    def _publish_diagnostics(self) -> None:
        sim_time = self._sim_time()
        self.achieved_factor = self.meter.read(sim_time)
        if self.paused:
            state = "paused"
        elif self.world.body_held:
            state = "held at the exit"
        elif self.params.mode == "lockstep" and not self.armed:
            state = "waiting for a torque publisher"
        else:
            state = "running"
        level, message = sm.OK, state
        if state == "running" and not self.live:
            level, message = sm.WARN, "running limp: no live torques"
        values = {
            "mode": self.params.mode, "state": state, "sim_time": sim_time,
            "real_time_factor_target": self.params.real_time_factor if self.params.mode == "realtime" else "none",
            "real_time_factor_achieved": self.achieved_factor, "steps": self.count.steps,
            "physics_steps": self.world.step_count, "torque_timeouts": self.count.timeouts,
            api.KEY_LIMP_STEPS: self.count.limp_steps, "refused_commands": self.count.refused,
            "first_state_resends": self.count.first_state_resends,
            "stale_replies": self.inbox.stale, "torques_live": self.live, "finished": self.finished,
            "at_end": self.params.at_end,
            "realtime_overruns": self.pacer.overruns,
            "lockstep_round_trip_median_us": self.round_trips.percentile_us(50),
            "lockstep_round_trip_p99_us": self.round_trips.percentile_us(99),
        }
        self.pub_diag.publish(sm.diagnostics(self.clock_ns.stamp_ns(self.world.step_count), level, message,
                                             values))

    def close(self) -> None:
        if len(self.round_trips):
            self.get_logger().info(self.round_trips.summary())
        if self.stepping.started:
            wall = self.stepping.seconds()
            self.get_logger().info(f"stepped {self._sim_time():.3f} s of sim time in {wall:.3f} s of wall time "
                                   f"since the differential matched, paused spans left out "
                                   f"({self._sim_time() / wall:.2f}x real time)")
        self.executor_.remove_node(self)
        self.executor_.shutdown(timeout_sec=1.0)
        self.world.close()


def main(args: list[str] | None = None) -> int:
    stop = {"requested": False}
    node: SimNode | None = None

    def on_signal(signum, frame) -> None:
        stop["requested"] = True
        if node is not None:
            node.stop_requested = True

    # Our own SIGINT/SIGTERM handlers only raise a flag the loop checks: rclpy's default handlers would shut the
    # context down under our feet (a signal during start-up then fails inside create_publisher).
    rclpy.init(args=api.with_clock_remap(sys.argv if args is None else args),
               signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = EXIT_OK
    try:
        try:
            node = SimNode()
        except (StartupError, *INPUT_ERRORS) as exc:
            rclpy.logging.get_logger(api.SIM_NODE).error(one_line(exc))
            return EXIT_USAGE
        if stop["requested"]:
            node.stop_requested = True
        node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a bug: its traceback and a request for a report, then a clean exit
        report_bug(api.SIM_NODE, exc)
        code = EXIT_BUG
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())

