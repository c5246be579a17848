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
import yaml

from mpc3_bringup.scenario import run_scenario
from mpc3_common import interfaces as api
from mpc3_common.config.scenario import ScenarioConfig
from mpc3_monitor.monitor_params import SPEC_BY_NAME as MONITOR_PARAMS

W_IN = 12.566370614359172
KILL_AT = 2.0                      # s of sim time
MONITOR_KILL_AT = 18.0             # late enough that the unflushed bound is not the start of the run
CONTROL_STEP_NS = round(1e9 / 30.0)

pytestmark = pytest.mark.ros


def _level_pipe(path, length: float):
    path.write_text(yaml.safe_dump({"network": {
        "name": "level", "inner_radius": 0.1379,
        "start": {"position": [0.0, 0.0, 0.1379], "direction": [1.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
        "sections": [{"type": "straight", "length": length}]}}))
    return path


@pytest.fixture
def level_pipe(tmp_path):
    return _level_pipe(tmp_path / "level.yaml", 0.45)         # about 7 s of sim time to the far end


@pytest.fixture
def long_level_pipe(tmp_path):
    return _level_pipe(tmp_path / "long_level.yaml", 1.5)     # about 26 s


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


class Killer:
    """Watches /clock from the test's own node (a thread) and sends each (sim time s, executable, signal) of a
    schedule to the runner's node process of that name once /clock has passed its time. It keeps the wall time
    at which each /clock arrived, so a bound given in wall seconds (the monitor's flush interval) can be turned
    into control steps at the speed the run really had."""

    def __init__(self, context, schedule: list[tuple[float, str, int]]):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        self.node = rclpy.create_node("fault_injector", context=context)
        self.clock_ns = -1
        self.clock_walls: list[tuple[float, int]] = []      # (time.monotonic(), /clock ns) per /clock received
        self.node.create_subscription(Clock, api.CLOCK, self._on_clock, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pending = sorted(schedule)
        self.sent: list[Kill] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run)

    def _on_clock(self, msg) -> None:
        self.clock_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        self.clock_walls.append((time.monotonic(), self.clock_ns))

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
# What a SIGKILLed monitor may not have flushed: what came after its last flush, one flush interval of wall time
# before the kill at most, plus what was still queued for its writer or late on its timer (the margin).
UNFLUSHED_WALL_S = MONITOR_PARAMS["flush_interval"].default + 0.5
DETECT_STEPS = 60       # control steps the sim may take between the monitor's exit and the runner's pause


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
    deaths = [step_of(float(t)) for t in DIED.findall(err)]
    windows = []                        # (first, last) control steps that may be missing, per monitor kill
    for kill in (k for k in killer.sent if k.executable == "monitor_node"):
        later = [d for d in deaths if d >= step_of(kill.sim_s)]
        if later:
            windows.append((killer.step_at(kill.wall_s - UNFLUSHED_WALL_S), min(later) + DETECT_STEPS))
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
    killed_at, unflushed_from = step_of(kill.sim_s), killer.step_at(kill.wall_s - UNFLUSHED_WALL_S)
    # The gap lies where the monitor was down: from its last flush (at most flush_interval of wall time before the
    # kill) to the pause the runner puts the sim in; one block, none elsewhere.
    print(f"killed at step {killed_at}, unflushed from step {unflushed_from} at the earliest; "
          f"missing {gap[:3]}..{gap[-3:]} ({len(gap)})")
    assert steps[0] == 0 and steps[-1] * CONTROL_STEP_NS > MONITOR_KILL_AT * 1e9
    if gap:
        assert gap == list(range(gap[0], gap[-1] + 1)), "more than one gap"
        assert unflushed_from <= gap[0] and gap[-1] <= killed_at + DETECT_STEPS, (unflushed_from, killed_at, gap)
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:                               # the run facts survived the merge
        custom = dict(reader.storage.metadata.custom or {})
    assert custom.get("mpc3.scenario") == "killed_monitor" and api.BAG_FINISHED_S in custom, custom
