"""Bad parameters for each installed node: refused at start-up (exit 2, one line naming the parameter and what is
allowed, no traceback) whether given with `--ros-args -p` or a params file, and refused at run time through the
node's `set_parameters` service (wrong type, out of range, not finite, not changeable while running)."""

from __future__ import annotations

import math
import signal
from pathlib import Path

import pytest
import yaml
from nodeproc import NodeProcess

from conftest import wait_for
from mpc3_bringup.service_call import call_service

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "config" / "params"

pytestmark = pytest.mark.ros

# Per node: package, executable, node name, the base parameters it runs with in these tests.
NODES = {
    "differential": ("mpc3_differential", "differential_node", "mpc3_differential",
                     {"use_sim_time": False}),
    "sim": ("mpc3_sim", "sim_node", "mpc3_sim",
            {"use_sim_time": False, "network_config": "networks/straight.yaml"}),
    "monitor": ("mpc3_monitor", "monitor_node", "mpc3_monitor",
                {"use_sim_time": False, "record": False, "history_depth": 1000}),
}
SHIPPED = {"differential": PARAMS / "differential.yaml", "monitor": PARAMS / "monitor.yaml"}


def start(node: str, env, tmp_path: Path, params_file: Path | None = None, **parameters) -> NodeProcess:
    """The node with its shipped params file, or with `params_file` instead of it, and `-p` overrides."""
    package, exe, _, base = NODES[node]
    files = [params_file] if params_file is not None else [f for f in (SHIPPED.get(node),) if f is not None]
    return NodeProcess(package, exe, env, tmp_path, params_files=files, parameters={**base, **parameters})


def params_file(tmp_path: Path, node: str, values: dict) -> Path:
    """A copy of the node's shipped params file as a user would edit it: `values` replaced or added.
    (A second --params-file cannot be used: rcl silently ignores a later file that changes a value's type.)"""
    name = NODES[node][2]
    shipped = SHIPPED.get(node)
    data = yaml.safe_load(shipped.read_text()) if shipped else {name: {"ros__parameters": {}}}
    data[name]["ros__parameters"].update({**NODES[node][3], **values})
    path = tmp_path / f"{node}_bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# What each node logs once it started (so a node that wrongly accepts a value fails the test at once).
STARTED = {"differential": "ready", "sim": "mode, physics", "monitor": "monitoring;"}


def assert_refused_at_start(proc: NodeProcess, name: str, allowed: str, node: str) -> str:
    wait_for(lambda: proc.proc.poll() is not None or STARTED[node] in proc.log(), 60.0,
             what=f"{node} to exit or to start")
    code = proc.proc.poll()
    log = proc.log()
    errors = [line for line in log.splitlines() if "ERROR" in line]
    assert code == 2, log
    assert "Traceback" not in log, log
    assert len(errors) == 1, log
    line = errors[0]
    assert name in line and allowed in line, line
    return line


START_CASES = [
    # node, how, parameter, value, text that must appear as the allowed values
    ("differential", "-p", "k", "abc", "[1, 1000]"),
    ("differential", "-p", "state_publish_divider", 0, "[1, 100000]"),
    ("differential", "-p", "max_speed", ".nan", "[0.01, 1000] rad/s"),
    ("differential", "-p", "drivetrain", "tank", "one of ood3, rigid, mrinspect, predefined"),
    ("differential", "file", "drivetrain", "tank", "one of ood3, rigid, mrinspect, predefined"),
    ("differential", "file", "motor_torque_limit", -0.5, "[0.0001, 100] N m"),
    ("differential", "file", "servo_kp", "high", "[0, 10] N m s/rad"),
    ("sim", "-p", "physics_rate_hz", "abc", "[10, 10000] Hz"),
    ("sim", "-p", "orientation_deg", 360.0, "[0, 360) deg"),
    ("sim", "-p", "mode", "fast", "one of lockstep, realtime"),
    ("sim", "-p", "control_rate_hz", 7.0, "does not divide physics_rate_hz 240 Hz"),
    ("sim", "file", "torque_timeout", 0.0, "[0.001, 60] s"),
    ("sim", "file", "solver_iterations", 2.5, "[1, 1000]"),
    ("sim", "file", "mode", "turbo", "one of lockstep, realtime"),
    ("monitor", "-p", "storage", "zip", "one of mcap, sqlite3"),
    ("monitor", "-p", "discovery_period", 0.0, "[0.05, 60] s"),
    ("monitor", "-p", "metrics_rate_hz", "fast", "[0.1, 1000] Hz"),
    ("monitor", "file", "peer_timeout", -1.0, "[0.05, 3600] s"),
    ("monitor", "file", "slip_warn_threshold", ".inf", "[0, 2]"),
]


@pytest.mark.parametrize(("node", "how", "name", "value", "allowed"), START_CASES)
def test_bad_parameter_at_start_up_exits_2_with_one_line(node_env, tmp_path, node, how, name, value, allowed):
    if how == "-p":
        proc = start(node, node_env, tmp_path, **{name: value})
    else:
        value = {".nan": math.nan, ".inf": math.inf}.get(value, value) if isinstance(value, str) else value
        proc = start(node, node_env, tmp_path, params_file(tmp_path, node, {name: value}))
    with proc:
        assert_refused_at_start(proc, name, allowed, node)


