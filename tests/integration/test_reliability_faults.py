"""Node faults over real DDS with the three installed nodes: a killed differential (limp tracks, monitor ERROR,
recovery on restart), a killed sim (the others keep running, report it, stay idle), a SIGKILLed monitor (the bag
is readable after `repair` up to the last flush) and a lockstep sim whose differential never answers."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import wait_for, write_level_pipe
from mpc3_bringup.ros2run import ros2_run_command
from mpc3_common import interfaces as api
from mpc3_sim.sim_params import SPEC_BY_NAME as SIM_SPECS

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params"
TRACKS = ("track_a", "track_b", "track_c")
W_IN = 12.566                       # rad/s, 120 rpm at the input shaft
TORQUE_TIMEOUT = 0.1                # s wall, the sim's lockstep wait in these tests
PEER_TIMEOUT = 1.0                  # s wall, the monitor's liveness limit in these tests
# the sim runs at its shipped rates here: one control step of sim time (ns)
CONTROL_STEP_NS = round(1e9 / SIM_SPECS["control_rate_hz"].default)
# A long level pipe: in a vertical pipe a robot whose tracks go limp (zero torque) rolls down and out of the pipe
# within the seconds these faults last, and a fast machine runs the lockstep sim at 7x real time or more: 6 m take
# two minutes of sim time, longer than any of these tests waits.
LEVEL_LENGTH = 6.0                  # m
SIM_STATUS, MON_DIFF, MON_SIM, MON_REC = ("mpc3_sim: simulator", "mpc3_monitor: differential", "mpc3_monitor: sim",
                                         "mpc3_monitor: recorder")
OK, WARN, ERROR, STALE = 0, 1, 2, 3
RECORDED = ("/clock", "/joint_states", "/mpc3/track_torque_command", "/mpc3/motor/command", "/mpc3/progress")
BOOT = 90.0                         # s wall: starting nodes and building the world on a loaded 2-core machine

pytestmark = pytest.mark.ros


def level_network(tmp_path: Path) -> Path:
    return write_level_pipe(tmp_path / "long_level.yaml", LEVEL_LENGTH, name="long_level")


def sim_node(env, tmp_path: Path, **parameters) -> NodeProcess:
    return NodeProcess("mpc3_sim", "sim_node", env, tmp_path, parameters={
        "use_sim_time": False, "network_config": str(level_network(tmp_path)), "mode": "lockstep",
        "torque_timeout": TORQUE_TIMEOUT, **parameters})


def differential_node(env, tmp_path: Path) -> NodeProcess:
    return NodeProcess("mpc3_differential", "differential_node", env, tmp_path,
                       params_files=[PARAMS / "differential.yaml"])


def monitor_node(env, tmp_path: Path, bag: Path) -> NodeProcess:
    return NodeProcess("mpc3_monitor", "monitor_node", env, tmp_path, params_files=[PARAMS / "monitor.yaml"],
                       parameters={"bag_path": str(bag),
                                   "peer_timeout": PEER_TIMEOUT, "diagnostics_period": 0.2, "flush_interval": 0.2,
                                   "discovery_period": 0.2, "history_depth": 1000, "scenario": "faults"})


def level_of(status) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


class Probe:
    """The user's view: sends the motor command at 10 Hz (wall) and watches /clock, /joint_states, /diagnostics."""

    def __init__(self, context, torque_publisher: bool = False, answer_with_wrong_stamps: bool = False):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.node = rclpy.create_node("fault_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.Float64, self.JointState = Float64, JointState
        self.cmd_pub = self.node.create_publisher(Float64, "/mpc3/motor/command", qos)
        # A stand-in differential that never answers (or answers every state with a stamp nobody waits for).
        self.torque_pub = (self.node.create_publisher(JointState, "/mpc3/track_torque_command", qos)
                           if torque_publisher else None)
        self.wrong_stamps = answer_with_wrong_stamps
        self.clock_ns = -1
        self.clock_msgs = 0
        self.track_effort: list[float] | None = None
        self.was_driven = False        # some /joint_states since the last reset_driven() had every effort > 0
        self.track_speed: list[float] = [0.0, 0.0, 0.0]
        self.joint_states = 0
        self.status: dict[str, object] = {}
        self.diag_count: dict[str, int] = {}
        self.next_command = 0.0
        self.command = W_IN
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos)
        self.node.create_subscription(JointState, "/joint_states", self._on_joints, qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)

    def _on_clock(self, msg) -> None:
        self.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.clock_msgs += 1

    def _on_joints(self, msg) -> None:
        index = {n: i for i, n in enumerate(msg.name)}
        if all(t in index for t in TRACKS) and len(msg.effort) == len(msg.name):
            self.track_effort = [msg.effort[index[t]] for t in TRACKS]
            self.track_speed = [msg.velocity[index[t]] for t in TRACKS]
            self.was_driven = self.was_driven or self.driven()
        self.joint_states += 1
        if self.torque_pub is not None and self.wrong_stamps:
            reply = self.JointState(name=list(TRACKS), effort=[0.3] * 3, velocity=[0.0] * 3)
            reply.header.stamp.sec = msg.header.stamp.sec + 1000     # answers a step that never comes
            reply.header.stamp.nanosec = msg.header.stamp.nanosec
            self.torque_pub.publish(reply)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            self.status[status.name] = status
            self.diag_count[status.name] = self.diag_count.get(status.name, 0) + 1

    def spin(self, timeout: float = 0.05) -> None:
        now = time.monotonic()
        if now >= self.next_command:
            self.cmd_pub.publish(self.Float64(data=self.command))
            self.next_command = now + 0.1
        self.executor.spin_once(timeout_sec=timeout)

    def level(self, name: str) -> int | None:
        status = self.status.get(name)
        return None if status is None else level_of(status)

    def value(self, name: str, key: str) -> str | None:
        status = self.status.get(name)
        return None if status is None else next((kv.value for kv in status.values if kv.key == key), None)

    def fresh(self, name: str, condition, what: str, timeout: float = 30.0) -> None:
        """Wait until a diagnostics status `name` newer than now satisfies condition(probe)."""
        start = self.diag_count.get(name, 0)
        wait_for(lambda: self.diag_count.get(name, 0) > start and condition(self), timeout, self.spin, what)

    def clock_advances(self, steps: int = 5, timeout: float = 30.0) -> None:
        start = self.clock_ns
        wait_for(lambda: self.clock_ns >= start + steps * CONTROL_STEP_NS, timeout, self.spin,
                 f"/clock to advance {steps} steps past {start * 1e-9:.3f} s")

    def driven(self) -> bool:
        return self.track_effort is not None and all(e > 0.0 for e in self.track_effort)

    def reset_driven(self) -> None:
        self.track_effort, self.was_driven = None, False

    def rolling(self) -> bool:
        """Every track turns forward, and their mean is the commanded speed through the gears (k / j = 10)."""
        mean = sum(self.track_speed) / 3.0
        return all(w > 0.0 for w in self.track_speed) and abs(mean - W_IN / 10.0) < 0.1 * W_IN / 10.0

    def limp(self) -> bool:
        return self.track_effort is not None and all(e == 0.0 for e in self.track_effort)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def probe(rclpy_context):
    p = Probe(rclpy_context)
    yield p
    p.close()


