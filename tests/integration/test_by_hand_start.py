"""Started by hand the way a user does, in the order least kind to the suite: the monitor first, the motor command
published at 10 Hz (`ros2 topic pub --rate 10`) before anything answers it, then the differential, then the sim,
all bare (no params files), the sim's orientation typed as an integer (`-p orientation_deg:=37`), in a network of
the user's own with a bend out of the first one's plane. The robot crosses it, and `analyze` reads the bag at the
sim's orientation, with every track within the targets."""

from __future__ import annotations

import csv
import signal
import time
from pathlib import Path

import pytest
import yaml
from nodeproc import NodeProcess

from conftest import wait_for
from mpc3_common import interfaces as api
from mpc3_monitor import analyze

pytestmark = pytest.mark.ros

W_IN = 12.566370614359172      # rad/s at the input shaft: 120 rpm, 50.27 mm/s at the tracks
MU_DEG = 37                    # an integer, as a user types it
BOOT = 120.0                   # s wall: three nodes starting on a loaded 2-core machine, and the run
STRAIGHT_TOL, BEND_TOL = 1.0, 1.5   # % from v; % from the band between Kim's and the rigid-row law


def write_network(path: Path) -> Path:
    """Up a vertical straight, a 45 deg bend turning 40 deg off the start's normal, a straight on."""
    path.write_text(yaml.safe_dump({"network": {
        "name": "users_climb", "inner_radius": 0.1379,
        "start": {"position": [0.0, 0.0, 0.0], "direction": [0.0, 0.0, 1.0], "normal": [1.0, 0.0, 0.0]},
        "sections": [{"type": "straight", "length": 0.3},
                     {"type": "bend", "angle_deg": 45.0, "radius": 0.6, "plane_deg": 40.0},
                     {"type": "straight", "length": 0.3}]}}))
    return path


class CommandPublisher:
    """`ros2 topic pub --rate 10 mpc3/motor/command std_msgs/msg/Float64 "{data: W_IN}"`, and the latched
    /mpc3/finished."""

    def __init__(self, context):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Bool, Float64

        self.node = rclpy.create_node("by_hand_publisher", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.msg = Float64(data=W_IN)
        self.pub = self.node.create_publisher(Float64, "/" + api.MOTOR_COMMAND, api.COMMAND_QOS.profile())
        self.finished: list[bool] = []
        self.node.create_subscription(Bool, "/" + api.FINISHED, lambda m: self.finished.append(m.data),
                                      api.LATCHED_QOS.profile())
        self.next_command = 0.0

    def spin(self, timeout: float = 0.05) -> None:
        now = time.monotonic()
        if now >= self.next_command:
            self.pub.publish(self.msg)
            self.next_command = now + 0.1
        self.executor.spin_once(timeout_sec=min(timeout, max(0.0, self.next_command - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def publisher(rclpy_context):
    p = CommandPublisher(rclpy_context)
    yield p
    p.close()


def test_bare_nodes_started_monitor_first_sim_last_cross_a_users_network(node_env, tmp_path, publisher):
    network = write_network(tmp_path / "users_climb.yaml")
    bag = tmp_path / "bag"
    monitor = NodeProcess("mpc3_monitor", "monitor_node", node_env, tmp_path,
                          parameters={"use_sim_time": True, "bag_path": str(bag)})
    differential = NodeProcess("mpc3_differential", "differential_node", node_env, tmp_path)
    sim = NodeProcess("mpc3_sim", "sim_node", node_env, tmp_path,
                      parameters={"orientation_deg": MU_DEG, "network_config": str(network)})
    with monitor:
        wait_for(lambda: "monitoring;" in monitor.log() or monitor.proc.poll() is not None, BOOT, publisher.spin,
                 "the monitor to start")
        with differential:
            wait_for(lambda: "ready" in differential.log() or differential.proc.poll() is not None, BOOT,
                     publisher.spin, "the differential to start")
            with sim:
                def crossed() -> bool:
                    for proc in (monitor, differential, sim):
                        assert proc.proc.poll() is None, f"{proc.argv[0]} exited:\n{proc.log()[-3000:]}"
                    return True in publisher.finished
                wait_for(crossed, BOOT, publisher.spin, "the robot to leave the far end (/mpc3/finished true)")
                assert sim.stop(signal.SIGINT) == 0, sim.log()
            assert differential.stop(signal.SIGINT) == 0, differential.log()
        assert monitor.stop(signal.SIGINT) == 0, monitor.log()
    for proc in (monitor, differential, sim):
        assert "Traceback" not in proc.log() and "[ERROR]" not in proc.log(), proc.log()

    out = tmp_path / "analysis"
    assert analyze.main([str(bag), "--no-figures", "--quiet", "--out", str(out)]) == 0
    with (out / "sections.csv").open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["section"][0].isdigit()]   # per section, not the grouped rows
    assert {float(r["mu_deg"]) for r in rows} == {float(MU_DEG)}     # the sim's orientation, set on the sim only
    assert {r["kind"] for r in rows} == {"straight", "bend"} and len(rows) == 9
    # the first straight has no steady window when the monitor was found by the sim too late to be waited for
    # (its recording then starts at its next look for topics, up to discovery_period later)
    judged = [r for r in rows if r["band_error_pct"] != ""]
    assert {r["section"] for r in judged} >= {"1 bend", "2 straight"}
    misses = {(r["section"], r["track"]): float(r["band_error_pct"]) for r in judged
              if abs(float(r["band_error_pct"])) > (STRAIGHT_TOL if r["kind"] == "straight" else BEND_TOL)}
    assert misses == {}

