"""A node started with `ros2 run` and no params file is the node of its shipped params file: every parameter the
running node reports has the same value both ways (use_sim_time aside, which the files set for the clock)."""

from __future__ import annotations

import pytest
from nodeproc import NodeProcess

from conftest import REPO, wait_for
from mpc3_bringup import api_docs
from mpc3_bringup.service_call import call_service


def _parameters(context, node_name: str, proc: NodeProcess) -> dict[str, object]:
    """Every parameter of the running node `node_name`, as Python values, over its parameter services."""
    import rclpy
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    from mpc3_common.executors import make_executor

    probe = rclpy.create_node("bare_defaults_probe", context=context)
    executor = make_executor("single_threaded", context)
    executor.add_node(probe)
    spin = lambda t: executor.spin_once(timeout_sec=t)  # noqa: E731
    try:
        lister = probe.create_client(ListParameters, f"/{node_name}/list_parameters")
        getter = probe.create_client(GetParameters, f"/{node_name}/get_parameters")
        wait_for(lambda: (lister.service_is_ready() and getter.service_is_ready()) or proc.proc.poll() is not None,
                 90, spin=spin, what=f"{node_name}'s parameter services")
        assert proc.proc.poll() is None, f"{node_name} exited:\n{proc.log()}"
        names = list(call_service(lister, ListParameters.Request(), spin, 30.0).result.names)
        values = call_service(getter, GetParameters.Request(names=names), spin, 30.0).values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values, strict=True)}
    finally:
        executor.shutdown()
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize("doc", api_docs.NODES, ids=lambda d: d.node)
def test_a_node_started_bare_has_the_values_of_its_params_file(doc, node_env, rclpy_context, tmp_path):
    params_file = REPO / "config" / "params" / api_docs.params_file_name(doc)
    seen = {}
    for label, files in (("bare", []), ("params file", [params_file])):
        with NodeProcess(doc.package, doc.executable, node_env, tmp_path, cwd=tmp_path, params_files=files) as node:
            seen[label] = _parameters(rclpy_context, doc.node, node)
            assert node.stop() == 0, node.log()
    bare, filed = seen["bare"], seen["params file"]
    assert set(bare) == set(filed)
    assert set(bare) >= {s.name for s in doc.specs}
    differ = {k: (bare[k], filed[k]) for k in bare if bare[k] != filed[k] and k != "use_sim_time"}
    assert differ == {}
    assert filed["use_sim_time"] is bool(doc.use_sim_time) and bare["use_sim_time"] is False
