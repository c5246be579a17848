"""Two complete suites side by side in one ROS domain under two namespaces: each steps on its own clock, and
each monitor records only its own suite's topics."""

from __future__ import annotations

import contextlib

import pytest
from nodeproc import NodeProcess

from conftest import REPO, wait_for
from mpc3_common import interfaces as api

SUITES = ("/robot1", "/robot2")
NODES = (("mpc3_monitor", "monitor_node", "monitor"), ("mpc3_differential", "differential_node", "differential"),
         ("mpc3_sim", "sim_node", "sim"))


@pytest.mark.ros
def test_two_suites_in_one_domain_under_two_namespaces(node_env, rclpy_context, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from mpc3_common.executors import make_executor

    probe = rclpy.create_node("namespaces_probe", context=rclpy_context)
    executor = make_executor("single_threaded", rclpy_context)
    executor.add_node(probe)
    counts: dict[str, int] = {}

    def on_diagnostics(ns: str, msg) -> None:
        for status in msg.status:
            if status.name == api.RECORDER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                counts[ns] = int(values.get(api.recorder_count_key(api.resolve(api.JOINT_STATES, ns)), "0"))

    for ns in SUITES:
        probe.create_subscription(DiagnosticArray, api.resolve(api.DIAGNOSTICS, ns),
                                  lambda msg, ns=ns: on_diagnostics(ns, msg), api.DIAGNOSTICS_QOS.profile())
    bags = {ns: tmp_path / f"bag{ns.replace('/', '_')}" for ns in SUITES}
    with contextlib.ExitStack() as stack:
        procs = []
        for ns in SUITES:
            for package, exe, params in NODES:
                extra = {"bag_path": str(bags[ns])} if exe == "monitor_node" else {}
                # as `ros2 run PKG EXE --ros-args -r __ns:=/robotN --params-file ...` would
                procs.append(stack.enter_context(NodeProcess(
                    package, exe, node_env, tmp_path, cwd=tmp_path, parameters=extra,
                    extra_args=["--ros-args", "-r", f"__ns:={ns}"],
                    params_files=[REPO / "config" / "params" / f"{params}.yaml"])))
        try:
            wait_for(lambda: all(counts.get(ns, 0) >= 60 for ns in SUITES) or any(p.proc.poll() is not None
                                                                                 for p in procs),
                     180, spin=lambda t: executor.spin_once(timeout_sec=t),
                     what="both suites stepping and recording their own joint states")
            assert all(p.proc.poll() is None for p in procs), "\n".join(p.log() for p in procs)
        finally:
            # the sims first: a monitor stopped while its sim still steps drains for its whole drain_timeout
            for p in reversed(procs):
                p.stop()
            executor.shutdown()
            probe.destroy_node()
    from rosbags.rosbag2 import Reader

    for ns, bag in bags.items():
        with Reader(bag) as reader:
            topics = set(reader.topics)
        assert api.resolve(api.JOINT_STATES, ns) in topics and api.resolve(api.CLOCK.lstrip("/"), ns) in topics
        assert all(t.startswith(ns + "/") for t in topics), sorted(topics)
