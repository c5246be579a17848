"""The end of the pipe is a state: the installed sim, differential and monitor drive a robot out of a short level
pipe, and the sim's `at_end` decides what follows (hold, pause, continue, shutdown); /mpc3/finished is latched
and the bag's metadata says when and where the run ended."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import wait_for, write_level_pipe
from mpc3_common import interfaces as api

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params"
W_IN = 12.566370614359172          # rad/s at the input shaft: 50.27 mm/s at the tracks
LENGTH = 0.35                      # m of level pipe: the body (0.2 m long) starts at s = 0.1 and leaves at 0.35
BOOT = 90.0                        # s wall: starting the nodes on a loaded 2-core machine
SIM_STATUS = "mpc3_sim: simulator"

pytestmark = pytest.mark.ros


@pytest.fixture
def short_pipe(tmp_path) -> Path:
    return write_level_pipe(tmp_path / "short_level.yaml", LENGTH, name="short_level")


class Watcher:
    """The user's view: `ros2 topic pub --rate 10` of the motor command, and /clock, /odom, /diagnostics and the
    latched /mpc3/finished."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Bool, Float64

        self.node = rclpy.create_node("at_end_watcher", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.Float64 = Float64
        self.cmd = self.node.create_publisher(Float64, "/" + api.MOTOR_COMMAND, api.COMMAND_QOS.profile())
        self.clock_ns = -1
        self.position = None
        self.finished: list[bool] = []
        self.status: dict[str, str] = {}
        self.statuses: dict[str, str] = {}     # every node's status name -> its last message
        self.status_count = 0
        self.next_command = 0.0
        self.command = W_IN               # rad/s, published at 10 Hz
        self.node.create_subscription(Clock, api.CLOCK, self._on_clock, 10)
        self.node.create_subscription(Odometry, "/" + api.ODOM, self._on_odom, 10)
        self.node.create_subscription(DiagnosticArray, "/" + api.DIAGNOSTICS, self._on_diag, 100)
        self.node.create_subscription(Bool, "/" + api.FINISHED, lambda m: self.finished.append(m.data),
                                      api.LATCHED_QOS.profile())

    def _on_clock(self, msg) -> None:
        self.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _on_odom(self, msg) -> None:
        p = msg.pose.pose.position
        self.position = (p.x, p.y, p.z)

    def _on_diag(self, msg) -> None:
        for s in msg.status:
            self.statuses[s.name] = s.message
            if s.name == SIM_STATUS:
                self.status = {"message": s.message, **{kv.key: kv.value for kv in s.values}}
                self.status_count += 1

    def spin(self, timeout: float = 0.05) -> None:
        now = time.monotonic()
        if now >= self.next_command:
            self.cmd.publish(self.Float64(data=self.command))
            self.next_command = now + 0.1
        self.executor.spin_once(timeout_sec=timeout)

    def wait(self, condition, timeout: float, what) -> None:
        wait_for(condition, timeout, self.spin, what)

    def sim_seconds_pass(self, seconds: float, timeout: float = 60.0) -> None:
        start = self.clock_ns
        self.wait(lambda: self.clock_ns >= start + seconds * 1e9, timeout, f"/clock to advance {seconds} s")

    def fresh_status(self, timeout: float = 30.0) -> dict[str, str]:
        start = self.status_count
        self.wait(lambda: self.status_count > start + 1, timeout, "two fresh sim diagnostics")
        return self.status

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def watcher(rclpy_context):
    w = Watcher(rclpy_context)
    yield w
    w.close()


def sim(node_env, tmp_path, network: Path, at_end: str) -> NodeProcess:
    return NodeProcess("mpc3_sim", "sim_node", node_env, tmp_path, params_files=[PARAMS / "sim.yaml"],
                       parameters={"network_config": str(network), "at_end": at_end})


def differential(node_env, tmp_path) -> NodeProcess:
    return NodeProcess("mpc3_differential", "differential_node", node_env, tmp_path,
                       params_files=[PARAMS / "differential.yaml"])


def recording_monitor(node_env, tmp_path, bag: Path, scenario: str) -> NodeProcess:
    return NodeProcess("mpc3_monitor", "monitor_node", node_env, tmp_path, params_files=[PARAMS / "monitor.yaml"],
                       parameters={"bag_path": str(bag), "scenario": scenario})


def held_still(w: Watcher, seconds: float) -> tuple[float, float, float]:
    """Once the sim holds the body: where, after checking it stays there (within 1 mm) for `seconds` of sim time."""
    w.wait(lambda: w.status.get("state") == "held at the exit", 30.0, "the sim to hold the body")
    held_at = w.position
    w.sim_seconds_pass(seconds)
    moved = max(abs(a - b) for a, b in zip(w.position, held_at, strict=True))
    assert moved < 1e-3, f"the held body moved {moved * 1e3:.2f} mm in {seconds:g} s"
    return held_at


def drive_out(w: Watcher, *procs: NodeProcess) -> None:
    def out() -> bool:
        for p in procs:
            assert p.proc.poll() is None, f"{p.argv[0]} died:\n{p.log()[-3000:]}"
        return True in w.finished
    w.wait(out, BOOT, "the robot to leave the far end (/mpc3/finished true)")


def test_hold_keeps_the_body_at_the_exit_while_the_clock_runs_and_the_bag_records_the_end(
        node_env, tmp_path, short_pipe, watcher):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "bag"
    with recording_monitor(node_env, tmp_path, bag, "at_end") as monitor, differential(node_env, tmp_path) as diff, \
            sim(node_env, tmp_path, short_pipe, "hold") as s:
        drive_out(watcher, monitor, diff, s)
        held_at = held_still(watcher, 5.0)                  # the clock runs on, the motor still commanded
        assert held_at[0] > LENGTH, held_at                 # the body's centre is past the exit
        status = watcher.fresh_status()
        assert status["state"] == "held at the exit" and status["finished"] == "true", status
        assert watcher.finished.count(True) == 1             # published once
        track = api.MONITOR_STATUS_PREFIX + "track_b"
        watcher.wait(lambda: watcher.statuses.get(track) == "finished: the body has left the pipe", 30.0,
                     "the monitor to report the end, not a stall or a lost wall")
        assert s.stop(signal.SIGINT) == 0
        assert diff.stop(signal.SIGINT) == 0
        assert monitor.stop(signal.SIGINT) == 0, monitor.log()
    with Reader(bag) as reader:
        custom = dict(reader.storage.metadata.custom or {})
    assert float(custom[api.BAG_FINISHED_S]) > LENGTH
    assert float(custom[api.BAG_FINISHED_SIM_TIME]) > 0.0


def test_driven_backwards_out_of_the_near_end_the_body_is_held_at_the_entry(node_env, tmp_path, short_pipe, watcher):
    """Reversing out of the pipe is an end as well: the body is held at the entry, not left to fall on in the void,
    and the bag says where the run ended."""
    from rosbags.rosbag2 import Reader

    watcher.command = -W_IN
    bag = tmp_path / "bag"
    with recording_monitor(node_env, tmp_path, bag, "backing_out") as monitor, \
            differential(node_env, tmp_path) as diff, sim(node_env, tmp_path, short_pipe, "hold") as s:
        drive_out(watcher, monitor, diff, s)
        held_at = held_still(watcher, 2.0)
        assert held_at[0] < 0.0, held_at                     # the body's centre is before the entry (s < 0)
        assert "left the near end" in s.log()
        assert s.stop(signal.SIGINT) == 0
        assert diff.stop(signal.SIGINT) == 0
        assert monitor.stop(signal.SIGINT) == 0, monitor.log()
    with Reader(bag) as reader:
        custom = dict(reader.storage.metadata.custom or {})
    assert float(custom[api.BAG_FINISHED_S]) < 0.0


def test_pause_stops_the_clock_at_the_end(node_env, tmp_path, short_pipe, watcher):
    with differential(node_env, tmp_path) as diff, sim(node_env, tmp_path, short_pipe, "pause") as s:
        drive_out(watcher, diff, s)
        watcher.wait(lambda: watcher.status.get("state") == "paused", 30.0, "the sim to pause")
        first = float(watcher.fresh_status()["sim_time"])
        second = float(watcher.fresh_status()["sim_time"])
        assert second == first, f"the clock ran on while paused: {first} -> {second} s"
        assert s.stop(signal.SIGINT) == 0
        assert diff.stop(signal.SIGINT) == 0


def test_continue_lets_the_robot_go_on_past_the_end(node_env, tmp_path, short_pipe, watcher):
    with differential(node_env, tmp_path) as diff, sim(node_env, tmp_path, short_pipe, "continue") as s:
        drive_out(watcher, diff, s)
        at_end = watcher.position
        watcher.sim_seconds_pass(2.0)
        moved = max(abs(a - b) for a, b in zip(watcher.position, at_end, strict=True))
        assert moved > 0.02, f"the body moved only {moved * 1e3:.1f} mm in 2 s after the end"
        assert watcher.fresh_status()["state"] == "running"
        assert s.stop(signal.SIGINT) == 0
        assert diff.stop(signal.SIGINT) == 0


def test_shutdown_exits_cleanly_at_the_end(node_env, tmp_path, short_pipe, watcher):
    with differential(node_env, tmp_path) as diff, sim(node_env, tmp_path, short_pipe, "shutdown") as s:
        drive_out(watcher, diff, s)
        watcher.wait(lambda: s.proc.poll() is not None, 30.0, "the sim to exit")
        assert s.proc.returncode == 0, s.log()[-3000:]
        assert "at_end shutdown" in s.log()
        assert diff.stop(signal.SIGINT) == 0
