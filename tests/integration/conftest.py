"""Fixtures of the integration tests: per-test ROS 2 isolation, a colcon-built workspace, bounded waits. (The
source tree is importable through pytest's `pythonpath` setting in pyproject.toml.)"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from mpc3_bringup.discovery_profile import PROFILES_VAR, quick_discovery_profile
from mpc3_bringup.ros2run import workspace_env
from mpc3_bringup.scenario import command_taken, resending

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("mpc3_common", "mpc3_sim", "mpc3_differential", "mpc3_monitor", "mpc3_bringup")
# the source tree as PYTHONPATH, for the tests that start a Python process of their own
SOURCE_PATH = os.pathsep.join(str(REPO / "src" / p) for p in PACKAGES)

# This process's own participants (the tests' observer nodes, an in-process scenario runner) announce themselves
# every 0.5 s, as the runner's do; set before any rclpy context, since Fast DDS reads the profile once. The node
# processes get Fast DDS's defaults (node_env), as under `ros2 run`.
OUR_PROFILE = str(quick_discovery_profile())
os.environ.setdefault(PROFILES_VAR, OUR_PROFILE)

# This pytest run's block of the tests' ROS_DOMAIN_ID range, locked until the session ends, so two sessions (make test
# beside make test-slow) never share a domain; the tests take its ids in turn.
SESSION_DOMAINS = 8
_session_claim = None
_domain_counter = itertools.count()


def next_domain_id() -> int:
    """The next ROS_DOMAIN_ID of this pytest run's locked block (mpc3_common.domains)."""
    global _session_claim
    if _session_claim is None:
        from mpc3_common.domains import claim_domains

        _session_claim = claim_domains("tests", SESSION_DOMAINS)
    return _session_claim.ids[next(_domain_counter) % len(_session_claim.ids)]


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    """Isolate this test's DDS traffic: a fresh domain id, discovery limited to this machine."""
    domain = next_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    return domain


@pytest.fixture
def rclpy_context(ros_domain):
    """An rclpy Context on this test's domain, shut down after the test."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    if context.ok():
        rclpy.shutdown(context=context)


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Path:
    """colcon-build the three packages into a temporary folder once per session; returns its install dir."""
    root = tmp_path_factory.mktemp("ws")
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    assert colcon, "colcon not found: run `make test` (it installs the pinned tools)"
    result = subprocess.run(
        [colcon, "build", "--base-paths", str(REPO / "src"), "--build-base", str(root / "build"),
         "--install-base", str(root / "install"), "--event-handlers", "console_direct-"],
        cwd=root, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    return root / "install"


@pytest.fixture
def node_env(workspace, ros_domain) -> dict[str, str]:
    """Environment for node processes: the built workspace sourced, this test's domain, unbuffered output."""
    return node_environment(workspace, ros_domain)


def node_environment(workspace: Path, domain: int) -> dict[str, str]:
    """node_env's environment for a given domain (for fixtures wider than one test)."""
    env = workspace_env(workspace)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("ROS_LOCALHOST_ONLY", None)
    if env.get(PROFILES_VAR) == OUR_PROFILE:
        del env[PROFILES_VAR]
    return env


def wait_for(condition: Callable[[], bool], timeout: float, spin: Callable[[float], None] | None = None,
             what: str | Callable[[], str] = "condition") -> None:
    """Poll `condition` until true, calling `spin(step)` (an executor's spin_once) between polls; fail at timeout.
    `what` names the condition in the failure; a callable is asked then, so it can report the state at timeout."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what() if callable(what) else what}")
        if spin is not None:
            spin(0.05)
        else:
            time.sleep(0.02)


def publish_until(publish: Callable[[], None], condition: Callable[[], bool], timeout: float,
                  spin: Callable[[float], None], what: str, resend: float = 2.0) -> None:
    """Publish, then wait for `condition`, publishing the same message again every `resend` s until it holds.

    DDS discovery is per side: a writer can count a matched reader (and a reader a matched writer) while the
    other side has not matched yet, and a volatile sample sent into that gap is dropped. Waiting on the match
    counts closes the gap on one side only, so a request that must be answered is repeated until it is; the
    node under test answers a repeated stamp again with dt = 0, for which it integrates nothing.
    """
    wait_for(resending(publish, condition, resend, clock=time.monotonic), timeout, spin, what)


DIFFERENTIAL_DIAGNOSTICS = "mpc3_differential: drivetrain"


def differential_got_a_command(diagnostics: list) -> bool:
    """Whether any of these /diagnostics arrays shows that mpc3_differential received a motor command: taken
    (the runner's own test, scenario.command_taken), or clamped or refused, which leave the age at "never"."""
    for array in diagnostics:
        for status in array.status:
            if status.name != DIFFERENTIAL_DIAGNOSTICS:
                continue
            values = {kv.key: kv.value for kv in status.values}
            if (command_taken(values) or values.get("commands refused", "0") != "0"
                    or values.get("commands clamped", "0") != "0"):
                return True
    return False


def send_command(send: Callable[[], None], diagnostics: list, spin: Callable[[float], None]) -> None:
    """A harness's motor command: `send()` once, or, until the node has reported a command (`diagnostics`, the
    /diagnostics arrays received so far), again every 2 s until it does. The command writer's match is one-sided
    as well (see publish_until), and a first command lost in that gap would leave a test waiting on a motor that
    never got it; later commands on the same writer are sent once."""
    if differential_got_a_command(diagnostics):
        send()
    else:
        publish_until(send, lambda: differential_got_a_command(diagnostics), 10.0, spin,
                      "the first motor command to reach the node")


def set_node_parameter(node, spin: Callable[[float], None], target: str, name: str, value):
    """Set one parameter of the node `target` (its fully qualified name) over its SetParameters service and return
    the rcl_interfaces SetParametersResult. The request is sent again until answered (service_call.call_service):
    a reply lost to the one-sided match of a fresh service client would otherwise hang the test."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from mpc3_bringup.service_call import call_service

    client = node.create_client(SetParameters, f"{target}/set_parameters")
    try:
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return call_service(client, request, spin, timeout=20.0).results[0]
    finally:
        node.destroy_client(client)


def write_level_pipe(path: Path, length: float, features: list[dict] | None = None, name: str = "level") -> Path:
    """A network file of one level straight of the paper's bore (axis at z = r, along +x), with `features`."""
    import yaml

    network: dict = {
        "name": name, "inner_radius": 0.1379,
        "start": {"position": [0.0, 0.0, 0.1379], "direction": [1.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
        "sections": [{"type": "straight", "length": length}]}
    if features:
        network["features"] = features
    path.write_text(yaml.safe_dump({"network": network}))
    return path
