"""Scenario runner: start the three nodes as `ros2 run` would, drive the motor topic, stop, analyse the bag.

    ros2 run mpc3_bringup scenario config/scenarios/paper_mu0.yaml [--drivetrain rigid] [--orientation-deg 30]

The runner is an ordinary ROS 2 user of the suite: it publishes `/mpc3/motor/command` (std_msgs/Float64) as
`ros2 topic pub` would, and watches `/mpc3/progress` (which carries its step's sim time) and `/mpc3/finished`.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mpc3_common import interfaces as api
from mpc3_common.cli import EXIT_FAILED, EXIT_OK, ArgumentParser, UsageError, cli_main
from mpc3_common.cli_types import finite_float, positive_float
from mpc3_common.config import config_dir, resolve_config_path
from mpc3_common.config.scenario import ScenarioConfig, load_scenario, profile_speed
from mpc3_monitor.health import StallWatch

from .discovery_profile import quick_discovery
from .ros2run import ExecutableNotFoundError, ros2_run_command, start
from .service_call import ServiceCallError, call_service


class ScenarioFailedError(RuntimeError):
    """The run did not reach its stop condition: a node died, the robot stalled, or time ran out."""


@dataclass
class RunResult:
    scenario: str
    bag: Path
    out_dir: Path
    stop_reason: str
    sim_time: float
    wall_time: float
    final_s: float
    logs: dict[str, Path] = field(default_factory=dict)
    peak_rss_mib: dict[str, float] = field(default_factory=dict)  # VmHWM of each node just before it was stopped
    cpu_seconds: dict[str, float] = field(default_factory=dict)  # user + system CPU time of each node

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("nan")


def _params_file(name: str) -> Path:
    return config_dir() / "params" / f"{name}.yaml"


def node_commands(scenario: ScenarioConfig, bag: Path, env: dict[str, str]) -> dict[str, list[str]]:
    """argv of each node: its shipped params file plus the scenario's values as `-p` overrides."""
    network = str(resolve_config_path(scenario.network))
    robot = str(resolve_config_path(scenario.robot))
    sim = {
        "use_sim_time": False, "robot_config": robot, "network_config": network,
        "orientation_deg": scenario.orientation_deg,
        **({} if scenario.sim.mode == "realtime" else {"torque_timeout": LOCKSTEP_TORQUE_TIMEOUT}),
        **scenario.sim.node_parameters(),
        # The runner resumes the sim once the recorder subscribes to its topics, so the bag has the first step.
        "start_paused": True,
    }
    # each fact of the run is set once, on the node that owns it (the others read it from that node)
    differential = {**differential_parameters(scenario), "drivetrain": scenario.drivetrain,
                    "design_orientation_deg": scenario.design_orientation_deg}
    monitor = {"bag_path": str(bag), "storage": scenario.storage, "scenario": scenario.name}
    return {
        "monitor": ros2_run_command("mpc3_monitor", "monitor_node", [_params_file("monitor")], monitor, env=env),
        "differential": ros2_run_command("mpc3_differential", "differential_node",
                                         [_params_file("differential")], differential, env=env),
        "sim": ros2_run_command("mpc3_sim", "sim_node", [_params_file("sim")], sim, env=env),
    }


def default_bag_path(runs_dir: Path, scenario: ScenarioConfig, drivetrain: str) -> Path:
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = runs_dir / f"{stamp}_{scenario.name}_{drivetrain}"
    path, n = base, 1
    while path.exists():
        path, n = Path(f"{base}_{n}"), n + 1
    return path


