"""The colcon workspace: exactly three ament_python packages, and executables that run the way `ros2 run` runs them."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package
from nodeproc import NodeProcess

from conftest import REPO, wait_for

PACKAGES = ("mpc3_bringup", "mpc3_common", "mpc3_differential", "mpc3_monitor", "mpc3_sim")
NODES = [("mpc3_sim", "sim_node", "mpc3_sim"), ("mpc3_differential", "differential_node", "mpc3_differential"),
         ("mpc3_monitor", "monitor_node", "mpc3_monitor")]


def _colcon() -> str:
    return str(Path(sys.executable).parent / "colcon")


def test_colcon_finds_exactly_the_three_packages():
    out = subprocess.run([_colcon(), "list"], cwd=REPO / "ros2_ws", capture_output=True, text=True, check=True)
    rows = sorted(tuple(line.split("\t")) for line in out.stdout.splitlines() if line.strip())
    assert [(name, kind) for name, _, kind in rows] == [(p, "(ros.ament_python)") for p in PACKAGES]


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_is_valid_format_3(package):
    pkg = parse_package(str(REPO / "src" / package / "package.xml"))
    pkg.validate()
    assert pkg.package_format == 3
    assert pkg.name == package
    assert (REPO / "src" / package / "resource" / package).is_file()
    cfg = (REPO / "src" / package / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{package}" in cfg


def test_build_installs_executables_where_ros2_run_looks(workspace):
    for package, exe in [("mpc3_sim", "sim_node"), ("mpc3_differential", "differential_node"),
                         ("mpc3_monitor", "monitor_node"), ("mpc3_monitor", "analyze"), ("mpc3_monitor", "repair"),
                         ("mpc3_bringup", "scenario"), ("mpc3_bringup", "sweep")]:
        assert (workspace / package / "lib" / package / exe).is_file(), f"{package} {exe} not installed"
    assert (workspace / "mpc3_common" / "share" / "mpc3_common" / "config" / "robot.yaml").is_file()
    assert (workspace / "mpc3_common" / "share" / "mpc3_common" / "config" / "networks" / "paper.yaml").is_file()
    assert (workspace / "mpc3_bringup" / "share" / "mpc3_bringup" / "launch" / "paper.launch.py").is_file()


@pytest.mark.ros
@pytest.mark.parametrize(("package", "exe", "node_name"), NODES)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_node_comes_up_and_exits_cleanly(package, exe, node_name, sig, node_env, rclpy_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    probe = rclpy.create_node("workspace_probe", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    params = {"bag_path": str(tmp_path / "bag")} if package == "mpc3_monitor" else {}
    try:
        with NodeProcess(package, exe, node_env, tmp_path, parameters=params) as node:
            wait_for(lambda: node_name in probe.get_node_names() or node.proc.poll() is not None, 60,
                     spin=lambda t: executor.spin_once(timeout_sec=t), what=f"{node_name} in the ROS graph")
            assert node.proc.poll() is None, f"{exe} exited early:\n{node.log()}"
            code = node.stop(sig)
            log = node.log()
            assert code == 0, f"{exe} exit code {code} on {sig.name}:\n{log}"
            assert "Traceback" not in log, log
    finally:
        executor.shutdown()
        probe.destroy_node()


@pytest.mark.parametrize("exe", ["analyze", "repair"])
def test_cli_tools_run_from_the_install_space(exe, node_env):
    from mpc3_bringup.ros2run import ros2_run_command

    result = subprocess.run(ros2_run_command("mpc3_monitor", exe, extra_args=["--help"], env=node_env),
                            env=node_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage" in result.stdout.lower()