def alive(*procs: NodeProcess) -> None:
    for p in procs:
        assert p.proc.poll() is None, f"{p.argv[0]} died (exit {p.proc.returncode}):\n{p.log()[-3000:]}"


def wait_driven(probe: Probe, *procs: NodeProcess) -> None:
    """Until the tracks were driven (every effort > 0: the spin-up) and the sim reports live torques. Not both at
    one instant: on the level the torque that holds the speed is near zero, either sign, and the sim's diagnostics
    come once a second, after a fast machine's spin-up is over."""
    def ready() -> bool:
        alive(*procs)
        return probe.was_driven and probe.value(SIM_STATUS, "torques_live") == "true"
    wait_for(ready, BOOT, probe.spin, "the sim's tracks to be driven by live torques")


def wait_recorder_idle(probe: Probe, timeout: float = 60.0) -> None:
    """Until two reports of the monitor's recorder in a row count the same /joint_states: nothing of the dead sim's
    is left to write (the nodes still alive go on publishing, and the recorder on recording them)."""
    counts: list[str | None] = []

    def idle() -> bool:
        probe.fresh(MON_REC, lambda p: True, "a recorder report")
        counts.append(probe.value(MON_REC, api.recorder_count_key("/joint_states")))
        return len(counts) >= 2 and counts[-1] == counts[-2]

    wait_for(idle, timeout, probe.spin, "the recorder to have written everything")