COMMAND_TOPIC = api.resolve(api.MOTOR_COMMAND)
DIFFERENTIAL_NODE = api.DIFFERENTIAL_NODE   # node name, and the hardware_id of its diagnostics
RECORDER_STATUS = api.RECORDER_STATUS   # the monitor's diagnostics status with its per-topic counts
SETTLE_TOPICS = (api.resolve(api.JOINT_STATES), api.resolve(api.PROGRESS))   # what the analysis reads every step of
RECORDING_SETTLE_TIMEOUT = 15.0   # s wall: at the end, how long to wait for the recorder to have every step
FIRST_COMMAND_RESEND = 1.0   # s wall between two sends of the first motor command until the differential reports it
# The runner watches the differential (a dead one pauses the sim), so its lockstep sim waits longer for a late
# torque reply than the node's own default: a loaded machine then steps no limp step, and a run repeats bit for bit.
LOCKSTEP_TORQUE_TIMEOUT = 2.0   # s of wall time (a scenario's sim.torque_timeout overrides it)
NODE_RESTARTS = 3     # a differential or monitor that dies is restarted this often per run (the sim paused meanwhile)
REVIVE_TIMEOUT = 90.0  # s wall for a restarted node to come up (the recorder subscribed, the command taken)
# Topics the recorder must have subscribed before the sim takes its first step.
RECORDED_FIRST = tuple(api.resolve(t) for t in (
    api.CLOCK, api.JOINT_STATES, api.TRACK_TORQUE_COMMAND, api.PROGRESS, api.ODOM, api.SIM_RUN_INFO,
    api.TRACK_CONTACTS[0], api.TRACK_CONTACT_VELOCITIES[0]))


class _Watcher:
    """The runner's own ROS node: motor command publisher and progress subscriptions."""

    def __init__(self, context, stall: StallWatch, commanded: Callable[[float], bool]):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Bool, Float64, Float64MultiArray

        from mpc3_common.executors import make_executor

        self.node = rclpy.create_node(api.RUNNER_NODE, context=context)
        # the C++ EventsExecutor: the runner shares the two cores with the lockstep nodes, so its callbacks
        # should cost as little CPU as theirs
        self.executor = make_executor("events", context)
        self.executor.add_node(self.node)
        reliable = api.COMMAND_QOS.profile()
        latched = api.LATCHED_QOS.profile()
        self.command_pub = self.node.create_publisher(Float64, api.MOTOR_COMMAND, reliable)
        self.sim_time = 0.0         # s, the stamp of the latest progress sample: no /clock subscription, whose
        # every-control-step callbacks (240 Hz against progress's 30) cost the lockstep nodes' cores
        self.progress: dict[str, float] = api.PROGRESS_LAYOUT.read([0.0] * api.PROGRESS_LAYOUT.size)
        self.finished = False
        self.callbacks = 0          # callbacks served so far: spin_once stops once a pass serves none
        self._float64 = Float64
        # every progress sample, in order: the stall check runs on each one at its own stamp, so its verdict does not
        # depend on how often this process gets the CPU
        every = api.STREAM_QOS.profile()
        self.stall = stall
        self.stalled_at: tuple[float, float, int] | None = None   # (t, s, section) of the first stalled sample
        self._commanded = commanded
        self.node.create_subscription(Float64MultiArray, api.PROGRESS, self._on_progress, every)
        self.node.create_subscription(Bool, api.FINISHED, self._on_finished, latched)
        self.differential_status: dict[str, str] = {}   # key -> value of the differential's latest diagnostics
        self.recorder_reports: list[tuple[int, ...]] = []  # the monitor's recorder counts of SETTLE_TOPICS, in order
        self.node.create_subscription(DiagnosticArray, api.DIAGNOSTICS, self._on_diagnostics, reliable)

    def _on_diagnostics(self, msg) -> None:
        self.callbacks += 1
        for status in msg.status:
            if status.hardware_id == DIFFERENTIAL_NODE:
                self.differential_status = {kv.key: kv.value for kv in status.values}
            elif status.name == RECORDER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                self.recorder_reports.append(tuple(int(values.get(api.recorder_count_key(t), "0"))
                                                   for t in SETTLE_TOPICS))

    def _on_progress(self, msg) -> None:
        self.callbacks += 1
        self.progress = p = api.PROGRESS_LAYOUT.read(msg.data)
        t, s = p["stamp"], p["s"]       # the step's sim time, the arc length
        if t == t:                      # not NaN: a complete sample
            self.sim_time = t
            self.stall.update(t, s, self._commanded(t))
            if self.stall.stalled and self.stalled_at is None:
                self.stalled_at = (t, s, int(p["section_index"]))   # the sample that decided it

    def _on_finished(self, msg) -> None:
        self.callbacks += 1
        self.finished = self.finished or bool(msg.data)

    def publish_command(self, speed: float) -> None:
        self.command_pub.publish(self._float64(data=float(speed)))

    def spin_once(self, timeout: float, max_callbacks: int = 100) -> None:
        """Wait up to `timeout` for work, then serve everything that is ready (one callback per call would let a
        burst of /mpc3/progress samples queue up), stopping at the first pass that finds nothing: idle passes
        cost CPU the lockstep nodes on the same cores need."""
        self.executor.spin_once(timeout_sec=timeout)
        for _ in range(max_callbacks):
            before = self.callbacks
            self.executor.spin_once(timeout_sec=0.0)
            if self.callbacks == before:
                break

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _check_alive(procs: dict, logs: dict[str, Path], except_for: tuple[str, ...] = ()) -> None:
    for name, proc in procs.items():
        if name not in except_for and proc.poll() is not None:
            raise ScenarioFailedError(
                f"{name} node died (exit code {proc.returncode}); its log: {logs[name]}\n" + _tail(logs[name]))


