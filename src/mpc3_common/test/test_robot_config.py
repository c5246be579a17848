"""config/robot.yaml and its schema: paper values, derived tilt limit, traction margin, clear errors."""

from __future__ import annotations

import math

import pytest
import yaml

from mpc3_common.config import ConfigError, RobotConfig, config_dir, load_robot

ROBOT = config_dir() / "robot.yaml"
PIPE_RADIUS = 0.1379


def test_shipped_robot_has_the_papers_values():
    r = load_robot(ROBOT)
    assert isinstance(r, RobotConfig)
    assert r.body.length == pytest.approx(0.200)
    assert r.module.track.sprocket_radius == pytest.approx(0.040)
    assert r.module.track.roller_radius == pytest.approx(0.040)
    assert r.module.track.roller_count == 3
    assert r.module.spring.max_compression == pytest.approx(0.016)
    assert r.module.extended_contact_radius - PIPE_RADIUS == pytest.approx(0.005)  # preload travel
    assert r.mass == pytest.approx(2.2)
    yaw = r.module.track.roller_yaw
    assert yaw is not None and math.degrees(yaw.limit) == pytest.approx(15.0)


def test_tilt_limit_is_max_compression_over_the_roller_span():
    m = load_robot(ROBOT).module
    assert m.roller_span == pytest.approx(0.160)
    assert math.degrees(m.tilt_limit) == pytest.approx(5.71, abs=0.01)
    assert m.tilt_stiffness == pytest.approx(m.spring.stiffness * 0.16**2 / 4)


def test_springs_hold_the_robot_in_a_vertical_pipe_with_margin():
    r = load_robot(ROBOT)
    s = r.module.spring
    normal = s.pretension + s.stiffness * (r.module.extended_contact_radius - PIPE_RADIUS)
    mu = r.module.track.friction * r.wall_friction
    assert 3 * mu * normal > 2.0 * r.mass * 9.81


def _write(tmp_path, mutate):
    data = yaml.safe_load(ROBOT.read_text())
    mutate(data["robot"])
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(("mutate", "key", "reason"), [
    (lambda d: d["module"]["spring"].update(stiffness=-1.0), "robot.module.spring.stiffness", "greater than 0"),
    (lambda d: d["module"]["spring"].update(tilt_friction=-0.1), "robot.module.spring.tilt_friction",
     "greater than or equal to 0"),
    (lambda d: d["module"]["track"].update(roller_count=1), "robot.module.track.roller_count", "greater than"),
    (lambda d: d["body"].update(colour="red"), "robot.body.colour", "unknown key"),
    (lambda d: d["module"].pop("spring"), "robot.module.spring", "missing key"),
    (lambda d: d["module"]["track"].update(cornering=None, lateral_friction_ratio=1.5),
     "robot.module.track.lateral_friction_ratio", "less than or equal to 1"),
    (lambda d: d["module"].update(extended_contact_radius=0.09), "robot", "do not fit"),
    (lambda d: d["module"]["track"].update(cornering=None, lateral_friction_ratio=0.3,
                                           middle_lateral_friction_ratio=0.0),
     "robot.module.track.middle_lateral_friction_ratio", "greater than 0"),
    (lambda d: d["module"]["track"].update(roller_count=4, roller_spacing=0.08, middle_lateral_friction_ratio=1.0,
                                           cornering=None, lateral_friction_ratio=0.3),
     "robot.module.track", "no middle roller"),
    (lambda d: d["module"]["track"].update(lateral_friction_ratio=0.3), "robot.module.track", "not both"),
    (lambda d: d["module"]["track"].update(roller_radius=0.035), "robot.module.track", "must equal sprocket_radius"),
    (lambda d: d["module"]["track"].update(cornering=None), "robot.module.track", "or neither"),
    (lambda d: d["module"]["track"]["cornering"].update(min_ratio=0.8), "robot.module.track.cornering",
     "must not exceed max_ratio"),
    (lambda d: d["module"]["track"]["cornering"].update(stiffness=0.0), "robot.module.track.cornering.stiffness",
     "greater than 0"),
    (lambda d: d["module"]["track"].update(middle_lateral_friction_ratio=0.5), "robot.module.track",
     "only without cornering"),
    (lambda d: d["module"]["track"]["roller_yaw"].update(limit_deg=60.0), "robot.module.track.roller_yaw.limit_deg",
     "less than or equal to 45"),
    (lambda d: d["module"]["track"]["roller_yaw"].update(lever="middle"), "robot.module.track.roller_yaw.lever",
     "'contact' or 'foot'"),
])
def test_bad_values_name_the_key_and_the_reason(tmp_path, mutate, key, reason):
    with pytest.raises(ConfigError) as info:
        load_robot(_write(tmp_path, mutate))
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(info.value).startswith(f"{tmp_path / 'robot.yaml'}: {key}: ")


def test_the_shipped_track_grips_sideways_by_its_slip_angle():
    track = load_robot(ROBOT).module.track
    assert track.cornering is not None and track.lateral_friction_ratio is None
    assert track.lateral_friction_ratios() == [track.cornering.min_ratio] * track.roller_count   # at insertion


def test_without_cornering_the_middle_roller_may_have_its_own_fixed_ratio(tmp_path):
    def fixed(d, middle=None):
        d["module"]["track"].update(cornering=None, lateral_friction_ratio=0.3)
        if middle is not None:
            d["module"]["track"]["middle_lateral_friction_ratio"] = middle
    assert load_robot(_write(tmp_path, fixed)).module.track.lateral_friction_ratios() == [0.3, 0.3, 0.3]
    track = load_robot(_write(tmp_path, lambda d: fixed(d, 1.0))).module.track
    assert track.lateral_friction_ratios() == [0.3, 1.0, 0.3]
