"""Two runs side by side on different ROS_DOMAIN_IDs do not see each other: each differential answers only the
joint states of its own domain, and neither domain's graph lists the other's node or its messages."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import next_domain_id, publish_until, wait_for

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params" / "differential.yaml"
TRACKS = ("track_a", "track_b", "track_c")

pytestmark = pytest.mark.ros


class DomainProbe:
    """A test node on one domain: publishes joint states, records torque replies and diagnostics."""

    def __init__(self, domain: int):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        qos = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.node = rclpy.create_node("domain_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.JointState = JointState
        self.js_pub = self.node.create_publisher(JointState, "/joint_states", qos)
        self.replies: list[int] = []
        self.drivetrains: set[str] = set()
        self.steps: list[int] = []
        self.node.create_subscription(JointState, "/mpc3/track_torque_command",
                                      lambda m: self.replies.append(m.header.stamp.nanosec), qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "drivetrain" in values:
                self.drivetrains.add(values["drivetrain"])
                self.steps.append(int(values["steps"]))

    def spin(self, timeout: float = 0.02) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def joint_state(self, nanosec: int) -> None:
        msg = self.JointState(name=list(TRACKS), position=[0.0] * 3, velocity=[0.1] * 3, effort=[0.0] * 3)
        msg.header.stamp.nanosec = nanosec
        self.js_pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def test_parallel_runs_on_different_domains_do_not_see_each_other(node_env, ros_domain, tmp_path):
    other = next_domain_id()
    while other == ros_domain:
        other = next_domain_id()
    env_a = node_env
    env_b = {**node_env, "ROS_DOMAIN_ID": str(other)}
    a, b = DomainProbe(ros_domain), DomainProbe(other)

    def spin_both(_):
        a.spin()
        b.spin()

    try:
        with NodeProcess("mpc3_differential", "differential_node", env_a, tmp_path, params_files=[PARAMS],
                         parameters={"drivetrain": "ood3"}) as diff_a, \
             NodeProcess("mpc3_differential", "differential_node", env_b, tmp_path, params_files=[PARAMS],
                         parameters={"drivetrain": "rigid"}) as diff_b:
            wait_for(lambda: a.js_pub.get_subscription_count() >= 1 and b.js_pub.get_subscription_count() >= 1,
                     60.0, spin_both, "each differential on its own domain")
            # Each domain's graph holds exactly one differential: its own.
            assert a.js_pub.get_subscription_count() == 1 and b.js_pub.get_subscription_count() == 1
            # (node names are discovered separately from endpoints, possibly a little later)
            wait_for(lambda: "mpc3_differential" in a.node.get_node_names(), 30.0, spin_both, "the node name on A")
            assert [n for n in a.node.get_node_names() if n == "mpc3_differential"] == ["mpc3_differential"]
            # Domain A is stepped 50 times, B never: only A gets answers, and only its own stamps.
            sent: list[int] = []
            for k in range(1, 51):
                publish_until(lambda k=k: (a.joint_state(k * 1000), sent.append(k * 1000)),
                              lambda k=k: k * 1000 in a.replies, 10.0, spin_both, f"reply {k} on domain A")
            wait_for(lambda: "ood3" in a.drivetrains and "rigid" in b.drivetrains and b.steps and a.steps
                     and a.steps[-1] >= 50, 15.0, spin_both, "diagnostics of both")
            for _ in range(20):
                spin_both(None)
            # each stamp answered, in order, never more often than it was sent (publish_until may resend one)
            assert sorted(set(a.replies)) == [k * 1000 for k in range(1, 51)] and a.replies == sorted(a.replies)
            assert all(a.replies.count(stamp) <= sent.count(stamp) for stamp in set(a.replies))
            assert b.replies == []
            assert a.drivetrains == {"ood3"} and b.drivetrains == {"rigid"}
            assert set(b.steps) == {0}
            assert diff_a.stop(signal.SIGTERM) == 0 and diff_b.stop(signal.SIGTERM) == 0
    finally:
        a.close()
        b.close()