def revive(commands: dict[str, list[str]], watcher, procs: dict, logs: dict[str, Path], env: dict[str, str],
           restarts: dict[str, int], motor_speed: Callable[[float], float]) -> None:
    """The nodes of `commands` (the differential, the monitor, or both) died: pause the sim (the robot neither
    rolls back limp nor loses sim time, and nothing is published unrecorded), start each again with its command,
    wait until the recorder subscribes and the differential takes the motor command, as at the start, and resume.
    Their logs go to <name>.<restart>.log. Raises ScenarioFailedError if a node dies meanwhile or one does not
    come up in REVIVE_TIMEOUT s."""
    for name in commands:
        print(f"scenario: warning: the {name} died (exit code {procs[name].returncode}) at t = "
              f"{watcher.sim_time:.3f} s; restart {restarts[name]} of {NODE_RESTARTS}, the sim paused meanwhile",
              file=sys.stderr)
    paused = call_sim_service(watcher.node, watcher.spin_once, api.node_service(api.PAUSE_SERVICE, api.SIM_NODE),
                              30.0)
    print(f"scenario: the sim is {paused}", file=sys.stderr)        # "paused at t = ... s": where the run resumes
    stale = recorder_subscriptions(watcher.node) if "monitor" in commands else frozenset()
    for name, command in commands.items():
        logs[name] = logs[name].with_name(f"{name}.{restarts[name]}.log")
        if name == "differential":
            watcher.differential_status = {}
        procs[name] = start(command, env, logs[name])
    wait_until_recorded(watcher.node, watcher.spin_once, procs, logs, REVIVE_TIMEOUT, watcher.command_pub,
                        first_command=lambda: watcher.publish_command(motor_speed(watcher.sim_time)),
                        status=lambda: watcher.differential_status, stale=stale)
    # Until the sim was paused it stepped limp, and in a vertical pipe a limp robot rolls back: the stall window
    # starts again from the first sample after the restart, as at the start of the run.
    watcher.stall.restart()


def stalled_at_features(network, s: float, reach: float) -> str:
    """' at <the wall features within `reach` m of s>', or '' when there are none: where a robot that stops in
    front of an obstacle stopped."""
    from mpc3_common.wall_features import feature_label

    near = network.features_near(s, reach)
    return " at " + ", ".join(f"the {feature_label(f)}" for f in near) if near else ""


def bag_parts_dir(bag: Path) -> Path:
    """Where the parts of a bag go when its monitor is restarted mid-run (merged into `bag` at the end)."""
    return bag.with_name(f"{bag.name}_parts")


def recorder_subscriptions(node, topics: tuple[str, ...] = RECORDED_FIRST) -> frozenset[bytes]:
    """The endpoint ids of the monitor's (the recorder's) subscriptions to `topics` the graph shows now."""
    return frozenset(bytes(info.endpoint_gid) for t in topics for info in node.get_subscriptions_info_by_topic(t)
                     if info.node_name == api.MONITOR_NODE)


def recorder_ready(node, topics: tuple[str, ...] = RECORDED_FIRST, stale: frozenset[bytes] = frozenset()) -> bool:
    """True once the monitor (the recorder) subscribes to every one of `topics`; subscriptions in `stale` (a
    killed monitor's, which the graph shows until their lease runs out) do not count."""
    return all(any(info.node_name == api.MONITOR_NODE and bytes(info.endpoint_gid) not in stale
                   for info in node.get_subscriptions_info_by_topic(t))
               for t in topics)


