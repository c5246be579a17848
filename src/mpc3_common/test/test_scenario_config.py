"""Scenario files: the shipped ones load, motor profiles give the right setpoints, bad files name file and key."""

from __future__ import annotations

import math

import pytest

from mpc3_common.config import ConfigError, config_dir
from mpc3_common.config.scenario import load_scenario, profile_speed

RPM120 = 120 * 2 * math.pi / 60


@pytest.mark.parametrize("mu", [0, 30, 60])
def test_paper_scenarios_load(mu):
    s = load_scenario(config_dir() / "scenarios" / f"paper_mu{mu}.yaml")
    assert s.name == f"paper_mu{mu}"
    assert s.orientation_deg == mu
    assert s.drivetrain == "ood3"
    assert s.sim.mode == "lockstep"
    assert profile_speed(s.motor, 0.0) == pytest.approx(RPM120)
    assert profile_speed(s.motor, 55.0) == pytest.approx(RPM120)


def _write(tmp_path, body: str):
    path = tmp_path / "s.yaml"
    path.write_text(body)
    return path


def test_ramp_and_steps_profiles(tmp_path):
    ramp = load_scenario(_write(tmp_path, "scenario:\n  name: r\n  motor: {kind: ramp, speed: 10, ramp_time: 2, "
                                          "start_time: 1}\n"))
    assert [profile_speed(ramp.motor, t) for t in (0.5, 1.0, 2.0, 3.0, 9.0)] == pytest.approx([0, 0, 5, 10, 10])
    steps = load_scenario(_write(tmp_path, "scenario:\n  name: s\n  motor:\n    kind: steps\n    points:\n"
                                           "    - {time: 1, speed: 4}\n    - {time: 3, speed: -2}\n"))
    assert [profile_speed(steps.motor, t) for t in (0.0, 1.0, 2.9, 3.0, 10.0)] == [0, 4, 4, -2, -2]


@pytest.mark.parametrize(("body", "key", "reason"), [
    ("scenario:\n  name: x\n  motor: {kind: constant, speed: 1}\n  orientaton_deg: 3\n", "orientaton_deg", "unknown"),
    ("scenario:\n  name: x\n", "scenario.motor", "missing"),
    ("scenario:\n  name: x\n  motor: {kind: constant, speed: 1}\n  orientation_deg: 360\n", "orientation_deg", "less"),
    ("scenario:\n  name: x\n  motor: {kind: constant, speed: 1}\n  drivetrain: diff\n", "drivetrain", "ood3"),
    ("scenario:\n  name: x\n  motor: {kind: constant, speed: 1}\n  sim: {physics_rate_hz: 240, control_rate_hz: 100}\n",
     "sim", "divide"),
    ("scenario:\n  name: x\n  motor:\n    kind: steps\n    points: [{time: 2, speed: 1}, {time: 1, speed: 2}]\n",
     "motor.steps.points", "increase"),
    ("scenario:\n  name: x\n  motor: {kind: constant, speed: 1}\n  stop: {stall_distance: -1}\n",
     "stop.stall_distance", "greater than 0"),
])
def test_bad_scenarios_name_file_key_reason(tmp_path, body, key, reason):
    path = _write(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    text = str(err.value)
    assert str(path) in text
    assert key in text, text
    assert reason in text, text
