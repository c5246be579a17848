"""bench/paper_run.paper_robot: config/robot.yaml changed by dotted KEY=VALUE overrides (bench_physics --set)."""

from __future__ import annotations

import pytest
from paper_run import paper_robot

from mpc3_common.config import ConfigError


def test_an_override_to_the_shipped_value_is_the_shipped_robot():
    # the override path (read, patch, validate) against load_robot's: the same config when nothing changes
    shipped = paper_robot()
    assert paper_robot([f"module.track.friction={shipped.module.track.friction!r}"]) == shipped


def test_overrides_change_only_their_keys():
    shipped = paper_robot()
    robot = paper_robot(["module.track.cornering.max_ratio=0.45", "module.track.roller_yaw=null",
                         "module.spring.stiffness=5600"])
    assert robot.module.track.cornering.max_ratio == 0.45
    assert robot.module.track.roller_yaw is None
    assert robot.module.spring.stiffness == 5600.0
    assert robot.module.track.cornering.stiffness == shipped.module.track.cornering.stiffness
    assert robot.body == shipped.body


def test_the_fixed_ratio_model_is_one_override_away():
    robot = paper_robot(["module.track.cornering=null", "module.track.lateral_friction_ratio=0.3"])
    assert robot.module.track.cornering is None
    assert robot.module.track.lateral_friction_ratios() == [0.3, 0.3, 0.3]


@pytest.mark.parametrize(("override", "key"), [
    ("module.track.colour=red", "robot.module.track.colour"),
    ("module.track.cornering.max_ratio=2", "robot.module.track.cornering.max_ratio"),
    ("module.nothing.friction=1", "robot.module.nothing.friction"),
])
def test_a_bad_override_names_the_key(override, key):
    with pytest.raises(ConfigError) as info:
        paper_robot([override])
    assert [p.key for p in info.value.problems] == [key]


@pytest.mark.parametrize("override", ["module.track.friction", "=1"])
def test_a_malformed_override_is_refused(override):
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        paper_robot([override])