def call_sim_service(node, spin, service: str, timeout: float) -> str:
    """Call the sim's std_srvs/Trigger `service` (pause, resume: idempotent) from `node`, serving callbacks with
    `spin(seconds)`; the request is sent again until answered (service_call.call_service). Returns the reply's
    message."""
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, service)
    try:
        return str(call_service(client, Trigger.Request(), spin, timeout).message)
    except ServiceCallError as error:
        raise ScenarioFailedError(str(error)) from None
    finally:
        node.destroy_client(client)


def resume_sim(node, spin, timeout: float) -> None:
    call_sim_service(node, spin, api.node_service(api.RESUME_SERVICE, api.SIM_NODE), timeout)



def recording_settled(reports: list[tuple[int, ...]], since: int) -> bool:
    """True once two of the recorder's reports after index `since` show the same counts: nothing is in flight."""
    return len(reports) >= since + 2 and reports[-1] == reports[-2]


def finish_recording(node, spin, reports: list[tuple[int, ...]], timeout: float) -> bool:
    """Pause the sim and wait until the recorder has everything it sent (recording_settled), so the bag holds
    every step up to the stop condition: a message still in flight when the sim exits is lost. False if that
    took longer than `timeout` s."""
    call_sim_service(node, spin, api.node_service(api.PAUSE_SERVICE, api.SIM_NODE), timeout)
    since = len(reports)
    deadline = time.monotonic() + timeout
    while not recording_settled(reports, since):
        if time.monotonic() > deadline:
            return False
        spin(0.05)
    return True


def command_taken(status: dict[str, str]) -> bool:
    """True once the differential's diagnostics (`status`: key -> value) show that a motor command arrived."""
    return status.get(api.KEY_COMMAND_AGE, api.COMMAND_AGE_NEVER) != api.COMMAND_AGE_NEVER


def resending(send: Callable[[], None], done: Callable[[], bool], period: float,
              clock: Callable[[], float] = time.monotonic) -> Callable[[], bool]:
    """A condition for a wait loop: true once `done()`; until then each call sends (`send()`) when `period` s
    have passed since the last send (the first call sends at once)."""
    last: list[float] = []

    def condition() -> bool:
        if done():
            return True
        now = clock()
        if not last or now - last[0] >= period:
            send()
            last[:] = [now]
        return False

    return condition


def command_delivered(node, command_pub) -> bool:
    """True once the differential subscribes to the motor command and this publisher has matched every
    subscriber the graph shows (discovery can take seconds on a loaded machine: a command sent before the match
    never reaches the differential, which then holds the motor at zero and the robot "stalls")."""
    subs = node.get_subscriptions_info_by_topic(COMMAND_TOPIC)
    return (any(info.node_name == DIFFERENTIAL_NODE for info in subs)
            and command_pub.get_subscription_count() >= len(subs))


def wait_until_recorded(node, spin, procs: dict, logs: dict[str, Path], timeout: float, command_pub=None,
                        first_command=None, status=None, stale: frozenset[bytes] = frozenset()) -> None:
    """Hold the sim (started paused) until the recorder subscribes to its topics, then resume it: the bag then
    starts at the first step. Given `command_pub`, also wait until the differential subscribes to the motor
    command; given `first_command` (callable, publishes the command for t = 0) and `status` (callable, the
    differential's latest diagnostics), publish it and wait until the differential reports it taken. The first
    step then runs with the command in place, and a constant-command run repeats bit for bit. Raises
    ScenarioFailedError if a node dies or it takes longer than `timeout` s."""
    deadline = time.monotonic() + timeout

    def wait(condition, failure: str) -> None:
        while not condition():
            _check_alive(procs, logs)
            if time.monotonic() > deadline:
                raise ScenarioFailedError(f"{failure} in {timeout} s")
            spin(0.05)

    wait(lambda: recorder_ready(node, stale=stale), f"the monitor did not subscribe to {', '.join(RECORDED_FIRST)}")
    if command_pub is not None:
        wait(lambda: command_delivered(node, command_pub), f"the differential did not subscribe to {COMMAND_TOPIC}")
    if first_command is not None and status is not None:
        # Discovery matches each side on its own: a command sent while only this side has matched is dropped by
        # the differential's volatile reader. So it goes again until the differential reports it (the same
        # t = 0 value each time: following it twice changes nothing).
        wait(resending(first_command, lambda: command_taken(status()), FIRST_COMMAND_RESEND),
             f"the differential did not report the first {COMMAND_TOPIC}")
    resume_sim(node, spin, timeout=30.0)


