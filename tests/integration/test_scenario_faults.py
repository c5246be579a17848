"""The scenario runner survives a killed differential: it pauses the sim, starts the differential again, and the
run goes on to the far end with no step lost from the bag."""

from __future__ import annotations

import bisect
import random
import re
import signal
import threading
import time
from dataclasses import dataclass

import psutil
import pytest

from conftest import write_level_pipe
from mpc3_bringup.scenario import run_scenario
from mpc3_common import interfaces as api
from mpc3_common.config.scenario import ScenarioConfig
from mpc3_monitor.monitor_params import SPEC_BY_NAME as MONITOR_PARAMS

W_IN = 12.566370614359172
KILL_AT = 2.0                      # s of sim time
MONITOR_KILL_AT = 18.0             # late enough that the unflushed bound is not the start of the run
CONTROL_STEP_NS = round(1e9 / 30.0)

pytestmark = pytest.mark.ros


@pytest.fixture
def level_pipe(tmp_path):
    return write_level_pipe(tmp_path / "level.yaml", 0.45)         # about 7 s of sim time to the far end


@pytest.fixture
def long_level_pipe(tmp_path):
    return write_level_pipe(tmp_path / "long_level.yaml", 1.5)     # about 26 s


def _node_processes(executable: str) -> list[psutil.Process]:
    return [p for p in psutil.Process().children(recursive=True)
            if p.is_running() and any(executable in part for part in p.cmdline())]


@dataclass(frozen=True)
class Kill:
    sim_s: float        # /clock as the test's node had it when the signal was sent
    executable: str
    sig: int
    pid: int
    wall_s: float       # time.monotonic() when it was sent


@dataclass(frozen=True)
class RecorderReport:
    wall_s: float       # time.monotonic() when the monitor's recorder status arrived
    bag: str            # the part it records to
    messages: int       # written so far
    flushed: int        # of which on disk
    joint_states: int   # /joint_states written so far


class Killer:
    """Watches /clock from the test's own node (a thread) and sends each (sim time s, executable, signal) of a
    schedule to the runner's node process of that name once /clock has passed its time. It keeps the wall time
    at which each /clock arrived, so a bound given in wall seconds (the monitor's flush interval) can be turned
    into control steps at the speed the run really had."""

    def __init__(self, context, schedule: list[tuple[float, str, int]]):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        self.node = rclpy.create_node("fault_injector", context=context)
        self.clock_ns = -1
        self.clock_walls: list[tuple[float, int]] = []      # (time.monotonic(), /clock ns) per /clock received
        self.recorder_reports: list[RecorderReport] = []
        self.node.create_subscription(Clock, api.CLOCK, self._on_clock, 10)
        self.node.create_subscription(DiagnosticArray, api.DIAGNOSTICS, self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pending = sorted(schedule)
        self.sent: list[Kill] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run)

    def _on_clock(self, msg) -> None:
        self.clock_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        self.clock_walls.append((time.monotonic(), self.clock_ns))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == api.RECORDER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                if api.KEY_RECORDER_FLUSHED in values:
                    self.recorder_reports.append(RecorderReport(
                        time.monotonic(), values[api.KEY_RECORDER_BAG], int(values[api.KEY_RECORDER_MESSAGES]),
                        int(values[api.KEY_RECORDER_FLUSHED]),
                        int(values.get(api.recorder_count_key(api.resolve(api.JOINT_STATES)), "0"))))

    def durable_joint_states(self, before_wall_s: float) -> int:
        """How many /joint_states the recorder had made durable in its first bag part by `before_wall_s`, from its
        own reports: every message of a report is on disk once a later report's flushed count reaches it."""
        reports = [r for r in self.recorder_reports if r.wall_s < before_wall_s]
        first_part = [r for r in reports if r.bag == reports[0].bag] if reports else []
        durable = [r.joint_states for k, r in enumerate(first_part)
                   if any(later.flushed >= r.messages for later in first_part[k + 1:])]
        return max(durable, default=0)

    def step_at(self, wall_s: float) -> int:
        """The control step /clock had reached at a wall time (0 before the first /clock)."""
        walls = [wall for wall, _ in self.clock_walls]
        i = bisect.bisect_right(walls, wall_s)
        return step_of(self.clock_walls[i - 1][1] * 1e-9) if i else 0

    def _run(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)
            while self.pending and self.clock_ns >= self.pending[0][0] * 1e9:
                _, executable, sig = self.pending.pop(0)
                for proc in _node_processes(executable):
                    proc.send_signal(sig)
                    self.sent.append(Kill(self.clock_ns * 1e-9, executable, sig, proc.pid, time.monotonic()))

    def __enter__(self) -> Killer:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(10)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def step_of(sim_s: float) -> int:
    return round(sim_s * 1e9 / CONTROL_STEP_NS)


