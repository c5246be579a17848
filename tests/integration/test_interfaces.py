"""The one contract: interface names, the clock remap under a namespace, run facts, generated params and docs."""

from __future__ import annotations

import importlib.util
import json

import pytest
import yaml

from conftest import REPO
from mpc3_bringup import api_docs
from mpc3_common import interfaces as api
from mpc3_common.config import config_dir
from mpc3_common.run_info import DifferentialRunInfo, RunInfoError, SimRunInfo


def test_topic_names_are_relative_and_resolve_to_the_documented_names():
    assert api.resolve(api.MOTOR_COMMAND) == "/mpc3/motor/command"
    assert api.resolve(api.MOTOR_COMMAND, "/robot1") == "/robot1/mpc3/motor/command"
    assert api.resolve(api.JOINT_STATES, "/robot1/") == "/robot1/joint_states"
    assert api.resolve(api.CLOCK, "/robot1") == "/clock"
    assert api.node_service(api.PAUSE_SERVICE, api.SIM_NODE) == "/mpc3_sim/pause"
    assert api.node_service(api.PAUSE_SERVICE, api.SIM_NODE, "/r2") == "/r2/mpc3_sim/pause"
    relative = [t.name for t in api.TOPICS if t.name != api.CLOCK]
    assert all(not name.startswith("/") for name in relative)


@pytest.mark.parametrize(("args", "namespace"), [
    (["prog"], None),
    (["prog", "--ros-args", "-r", "__ns:=/robot1"], "/robot1"),
    (["prog", "--ros-args", "--remap", "mpc3_sim:__ns:=/r2", "-p", "x:=1"], "/r2"),
    (["prog", "-r", "__ns:=/not_ros_args"], None),
    (["prog", "--ros-args", "-r", "__ns:=/a", "--", "-r", "__ns:=/b"], "/a"),
])
def test_namespace_in_args(args, namespace):
    assert api.namespace_in_args(args) == namespace


def test_a_namespaced_node_takes_its_clock_from_its_namespace():
    args = ["prog", "--ros-args", "-r", "__ns:=/robot1"]
    assert api.with_clock_remap(args) == [*args, "--ros-args", "-r", "/clock:=/robot1/clock"]
    assert api.with_clock_remap(["prog"]) == ["prog"]
    own = [*args, "-r", "/clock:=/elsewhere"]
    assert api.with_clock_remap(own) == own          # the user's own remap wins


def test_progress_layout_reads_by_name():
    values = api.PROGRESS_LAYOUT.read([1.5, 2.0, 0.3, 0.001, 12.0])
    assert values == {"s": 1.5, "section_index": 2.0, "mu": 0.3, "offset": 0.001, "stamp": 12.0}
    short = api.PROGRESS_LAYOUT.read([1.5])
    assert short["s"] == 1.5 and short["stamp"] != short["stamp"]   # NaN


def test_qos_profiles_are_what_they_say():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    latched = api.LATCHED_QOS.profile()
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    command = api.COMMAND_QOS.profile()   # what `ros2 topic pub` offers
    assert (command.reliability, command.durability, command.history, command.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, 10)


def test_sim_run_info_round_trips_and_carries_the_network():
    info = SimRunInfo.from_files("networks/paper.yaml", "robot.yaml", 60.0)
    back = SimRunInfo.from_json(info.to_json())
    assert back == info and back.orientation_deg == 60.0
    from mpc3_common.config import load_network
    from mpc3_common.geometry import PipeNetwork

    expected = PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper.yaml"))
    assert back.pipe_network().length == pytest.approx(expected.length, abs=1e-12)


@pytest.mark.parametrize("text", ["", "[]", "{}", json.dumps({"network_config": "x", "robot_config": "y",
                                                                "orientation_deg": "nan", "network": {}})])
def test_broken_run_info_is_refused_with_the_topic_named(text):
    with pytest.raises(RunInfoError, match="mpc3/sim/run_info"):
        SimRunInfo.from_json(text)


def test_differential_run_info_names_a_known_drivetrain():
    assert DifferentialRunInfo.from_json(DifferentialRunInfo("rigid").to_json()).drivetrain == "rigid"
    with pytest.raises(RunInfoError, match="tank"):
        DifferentialRunInfo.from_json('{"drivetrain": "tank"}')



def test_differential_run_info_carries_the_gear_ratios():
    info = DifferentialRunInfo.from_json(DifferentialRunInfo("ood3", 40.0, 2.0).to_json())
    assert (info.drivetrain, info.k, info.j) == ("ood3", 40.0, 2.0)
    assert DifferentialRunInfo.from_json('{"drivetrain": "ood3"}').k is None     # a bag recorded without them
    for bad in ('"k": 0', '"k": -2.0', '"j": "two"', '"j": true'):
        with pytest.raises(RunInfoError, match="is not a positive number"):
            DifferentialRunInfo.from_json('{"drivetrain": "ood3", ' + bad + '}')


def test_params_files_and_ros_api_are_generated_from_the_specs():
    """config/params/*.yaml and docs/ros_api.md are exactly what the specs generate (`make docs`)."""
    for path, text in api_docs.generated_files(REPO).items():
        assert path.read_text(encoding="utf-8") == text, f"{path} is out of date: run `make docs`"


@pytest.mark.parametrize("doc", api_docs.NODES, ids=lambda d: d.node)
def test_params_file_values_are_the_spec_defaults(doc):
    data = yaml.safe_load((REPO / "config" / "params" / api_docs.params_file_name(doc)).read_text())
    values = data[doc.node]["ros__parameters"]
    assert values.pop("use_sim_time", None) == doc.use_sim_time
    assert values == {s.name: s.default for s in doc.specs}
    for spec in doc.specs:
        assert type(values[spec.name]) is type(spec.default), spec.name   # 30.0 stays a double in YAML


def _launch_module(path):
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LAUNCH_FILES = sorted((REPO / "src" / "mpc3_bringup" / "launch").glob("*.launch.py"))


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_files_name_only_existing_executables_params_and_parameters(path, workspace):
    """`ros2 launch` is not installable here: check what each launch file starts against the built workspace."""
    module = _launch_module(path)
    arguments = {name for name, _, _ in module.ARGUMENTS}
    by_node = {d.package: d for d in api_docs.NODES}
    assert {p for p, _, _, _ in module.NODES} == set(by_node)
    for package, executable, params_file, overrides in module.NODES:
        assert (workspace / package / "lib" / package / executable).is_file(), f"{package} {executable}"
        assert (workspace / "mpc3_common" / "share" / "mpc3_common" / "config" / "params" / params_file).is_file()
        names = {s.name for s in by_node[package].specs}
        for param, argument, kind in overrides:
            assert param in names and argument in arguments
            assert kind is type(next(s.default for s in by_node[package].specs if s.name == param))