def _stop_process(proc, name: str, timeout: float = 30.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except Exception:
            proc.kill()
            proc.wait(10)
            raise ScenarioFailedError(f"{name} did not exit within {timeout} s of SIGINT") from None
    return proc.returncode


def run_scenario(scenario: ScenarioConfig, bag: Path, log_dir: Path, env: dict[str, str] | None = None,
                 progress: bool = True, command_rate_hz: float = 20.0) -> RunResult:
    """Run one scenario to its stop condition and return where its bag is. Raises ScenarioFailedError."""
    import rclpy
    from tqdm import tqdm

    env = dict(os.environ if env is None else env)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    log_dir.mkdir(parents=True, exist_ok=True)
    commands = node_commands(scenario, bag, env)
    network, robot = check_inputs(scenario)
    context = rclpy.Context()
    domain = int(env.get("ROS_DOMAIN_ID", "0"))
    with quick_discovery():         # this process's participant only: the nodes get `env`
        rclpy.init(context=context, domain_id=domain, args=[])
        watcher = _Watcher(context, StallWatch(scenario.stop.stall_distance, scenario.stop.stall_time),
                           commanded=lambda t: profile_speed(scenario.motor, t) != 0.0)
    procs: dict[str, object] = {}
    parts_of_bag: list[Path] = []       # the bag's parts, once a monitor had to be restarted
    logs = {name: log_dir / f"{name}.log" for name in commands}
    wall_start = time.monotonic()
    # disable=None: tqdm turns itself off when stderr is not a terminal (logs, CI) instead of spamming it
    bar = tqdm(total=round(network.length, 3), unit="m", desc=scenario.name, disable=None if progress else True,
               file=sys.stderr, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} m {postfix}")
    stop_reason = failure = ""
    try:
        for name in ("monitor", "differential", "sim"):
            procs[name] = start(commands[name], env, logs[name])
        wait_until_recorded(watcher.node, watcher.spin_once, procs, logs, scenario.stop.max_wall_time,
                            watcher.command_pub,
                            first_command=lambda: watcher.publish_command(profile_speed(scenario.motor, 0.0)),
                            status=lambda: watcher.differential_status)
        next_command = 0.0
        next_refresh = 0.0
        restarts = {"differential": 0, "monitor": 0}
        while True:
            now = time.monotonic()
            if now >= next_command:
                watcher.publish_command(profile_speed(scenario.motor, watcher.sim_time))
                next_command = now + 1.0 / command_rate_hz
            watcher.spin_once(0.02)
            dead = {name: commands[name] for name in ("differential", "monitor")
                    if procs[name].poll() is not None and restarts[name] < NODE_RESTARTS}
            if dead:
                if "monitor" in dead:    # the new monitor records a new part; the parts are merged at the end
                    parts = bag_parts_dir(bag)
                    parts.mkdir(exist_ok=True)
                    if not parts_of_bag:   # the first part: what the first monitor recorded
                        if bag.exists():
                            bag.rename(parts / "1")
                        parts_of_bag.append(parts / "1")
                    parts_of_bag.append(parts / str(len(parts_of_bag) + 1))
                    dead["monitor"] = node_commands(scenario, parts_of_bag[-1], env)["monitor"]
                for name in dead:
                    restarts[name] += 1
                try:
                    revive(dead, watcher, procs, logs, env, restarts, lambda t: profile_speed(scenario.motor, t))
                except ScenarioFailedError:
                    # another restartable node died while these came up: the next turn revives it (the sim is
                    # still paused); anything else ends the run
                    if not any(procs[n].poll() is not None and restarts[n] < NODE_RESTARTS for n in restarts):
                        raise
                    continue
            # one that dies after the look above is revived on the next turn
            _check_alive(procs, logs, except_for=tuple(n for n in restarts if restarts[n] < NODE_RESTARTS))
            t, s = watcher.sim_time, watcher.progress["s"]
            index = watcher.progress["section_index"]
            section = int(index) if index == index else 0   # NaN: a sample without it
            if now >= next_refresh:
                next_refresh = now + 0.1
                bar.n = round(min(max(s, 0.0), network.length), 3)
                bar.set_postfix_str(f"t={t:6.2f} s section {section}", refresh=False)
                bar.refresh()
            if scenario.stop.at_end and watcher.finished:
                stop_reason = ("robot left the far end" if s > 0.5 * network.length
                               else "robot backed out of the near end")
                break
            if t >= scenario.stop.max_sim_time:
                stop_reason = f"sim-time limit {scenario.stop.max_sim_time} s"
                break
            if watcher.stalled_at is not None:
                stall_t, stall_s, stall_section = watcher.stalled_at   # not the latest sample's
                failure = (f"robot stalled{stalled_at_features(network, stall_s, robot.body.length)}: "
                           f"s = {stall_s:.3f} m (section {stall_section}) did not advance "
                           f"{scenario.stop.stall_distance} m in {scenario.stop.stall_time} s of sim time "
                           f"(t = {stall_t:.2f} s)")
                break
            if now - wall_start > scenario.stop.max_wall_time:
                raise ScenarioFailedError(f"wall-time limit {scenario.stop.max_wall_time} s reached at t = {t:.2f} s")
        wall = time.monotonic() - wall_start
        final_t, final_s = watcher.sim_time, watcher.progress["s"]
        if not finish_recording(watcher.node, watcher.spin_once, watcher.recorder_reports, RECORDING_SETTLE_TIMEOUT):
            print(f"warning: the recorder did not settle within {RECORDING_SETTLE_TIMEOUT:g} s of pausing the sim: "
                  "the bag may miss the last steps", file=sys.stderr)
        peaks = {name: peak_rss_mib(proc.pid) for name, proc in procs.items()}
        cpu = {name: cpu_seconds(proc.pid) for name, proc in procs.items()}
        if failure:
            raise ScenarioFailedError(failure)
    finally:
        bar.close()
        errors = []
        for name in ("sim", "differential", "monitor"):
            if name in procs:
                try:
                    code = _stop_process(procs[name], name)
                    if code != 0:
                        errors.append(f"{name} exited with code {code}; log: {logs[name]}")
                except ScenarioFailedError as exc:
                    errors.append(str(exc))
        watcher.close()
        rclpy.shutdown(context=context)
        if parts_of_bag:
            _merge_parts(parts_of_bag, bag, scenario.storage)
    if errors:
        raise ScenarioFailedError("; ".join(errors))
    return RunResult(scenario.name, bag, bag / "analysis", stop_reason, final_t, wall, final_s, logs, peaks, cpu)


def _merge_parts(parts: list[Path], bag: Path, storage: str) -> None:
    """The run's one bag from its parts; the parts are removed only once the merged bag is complete."""
    import shutil

    from mpc3_monitor.bag_merge import merge_bags

    existing = [p for p in parts if p.exists()]
    count = merge_bags(existing, bag, storage)
    print(f"scenario: {len(existing)} parts merged into {bag} ({count} messages)", file=sys.stderr)
    shutil.rmtree(bag_parts_dir(bag))


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process (all its threads), s; NaN if it cannot be read."""
    import psutil

    try:
        times = psutil.Process(pid).cpu_times()
    except psutil.Error:
        return float("nan")
    return times.user + times.system


def peak_rss_mib(pid: int) -> float:
    """Peak resident set size (VmHWM) of a live process, MiB; NaN if it cannot be read."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def apply_overrides(scenario: ScenarioConfig, drivetrain: str | None, orientation_deg: float | None,
                    max_sim_time: float | None = None) -> ScenarioConfig:
    """A copy of the scenario with CLI overrides, validated like the file was."""
    data = scenario.model_dump()
    if drivetrain is not None:
        data["drivetrain"] = drivetrain
    if orientation_deg is not None:
        data["orientation_deg"] = orientation_deg
    if max_sim_time is not None:
        data["stop"]["max_sim_time"] = max_sim_time
    name_bits = [scenario.name] + ([f"mu{orientation_deg:g}"] if orientation_deg is not None else [])
    data["name"] = "_".join(name_bits)
    return ScenarioConfig.model_validate(data)