class ParamClient:
    """Calls /<node>/set_parameters and /<node>/get_parameters from the test's own node."""

    def __init__(self, context, node_name: str):
        import rclpy
        from rcl_interfaces.srv import GetParameters, SetParameters
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node("param_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.set_client = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.get_client = self.node.create_client(GetParameters, f"/{node_name}/get_parameters")
        self.SetParameters, self.GetParameters = SetParameters, GetParameters

    def spin(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def wait_ready(self, proc: NodeProcess) -> None:
        wait_for(lambda: proc.proc.poll() is not None or (self.set_client.service_is_ready()
                                                          and self.get_client.service_is_ready()),
                 60.0, self.spin, "the parameter services")
        assert proc.proc.poll() is None, proc.log()

    def _call(self, client, request):
        return call_service(client, request, self.spin, timeout=15.0)   # setting a value twice does no harm

    def set(self, name: str, value):
        from rclpy.parameter import Parameter

        msg = Parameter(name, value=value).to_parameter_msg()
        return self._call(self.set_client, self.SetParameters.Request(parameters=[msg])).results[0]

    def get(self, name: str):
        from rclpy.parameter import parameter_value_to_python

        values = self._call(self.get_client, self.GetParameters.Request(names=[name])).values
        return parameter_value_to_python(values[0])

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


RUNTIME_CASES = {
    # node: [(parameter, bad value, words one of which the reason must contain)], then (parameter, good value)
    "differential": ([("max_speed", "fast", ("type", "not a number")), ("max_speed", 0.0, ("range",)),
                      ("max_speed", math.nan, ("range", "finite")), ("servo_ki", 1e9, ("range",)),
                      ("state_publish_divider", 0, ("range",)), ("drivetrain", "rigid", ("cannot change",)),
                      ("k", 40.0, ("cannot change",))],
                     ("max_speed", 15.0)),
    "sim": ([("torque_timeout", "soon", ("type", "not a number")), ("torque_timeout", 0.0, ("range", "not in")),
             ("real_time_factor", math.inf, ("range", "finite")), ("max_track_torque", -1.0, ("range", "not in")),
             ("mode", "realtime", ("cannot change",)), ("physics_rate_hz", 480.0, ("cannot change",)),
             ("use_sim_time", True, ("clock source",))],
            ("torque_timeout", 0.5)),
    "monitor": ([("peer_timeout", "later", ("type", "not a number")), ("peer_timeout", 0.0, ("range", "not in")),
                 ("slip_warn_threshold", math.nan, ("range", "finite")), ("stall_time", 1e9, ("range", "not in")),
                 ("storage", "sqlite3", ("cannot change",)), ("record", False, ("cannot change",))],
                ("peer_timeout", 3.0)),
}


@pytest.mark.parametrize("node", sorted(RUNTIME_CASES))
def test_parameters_set_at_run_time_are_validated_or_refused(node_env, tmp_path, rclpy_context, node):
    bad_cases, (good_name, good_value) = RUNTIME_CASES[node]
    client = ParamClient(rclpy_context, NODES[node][2])
    extra = {"bag_path": str(tmp_path / "bag"), "record": True} if node == "monitor" else {}
    try:
        with start(node, node_env, tmp_path, **extra) as proc:
            client.wait_ready(proc)
            for name, value, words in bad_cases:
                before = client.get(name)
                result = client.set(name, value)
                assert not result.successful, f"{node}: {name} = {value!r} was accepted"
                assert any(w in result.reason for w in words), f"{node}: {name} = {value!r}: {result.reason!r}"
                after = client.get(name)
                assert after == before, f"{node}: {name} changed to {after!r} although refused"
            result = client.set(good_name, good_value)
            assert result.successful, result.reason
            assert client.get(good_name) == good_value
            assert proc.proc.poll() is None
            assert proc.stop(signal.SIGTERM) == 0, proc.log()
            assert "Traceback" not in proc.log()
    finally:
        client.close()


INTEGER_FOR_DOUBLE = {"differential": ("max_speed", 15, 12), "monitor": ("peer_timeout", 3, 4)}


@pytest.mark.parametrize("node", sorted(INTEGER_FOR_DOUBLE))
def test_an_integer_given_for_a_double_is_that_double(node_env, tmp_path, rclpy_context, node):
    """`-p max_speed:=15` is what a user types: it arrives as an integer, and the node takes it as 15.0 (at start-up
    it also reports a double); a run-time integer is taken the same way."""
    name, at_start, at_run_time = INTEGER_FOR_DOUBLE[node]
    client = ParamClient(rclpy_context, NODES[node][2])
    try:
        with start(node, node_env, tmp_path, **{name: at_start}) as proc:
            client.wait_ready(proc)
            value = client.get(name)
            assert value == float(at_start) and isinstance(value, float), value
            result = client.set(name, at_run_time)
            assert result.successful, result.reason
            assert client.get(name) == at_run_time
            assert proc.proc.poll() is None
            assert proc.stop(signal.SIGTERM) == 0, proc.log()
    finally:
        client.close()
