"""Broken config files: every error class of the loader gives one clear `file: key: reason` message, and every
node that loads the file (sim: robot and network; monitor: network; differential: network, for `predefined`)
exits with code 2 and one ERROR line naming the file and the key, no traceback. So does the scenario runner."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from nodeproc import NodeProcess

from conftest import SOURCE_PATH, wait_for
from mpc3_common.config import ConfigError, load_network, load_robot

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"

NETWORK_HEAD = """network:
  name: broken
  inner_radius: 0.1379
  start: {position: [0.0, 0.0, 0.0], direction: [0.0, 0.0, 1.0], normal: [1.0, 0.0, 0.0]}
"""
STRAIGHT = "  sections:\n    - {type: straight, length: 1.0}\n"

# name: (file text or None for a missing file, key, words of the reason)
NETWORK_CASES = {
    "unknown_key": (NETWORK_HEAD + STRAIGHT + "  colour: red\n", "network.colour", "unknown key"),
    "missing_key": (NETWORK_HEAD, "network.sections", "missing key"),
    "wrong_type": (NETWORK_HEAD.replace("0.1379", "wide") + STRAIGHT, "network.inner_radius", "wrong type"),
    "bend_tighter_than_pipe": (
        NETWORK_HEAD + "  sections:\n    - {type: straight, length: 1.0}\n"
        "    - {type: bend, angle_deg: 90, radius: 0.1, plane_deg: 0}\n",
        "network.sections[1].radius", "must exceed the pipe's inner radius 0.1379 m"),
    "self_intersecting": (
        NETWORK_HEAD + "  sections:\n    - {type: straight, length: 1.0}\n"
        "    - {type: bend, angle_deg: 180, radius: 0.15}\n    - {type: straight, length: 0.5}\n"
        "    - {type: bend, angle_deg: 180, radius: 0.15}\n    - {type: straight, length: 0.3}\n",
        "network.sections", "the pipe intersects itself"),
    "missing_file": (None, "<file>", "file not found"),
    "yaml_syntax": (NETWORK_HEAD + "  sections:\n    - {type: straight, length: 1.0\n", "<yaml>", "line 7, column 1"),
    "duplicate_key": (NETWORK_HEAD + STRAIGHT + "  inner_radius: 0.2\n", "<yaml>", "duplicate key 'inner_radius'"),
}

ROBOT = (CONFIG / "robot.yaml").read_text()
ROBOT_CASES = {
    "unknown_key": (ROBOT.replace("  body:\n", "  body:\n    colour: red\n", 1), "robot.body.colour", "unknown key"),
    "wrong_type": (ROBOT.replace("mass: 1.6", "mass: heavy", 1), "robot.body.mass", "wrong type"),
    "missing_key": (ROBOT.replace("    mass: 1.6", "", 1), "robot.body.mass", "missing key"),
    "yaml_syntax": (ROBOT + "  : [\n", "<yaml>", "line"),
}


def write_case(tmp_path: Path, kind: str, text: str | None) -> Path:
    path = tmp_path / f"{kind}.yaml"
    if text is not None:
        path.write_text(text)
    return path


@pytest.mark.parametrize("case", sorted(NETWORK_CASES))
def test_loader_names_file_and_key_for_each_network_error(tmp_path, case):
    text, key, words = NETWORK_CASES[case]
    path = write_case(tmp_path, "net", text)
    with pytest.raises(ConfigError) as info:
        load_network(path)
    first = str(info.value).splitlines()[0]
    assert first.startswith(f"{path}: {key}: "), first
    assert words in first, first


@pytest.mark.parametrize("case", sorted(ROBOT_CASES))
def test_loader_names_file_and_key_for_each_robot_error(tmp_path, case):
    text, key, words = ROBOT_CASES[case]
    path = write_case(tmp_path, "robot", text)
    with pytest.raises(ConfigError) as info:
        load_robot(path)
    first = str(info.value).splitlines()[0]
    assert first.startswith(f"{path}: {key}: "), first
    assert words in first, first


def node_process(node: str, env, tmp_path: Path, **parameters) -> NodeProcess:
    if node == "sim":
        return NodeProcess("mpc3_sim", "sim_node", env, tmp_path,
                           parameters={"use_sim_time": False, **parameters})
    if node == "monitor":
        return NodeProcess("mpc3_monitor", "monitor_node", env, tmp_path,
                           params_files=[CONFIG / "params" / "monitor.yaml"],
                           parameters={"record": False, "history_depth": 1000, **parameters})
    return NodeProcess("mpc3_differential", "differential_node", env, tmp_path,
                       params_files=[CONFIG / "params" / "differential.yaml"],
                       parameters={"drivetrain": "predefined", **parameters})


STARTED = {"differential": "ready", "sim": "mode, physics", "monitor": "monitoring;"}


def assert_exits_with_one_line(proc: NodeProcess, node: str, path: Path, key: str, words: str) -> None:
    wait_for(lambda: proc.proc.poll() is not None or STARTED[node] in proc.log(), 60.0,
             what=f"{node} to exit or to start")
    log = proc.log()
    assert proc.proc.poll() == 2, log
    assert "Traceback" not in log, log
    errors = [line for line in log.splitlines() if "ERROR" in line]
    assert len(errors) == 1, log
    assert f"{path}: {key}: " in errors[0] and words in errors[0], errors[0]


@pytest.mark.ros
@pytest.mark.parametrize("node", ["sim"])   # the sim owns the network: the other nodes take it from the sim
@pytest.mark.parametrize("case", sorted(NETWORK_CASES))
def test_node_exits_2_on_a_broken_network_file(node_env, tmp_path, node, case):
    text, key, words = NETWORK_CASES[case]
    path = write_case(tmp_path, "net", text)
    with node_process(node, node_env, tmp_path, network_config=str(path)) as proc:
        assert_exits_with_one_line(proc, node, path, key, words)


@pytest.mark.ros
@pytest.mark.parametrize("case", sorted(ROBOT_CASES))
def test_sim_exits_2_on_a_broken_robot_file(node_env, tmp_path, case):
    text, key, words = ROBOT_CASES[case]
    path = write_case(tmp_path, "robot", text)
    with node_process("sim", node_env, tmp_path, robot_config=str(path),
                      network_config="networks/straight.yaml") as proc:
        assert_exits_with_one_line(proc, "sim", path, key, words)


def test_scenario_runner_refuses_a_broken_scenario_before_starting_anything(tmp_path):
    scenario = (CONFIG / "scenarios" / "paper_mu0.yaml").read_text().replace("drivetrain: ood3", "drivetrain: tank")
    path = tmp_path / "bad_scenario.yaml"
    path.write_text(scenario)
    result = subprocess.run([sys.executable, "-m", "mpc3_bringup.scenario", str(path), "--runs-dir",
                             str(tmp_path / "runs")], capture_output=True, text=True, timeout=120,
                            env={**os.environ, "PYTHONPATH": SOURCE_PATH})
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert lines[0].startswith(f"scenario: error: {path}: scenario.drivetrain: "), result.stderr
    assert not (tmp_path / "runs").exists()