# differential node parameters that a scenario sets with keys of its own, of the same names
OWN_KEYS = ("drivetrain", "design_orientation_deg")


def differential_parameters(scenario: ScenarioConfig, file: str = "scenario") -> dict[str, object]:
    """The scenario's `differential` parameters, typed as the node declares them (a YAML 40 for k is 40.0);
    ConfigError (file, key, reason) for a name the node does not have or a value its table refuses."""
    from mpc3_common.config import ConfigError, ConfigProblem
    from mpc3_differential.params import SPEC

    problems, typed = [], {}
    for name, value in scenario.differential.items():
        key = f"scenario.differential.{name}"
        if name in OWN_KEYS:
            problems.append(ConfigProblem(key, f"set it with the scenario's own key `{name}`"))
        elif name not in SPEC:
            problems.append(ConfigProblem(key, f"the differential node has no parameter {name!r} "
                                               f"(it has {', '.join(n for n in SPEC if n not in OWN_KEYS)})"))
        elif (why := SPEC[name].check(value)) is not None:
            problems.append(ConfigProblem(key, why))
        else:
            typed[name] = SPEC[name].typed(value)
    if problems:
        raise ConfigError(file, problems)
    return typed


def check_inputs(scenario: ScenarioConfig, file: str = "scenario"):
    """The scenario's network (a PipeNetwork) and robot (a RobotConfig) once their files are valid and the robot
    fits the pipe and its differential parameters are the node's; ConfigError (file, key, reason) otherwise.
    Nothing is started."""
    from mpc3_common.config import load_network, load_robot
    from mpc3_common.config.fit import check_robot_fits
    from mpc3_common.geometry import PipeNetwork

    differential_parameters(scenario, file)
    network_file, robot_file = resolve_config_path(scenario.network), resolve_config_path(scenario.robot)
    network, robot = PipeNetwork.from_config(load_network(network_file)), load_robot(robot_file)
    check_robot_fits(robot, network, str(network_file), str(robot_file))
    return network, robot


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="scenario", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="scenario file (config/scenarios/*.yaml, or a name like paper_mu0)")
    parser.add_argument("--drivetrain", choices=list(api.DRIVETRAINS))
    parser.add_argument("--orientation-deg", type=finite_float)
    parser.add_argument("--max-sim-time", type=positive_float, help="override the scenario's sim-time limit (s)")
    parser.add_argument("--check", action="store_true",
                        help="validate the scenario, its network and robot files and whether the robot fits, "
                             "then exit (0: all good, 2: the first problem)")
    parser.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where bags go (default: runs/)")
    parser.add_argument("--bag", type=Path, help="bag path (default: runs/<date>_<scenario>_<drivetrain>)")
    parser.add_argument("--no-analysis", action="store_true", help="only record the bag")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def scenario_path(text: str) -> Path:
    p = Path(text)
    if p.suffix in (".yaml", ".yml"):
        return resolve_config_path(p)
    return config_dir() / "scenarios" / f"{text}.yaml"


