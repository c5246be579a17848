"""Wall features in a run over DDS: over a weld bead each module's front end is pressed in before its rear end, by
the bead's height; a deposit taller than the suspension can take stops the run with a message naming it."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import write_level_pipe
from mpc3_bringup.scenario import ScenarioFailedError, run_scenario
from mpc3_common import interfaces as api
from mpc3_common.config import config_dir, load_robot
from mpc3_common.config.scenario import ScenarioConfig
from mpc3_common.module_travel import end_compressions

pytestmark = pytest.mark.ros

W_IN = 12.566370614359172          # rad/s, 120 rpm at the input shaft
BEAD_S, BEAD_H, BEAD_W = 0.45, 0.003, 0.012     # m
ROBOT = load_robot(config_dir() / "robot.yaml")
HALF_SPAN = ROBOT.module.roller_span / 2.0      # m, the end rollers ahead of and behind the tilt pivot


def level_pipe(path, features: list[dict]) -> str:
    return str(write_level_pipe(path, 0.9, features, name="level_features"))


def scenario(network: str, max_sim_time: float) -> ScenarioConfig:
    return ScenarioConfig.model_validate({
        "name": "wall_features", "network": network, "motor": {"kind": "constant", "speed": W_IN},
        "stop": {"max_sim_time": max_sim_time, "max_wall_time": 300.0}})


def module_ends_along_s(bag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s (m) of every control step, and the (N, 3) front and rear compressions (m) of the three modules then."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    joints: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    s_at: dict[int, float] = {}
    with Reader(bag) as reader:
        wanted = [c for c in reader.connections if c.topic in ("/" + api.JOINT_STATES, "/" + api.PROGRESS)]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == "/" + api.PROGRESS:
                p = api.PROGRESS_LAYOUT.read(msg.data)
                if p["stamp"] == p["stamp"]:
                    s_at[round(p["stamp"] * 1e9)] = p["s"]
                continue
            index = {n: i for i, n in enumerate(msg.name)}
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            joints[stamp] = (np.array([msg.position[index[j]] for j in api.MODULE_SLIDE_JOINTS]),
                             np.array([msg.position[index[j]] for j in api.MODULE_TILT_JOINTS]))
    stamps = sorted(set(joints) & set(s_at))
    s = np.array([s_at[t] for t in stamps])
    slide = np.array([joints[t][0] for t in stamps])
    tilt = np.array([joints[t][1] for t in stamps])
    front, rear = end_compressions(slide, tilt, HALF_SPAN)
    return s, front, rear


def rise(s: np.ndarray, x: np.ndarray, at: float, baseline: np.ndarray) -> np.ndarray:
    """(3,) the largest compression above the baseline while the body centre is within a bead's width of `at`."""
    near = np.abs(s - at) <= BEAD_W
    assert near.sum() >= 3, f"no samples near s = {at}"
    return np.max(x[near], axis=0) - baseline


def test_over_a_weld_bead_the_front_ends_go_in_first_and_by_the_beads_height(tmp_path, node_env):
    network = level_pipe(tmp_path / "bead.yaml", [{"type": "weld_bead", "s": BEAD_S, "height": BEAD_H,
                                                   "width": BEAD_W, "name": "joint 1"}])
    result = run_scenario(scenario(network, 40.0), tmp_path / "bag", tmp_path / "logs", env=node_env, progress=False)
    assert result.stop_reason == "robot left the far end", result
    from rosbags.rosbag2 import Reader

    with Reader(result.bag) as reader:                       # the bag lists the features it was recorded over
        custom = dict(reader.storage.metadata.custom or {})
    assert custom.get(api.BAG_WALL_FEATURES) == "weld_bead 'joint 1' at s = 0.450 m", custom
    s, front, rear = module_ends_along_s(result.bag)
    before = (s > 0.2) & (s < 0.3)                     # the whole robot on the round wall
    base_front, base_rear = np.median(front[before], axis=0), np.median(rear[before], axis=0)
    front_on, rear_on = BEAD_S - HALF_SPAN, BEAD_S + HALF_SPAN  # the body's s when an end roller is on the crest
    front_in, rear_then = rise(s, front, front_on, base_front), rise(s, rear, front_on, base_rear)
    rear_in = rise(s, rear, rear_on, base_rear)
    print(f"front ends over the bead {front_in * 1e3} mm (rear ends then {rear_then * 1e3}); rear ends over it "
          f"{rear_in * 1e3} mm")
    # a module's unsprung end bounces as its 40 mm roller meets a bead this narrow at 50 mm/s (its compression
    # dips by 1-2 mm mid-crossing), so each peak depends on where in the bounce the crest comes: the three together
    # go in by the bead's height, each within 1 mm of it
    assert front_in.mean() == pytest.approx(BEAD_H, abs=0.5e-3) and rear_in.mean() == pytest.approx(BEAD_H, abs=0.5e-3)
    np.testing.assert_allclose(front_in, BEAD_H, atol=1e-3)
    np.testing.assert_allclose(rear_in, BEAD_H, atol=1e-3)
    assert np.all(rear_then < BEAD_H / 2), "the rear ends went in with the front ones: no asymmetric compression"


def test_a_deposit_the_suspension_cannot_take_stops_the_run_naming_it(tmp_path, node_env):
    network = level_pipe(tmp_path / "deposit.yaml", [{"type": "deposit", "s": BEAD_S, "theta_deg": 0.0,
                                                      "angular_width_deg": 360.0, "height": 0.03, "length": 0.1}])
    with pytest.raises(ScenarioFailedError) as info:
        run_scenario(scenario(network, 60.0), tmp_path / "bag", tmp_path / "logs", env=node_env, progress=False)
    assert f"robot stalled at the deposit at s = {BEAD_S:.3f} m" in str(info.value), info.value