def cpu_share(pid: int, seconds: float, probe: Probe) -> float:
    """CPU time (user + system) the process used per wall second over `seconds` of wall time."""
    import psutil

    proc = psutil.Process(pid)
    t0, c0 = time.monotonic(), sum(proc.cpu_times()[:2])
    wait_for(lambda: time.monotonic() - t0 >= seconds, seconds + 10.0, probe.spin, "the CPU sample")
    return (sum(proc.cpu_times()[:2]) - c0) / (time.monotonic() - t0)


def test_killed_differential_makes_the_tracks_limp_and_a_restart_resumes_the_run(node_env, tmp_path, probe):
    bag = tmp_path / "bag"
    with monitor_node(node_env, tmp_path, bag) as mon, differential_node(node_env, tmp_path) as diff, \
            sim_node(node_env, tmp_path) as sim:
        wait_driven(probe, mon, diff, sim)
        probe.fresh(MON_DIFF, lambda p: p.level(MON_DIFF) == OK, "the monitor to see the differential OK")

        diff.proc.send_signal(signal.SIGKILL)            # a crash: no clean shutdown
        diff.proc.wait(10)
        # Within the timeout the sim steps limp: zero applied torque, sim time still advancing, reported.
        wait_for(probe.limp, 30.0, probe.spin, "the tracks to go limp (zero effort on /joint_states)")
        probe.clock_advances()
        probe.fresh(SIM_STATUS, lambda p: p.value(SIM_STATUS, "torques_live") == "false"
                    and p.level(SIM_STATUS) == WARN, "the sim to report that torques are not live")
        assert "no live torques" in probe.status[SIM_STATUS].message
        wait_for(lambda: "no torque reply" in sim.log(), 30.0, probe.spin, "the sim's timeout warning")
        probe.fresh(MON_DIFF, lambda p: p.level(MON_DIFF) == ERROR, "the monitor to report the differential ERROR")
        assert "no /mpc3/track_torque_command" in probe.status[MON_DIFF].message
        alive(mon, sim)
        timeouts = int(probe.value(SIM_STATUS, "torque_timeouts"))

        # The differential comes back: torques flow again, the tracks are driven, everyone is OK again.
        probe.reset_driven()
        with differential_node(node_env, tmp_path) as diff2:
            wait_driven(probe, mon, diff2, sim)
            probe.fresh(MON_DIFF, lambda p: p.level(MON_DIFF) == OK, "the monitor to see the differential again")
            probe.fresh(SIM_STATUS, lambda p: p.level(SIM_STATUS) == OK, "the sim OK again")
            assert int(probe.value(SIM_STATUS, "torque_timeouts")) >= timeouts
            probe.clock_advances()
            # On the level the torque that holds the speed is near zero, either sign: judge the speeds. A step whose
            # reply misses the wall timeout on a loaded machine is stepped limp, so wait for the speed, bounded.
            wait_for(probe.rolling, 60.0, probe.spin,
                     lambda: f"the tracks to roll at the commanded speed again (now {probe.track_speed})")
            assert diff2.stop(signal.SIGTERM) == 0
        assert sim.stop(signal.SIGTERM) == 0, sim.log()[-3000:]
        assert mon.stop(signal.SIGINT) == 0, mon.log()
        assert "Traceback" not in mon.log()


def test_killed_sim_is_reported_and_the_others_keep_running_idle(node_env, tmp_path, probe):
    bag = tmp_path / "bag"
    with monitor_node(node_env, tmp_path, bag) as mon, differential_node(node_env, tmp_path) as diff, \
            sim_node(node_env, tmp_path) as sim:
        wait_driven(probe, mon, diff, sim)
        probe.fresh(MON_SIM, lambda p: p.level(MON_SIM) == OK, "the monitor to see the sim OK")
        sim.proc.send_signal(signal.SIGKILL)
        sim.proc.wait(10)
        probe.fresh(MON_SIM, lambda p: p.level(MON_SIM) == ERROR, "the monitor to report the sim ERROR")
        assert "/clock has not advanced" in probe.status[MON_SIM].message
        diff_diags = probe.diag_count.get("mpc3_differential: drivetrain", 0)
        wait_recorder_idle(probe)          # a monitor behind the sim may still be writing its backlog: not idling
        shares = {"differential": cpu_share(diff.proc.pid, 4.0, probe), "monitor": cpu_share(mon.proc.pid, 4.0, probe)}
        print("CPU with the sim dead: " + ", ".join(f"{k} {v:.1%} of a core" for k, v in shares.items()))
        for name, share in shares.items():
            assert share < 0.30, f"{name} spins at {share:.0%} of a core with the sim dead"
        # Both still alive and talking: diagnostics keep coming from each.
        assert probe.diag_count.get("mpc3_differential: drivetrain", 0) > diff_diags
        probe.fresh(MON_SIM, lambda p: p.level(MON_SIM) == ERROR, "the monitor still reporting")
        alive(mon, diff)
        assert diff.stop(signal.SIGTERM) == 0
        assert mon.stop(signal.SIGTERM) == 0, mon.log()
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:                       # closed cleanly although the clock source died
        assert reader.message_count > 0