def control_steps(bag) -> list[int]:
    """The control-step numbers of every /joint_states in the bag, sorted and unique."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        joints = [c for c in reader.connections if c.topic == "/" + api.JOINT_STATES]
        stamps = [store.deserialize_cdr(raw, conn.msgtype).header.stamp
                  for conn, _, raw in reader.messages(connections=joints)]
    return sorted({round((h.sec * 10**9 + h.nanosec) / CONTROL_STEP_NS) for h in stamps})


def assert_no_step_missing(steps: list[int]) -> None:
    assert steps and steps[0] == 0, "the bag does not start at the first control step"
    missing = missing_steps(steps)
    assert not missing, f"control steps missing from the bag: {missing[:10]} ({len(missing)})"


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_differential_is_restarted_and_the_run_reaches_the_end(tmp_path, node_env, rclpy_context,
                                                                        level_pipe, sig, capfd):
    scenario = ScenarioConfig.model_validate({
        "name": "killed_differential", "network": str(level_pipe), "motor": {"kind": "constant", "speed": W_IN},
        "stop": {"max_sim_time": 30.0, "max_wall_time": 240.0}})
    with Killer(rclpy_context, [(KILL_AT, "differential_node", sig)]) as killer:
        result = run_scenario(scenario, tmp_path / "bag", tmp_path / "logs", env=node_env, progress=False)
    assert len(killer.sent) == 1, "the differential was not found to kill"
    assert result.stop_reason == "robot left the far end", result
    err = capfd.readouterr().err
    assert "the differential died" in err and "restart 1 of 3" in err, err
    assert (tmp_path / "logs" / "differential.1.log").exists()
    # the sim was paused while the differential was down: every control step is in the bag, none skipped
    steps = control_steps(result.bag)
    assert_no_step_missing(steps)
    assert steps[-1] * CONTROL_STEP_NS > KILL_AT * 1e9


SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGKILL": signal.SIGKILL}


def fault_schedule(seed: int, duration: float) -> list[tuple[float, str, int]]:
    """One to three kills at random sim times, each of the differential or the monitor (restarted by the runner)
    with SIGINT, SIGTERM or SIGKILL, and in a quarter of the schedules the sim last (the run stops, saying why)."""
    rnd = random.Random(seed)
    kills = [(round(rnd.uniform(0.5, duration), 2), rnd.choice(["differential_node", "monitor_node"]),
              SIGNALS[rnd.choice(list(SIGNALS))]) for _ in range(rnd.randint(1, 3))]
    if rnd.random() < 0.25:
        kills.append((round(rnd.uniform(max(k[0] for k in kills), duration), 2), "sim_node",
                      SIGNALS[rnd.choice(list(SIGNALS))]))
    return sorted(kills)


def gap_blocks(gap: list[int]) -> list[tuple[int, int]]:
    blocks: list[tuple[int, int]] = []
    for step in gap:
        if blocks and step == blocks[-1][1] + 1:
            blocks[-1] = (blocks[-1][0], step)
        else:
            blocks.append((step, step))
    return blocks


DIED = re.compile(r"the monitor died \(exit code -?\d+\) at t = ([0-9.]+) s")
PAUSED = re.compile(r"the sim is (?:already )?paused at t = ([0-9.]+) s")
EVENT = re.compile(f"(?:{DIED.pattern})|(?:{PAUSED.pattern})")
# What a killed monitor may not have written: what came after its last flush, one flush interval of wall time
# before the kill at most, plus what was still queued for its writer or late on its timer (the margin).
UNFLUSHED_WALL_S = MONITOR_PARAMS["flush_interval"].default + 2.0


def pauses_after_deaths(err: str) -> list[tuple[int, int]]:
    """(step at which the runner saw a monitor die, step at which it then paused the sim), from its messages."""
    out, died = [], None
    for match in EVENT.finditer(err):
        if match.group(1) is not None:
            died = step_of(float(match.group(1)))
        elif died is not None:
            out.append((died, step_of(float(match.group(2)))))
            died = None
    return out


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20), ids=lambda seed: f"seed{seed}")
def test_random_kills_in_the_paper_run_lose_nothing(tmp_path, node_env, rclpy_context, seed, capfd):
    """`make test-slow`: the paper scenario with the kills of fault_schedule(seed) (replay one by its id). The run
    completes (or stops naming the dead sim), and the bag holds every control step except where a monitor was
    down: just before the runner saw it die (its unflushed or undrained last messages)."""
    from mpc3_bringup.scenario import ScenarioFailedError, scenario_path
    from mpc3_common.config.scenario import load_scenario

    scenario = load_scenario(scenario_path("paper_mu0"))
    schedule = fault_schedule(seed, 50.0)
    bag = tmp_path / "bag"
    failure = None
    with Killer(rclpy_context, schedule) as killer:
        try:
            result = run_scenario(scenario, bag, tmp_path / "logs", env=node_env, progress=False)
        except ScenarioFailedError as exc:
            failure = str(exc)
    err = capfd.readouterr().err
    print(f"seed {seed}: schedule {schedule}\nsent {killer.sent}\n{err}")
    if any(kill.executable == "sim_node" for kill in killer.sent):
        assert failure is not None and "sim node died" in failure, failure
    else:
        assert failure is None, failure
        assert result.stop_reason == "robot left the far end", result
    steps = control_steps(bag)
    assert steps and steps[0] == 0, "the bag does not start at the first control step"
    deaths = pauses_after_deaths(err)
    windows = []                        # (first, last) control steps that may be missing, per monitor kill
    for kill in (k for k in killer.sent if k.executable == "monitor_node"):
        later = [(died, paused) for died, paused in deaths if died >= step_of(kill.sim_s)]
        if later:
            windows.append((killer.step_at(kill.wall_s - UNFLUSHED_WALL_S), later[0][1] + 1))
    for first, last in gap_blocks(missing_steps(steps)):
        assert any(lo <= first and last <= hi for lo, hi in windows), \
            f"steps {first}..{last} missing, not where a monitor was down (windows {windows})"


def missing_steps(steps: list[int]) -> list[int]:
    return sorted(set(range(steps[-1] + 1)) - set(steps))


def test_a_killed_monitor_is_restarted_and_the_bag_has_every_step_it_was_alive_for(tmp_path, node_env,
                                                                                  rclpy_context, long_level_pipe,
                                                                                  capfd):
    """SIGKILL: a crash. (SIGINT and SIGTERM make the monitor drain its queues and close its part first, for up
    to drain_timeout = 10 s of wall time while the sim runs on; the random schedules below cover them.)"""
    sig = signal.SIGKILL
    scenario = ScenarioConfig.model_validate({
        "name": "killed_monitor", "network": str(long_level_pipe), "motor": {"kind": "constant", "speed": W_IN},
        "stop": {"max_sim_time": 45.0, "max_wall_time": 240.0}})
    bag = tmp_path / "bag"
    with Killer(rclpy_context, [(MONITOR_KILL_AT, "monitor_node", sig)]) as killer:
        result = run_scenario(scenario, bag, tmp_path / "logs", env=node_env, progress=False)
    assert len(killer.sent) == 1, "the monitor was not found to kill"
    assert result.stop_reason == "robot left the far end", result
    err = capfd.readouterr().err
    assert "the monitor died" in err and "2 parts merged into" in err, err
    assert not (tmp_path / "bag_parts").exists()              # merged, then removed
    steps = control_steps(bag)
    gap = missing_steps(steps)
    kill = killer.sent[0]
    # The gap lies where the monitor was down: from the first step it had not made durable (by its own reports
    # before the kill) to the step at which the runner paused the sim (it says where); one block, none elsewhere.
    durable = killer.durable_joint_states(kill.wall_s)
    [paused_at] = [step_of(float(t)) for t in PAUSED.findall(err)]
    print(f"killed at step {step_of(kill.sim_s)}, {durable} steps durable, paused at step {paused_at}; "
          f"missing {gap[:3]}..{gap[-3:]} ({len(gap)})")
    assert durable > 0, "no recorder report showed a flush before the kill"
    assert steps[0] == 0 and steps[-1] * CONTROL_STEP_NS > MONITOR_KILL_AT * 1e9
    if gap:
        assert gap == list(range(gap[0], gap[-1] + 1)), "more than one gap"
        assert durable <= gap[0] and gap[-1] <= paused_at + 1, (durable, paused_at, gap[0], gap[-1])
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:                               # the run facts survived the merge
        custom = dict(reader.storage.metadata.custom or {})
    assert custom.get("mpc3.scenario") == "killed_monitor" and api.BAG_FINISHED_S in custom, custom