@cli_main("scenario", input_errors=(ExecutableNotFoundError,))
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    path = scenario_path(args.scenario)
    scenario = apply_overrides(load_scenario(path), args.drivetrain, args.orientation_deg, args.max_sim_time)
    network, _ = check_inputs(scenario, str(path))
    if args.check:
        print(f"{scenario.name}: ok: network {scenario.network} ({network.length:.3f} m, {len(network.sections)}"
              f" sections), robot {scenario.robot}, orientation {scenario.orientation_deg:g} deg,"
              f" drivetrain {scenario.drivetrain}"
              + "".join(f", {k} {v:g}" if isinstance(v, float) else f", {k} {v}"
                        for k, v in scenario.differential.items()))
        return EXIT_OK
    bag = args.bag or default_bag_path(args.runs_dir, scenario, scenario.drivetrain)
    if bag.exists():
        raise UsageError(f"--bag: {bag}: a bag exists there already (a bag is never overwritten)")
    bag.parent.mkdir(parents=True, exist_ok=True)
    try:
        result = run_scenario(scenario, bag, bag.parent / f"{bag.name}_logs", progress=not args.quiet)
    except ScenarioFailedError as exc:
        print(f"scenario: error: {scenario.name} failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(f"{scenario.name}: {result.stop_reason} at t = {result.sim_time:.2f} s sim "
          f"({result.wall_time:.1f} s wall, {result.real_time_factor:.1f}x real time), s = {result.final_s:.3f} m")
    print(f"bag: {result.bag}")
    if not args.no_analysis:
        from mpc3_monitor.analysis import analyze_bags, print_report

        report = analyze_bags([result.bag], result.out_dir)
        print_report(report)
        print(f"table and figures: {result.out_dir}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