def test_sigkilled_monitor_leaves_a_bag_that_repair_makes_readable_up_to_the_last_flush(node_env, tmp_path,
                                                                                         probe):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "bag"
    with monitor_node(node_env, tmp_path, bag) as mon, differential_node(node_env, tmp_path) as diff, \
            sim_node(node_env, tmp_path) as sim:
        wait_driven(probe, mon, diff, sim)
        # Let it record a while: the flushed count must pass a few hundred messages of the live run.
        wait_for(lambda: int(probe.value(MON_REC, api.KEY_RECORDER_FLUSHED) or 0) >= 2000
                 and all(int(probe.value(MON_REC, f"count {t}") or 0) > 0 for t in RECORDED), BOOT, probe.spin,
                 "the monitor to record every topic and flush 2000 messages")
        probe.fresh(MON_REC, lambda p: True, "one more recorder status")
        flushed = int(probe.value(MON_REC, api.KEY_RECORDER_FLUSHED))
        written = int(probe.value(MON_REC, "messages"))
        mon.proc.send_signal(signal.SIGKILL)
        assert mon.proc.wait(10) == -signal.SIGKILL
        alive(diff, sim)
        assert sim.stop(signal.SIGTERM) == 0, sim.log()[-3000:]
        assert diff.stop(signal.SIGTERM) == 0, diff.log()[-3000:]
    assert not (bag / "metadata.yaml").exists()
    argv = ros2_run_command("mpc3_monitor", "repair", extra_args=[str(bag)], env=node_env)
    result = subprocess.run(argv, env=node_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "repaired" in result.stdout and "Traceback" not in result.stderr
    with Reader(bag) as reader:
        counts: dict[str, int] = {}
        last_clock = -1
        for conn, timestamp, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/clock":
                assert timestamp >= last_clock
                last_clock = timestamp
    total = sum(counts.values())
    print(f"SIGKILL: last reported flushed {flushed}, written {written}, recovered {total} messages")
    assert total >= flushed
    for topic in RECORDED:
        assert counts.get(topic, 0) > 0, (topic, counts)


def test_lockstep_sim_whose_differential_never_answers_steps_limp(node_env, tmp_path, rclpy_context):
    probe = Probe(rclpy_context, torque_publisher=True)        # matched, but silent
    started = time.monotonic()
    try:
        with sim_node(node_env, tmp_path) as sim:
            wait_for(lambda: probe.clock_ns > 0 or sim.proc.poll() is not None, BOOT, probe.spin,
                     "the sim to arm and step")
            alive(sim)
            probe.clock_advances(10)
            assert probe.limp()
            wait_for(lambda: "no torque reply" in sim.log() and "stepping limp" in sim.log(), 30.0, probe.spin,
                     "the timeout warning")
            probe.fresh(SIM_STATUS, lambda p: int(p.value(SIM_STATUS, "torque_timeouts")) >= 10,
                        "the sim to count its timeouts")
            assert probe.value(SIM_STATUS, "torques_live") == "false"
            # Rate-limited: at most one timeout warning per 2 s of wall time since the node started (plus the first);
            # unthrottled there would be one per limp step, ten a second
            warned = [line for line in sim.log().splitlines() if "no torque reply" in line]
            assert len(warned) <= 2 + int((time.monotonic() - started) / 2.0) + 1, warned
            assert sim.stop(signal.SIGINT) == 0, sim.log()[-3000:]
    finally:
        probe.close()


def test_replies_with_stamps_nobody_waits_for_are_ignored_and_the_sim_goes_on(node_env, tmp_path, rclpy_context):
    probe = Probe(rclpy_context, torque_publisher=True, answer_with_wrong_stamps=True)
    try:
        with sim_node(node_env, tmp_path) as sim:
            wait_for(lambda: probe.clock_ns > 0 or sim.proc.poll() is not None, BOOT, probe.spin,
                     "the sim to arm and step")
            alive(sim)
            probe.clock_advances(10)
            assert probe.limp()                          # the wrong replies were not applied
            wait_for(lambda: "stale torque reply" in sim.log(), 30.0, probe.spin, "the stale-reply warning")
            assert sim.stop(signal.SIGTERM) == 0, sim.log()[-3000:]
    finally:
        probe.close()


def test_lockstep_sim_without_any_differential_holds_responsively(node_env, tmp_path, probe):
    """By design the sim does not start its clock before a torque publisher exists; it is not hung: it reports
    that it waits and does not spin the CPU."""
    with sim_node(node_env, tmp_path) as sim:
        wait_for(lambda: "holding until a torque publisher" in sim.log() or sim.proc.poll() is not None, BOOT,
                 probe.spin, "the sim to start holding")
        alive(sim)
        wait_for(lambda: probe.status.get(SIM_STATUS) is not None, 10.0, probe.spin, "the sim's diagnostics")
        probe.fresh(SIM_STATUS, lambda p: p.value(SIM_STATUS, "state") == "waiting for a torque publisher",
                    "the sim to say it waits")
        assert probe.clock_ns <= 0
        share = cpu_share(sim.proc.pid, 3.0, probe)
        print(f"CPU of a holding sim: {share:.1%} of a core")
        assert share < 0.30
        assert sim.stop(signal.SIGTERM) == 0, sim.log()[-3000:]


# Regression test: SIGTERM used to hit the loop inside a publish after rclpy's own handler had shut the context
# down (RCLError, traceback, exit code 1 in about half of the stops); fixed by the sim's own signal handlers.
def test_sim_exits_0_on_sigterm_while_stepping_with_every_topic_subscribed(node_env, tmp_path, probe):
    bag = tmp_path / "bag"
    codes = []
    with monitor_node(node_env, tmp_path, bag) as mon, differential_node(node_env, tmp_path) as diff:
        for _ in range(5):
            probe.reset_driven()
            with sim_node(node_env, tmp_path) as sim:
                wait_driven(probe, mon, diff, sim)
                probe.clock_advances(100)
                code = sim.stop(signal.SIGTERM)
                codes.append((code, "Traceback" in sim.log()))
        diff.stop(signal.SIGTERM)
        mon.stop(signal.SIGTERM)
    print(f"sim SIGTERM while stepping: (exit code, traceback) {codes}")
    assert codes == [(0, False)] * 5


# Regression test: the recorder used to miss the first 11-127 control steps (it discovers topics every 0.5 s);
# the runner now starts the sim paused and resumes it once the recorder subscribes.
@pytest.mark.slow
def test_a_scenario_run_records_from_the_first_step(node_env, tmp_path):
    """A race, so three short runs: before the fix the bag began 11 to 127 control steps late in 5 of 7 runs."""
    from rosbags.rosbag2 import Reader

    from mpc3_bringup.scenario import run_scenario
    from mpc3_common.config.scenario import ScenarioConfig

    scenario = ScenarioConfig.model_validate({
        "name": "start_gap", "network": "networks/straight.yaml", "drivetrain": "ood3",
        "motor": {"kind": "constant", "speed": W_IN}, "stop": {"at_end": False, "max_sim_time": 1.0,
                                                               "max_wall_time": 120.0}})
    first_steps = []
    for k in range(3):
        bag = tmp_path / f"bag{k}"
        run_scenario(scenario, bag, tmp_path / f"logs{k}", env=node_env, progress=False)
        with Reader(bag) as reader:
            clocks = [c for c in reader.connections if c.topic == "/clock"]
            first = min(int.from_bytes(raw[4:8], "little", signed=True) * 1_000_000_000
                        + int.from_bytes(raw[8:12], "little") for _, _, raw in reader.messages(connections=clocks))
        first_steps.append(round(first * 240e-9))
    print(f"first control step in each bag: {first_steps}")
    assert first_steps == [0, 0, 0], f"control steps missing at the start of the bags: {first_steps}"
