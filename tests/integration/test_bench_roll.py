"""bench/paper_run's roll and load probes (bench_physics prints them per bend): section_roll and module_loads."""

from __future__ import annotations

import math

import numpy as np
import pytest
from paper_run import COL_MU, COL_S, PaperRunResult, module_loads, paper_network, paper_robot, section_roll

from mpc3_common.config.robot import RobotConfig


def _result(s: np.ndarray, mu_rad: np.ndarray) -> PaperRunResult:
    rows = np.zeros((len(s), 8))
    rows[:, COL_S] = s
    rows[:, COL_MU] = mu_rad
    return PaperRunResult(0.0, float(len(s)), 1.0, len(s), len(s), rows, False, False)


def test_the_roll_is_unwrapped_across_zero():
    s = np.linspace(0.0, 1.0, 101)
    mu = np.radians(350.0 + 20.0 * s) % (2.0 * math.pi)     # 350 deg -> 10 deg: +20 deg, through the wrap
    assert section_roll(_result(s, mu), 0.0, 1.0) == pytest.approx(20.0 * 0.98, abs=1e-6)


def test_the_roll_counts_only_the_window():
    s = np.linspace(0.0, 1.0, 101)
    mu = np.radians(np.where(s < 0.5, 30.0, 30.0 - 40.0 * (s - 0.5)))
    assert section_roll(_result(s, mu), 0.0, 0.5) == pytest.approx(0.0, abs=1e-9)
    assert section_roll(_result(s, mu), 0.5, 1.0) == pytest.approx(-40.0 * 0.48, abs=1e-6)
    assert section_roll(_result(s, mu), 2.0, 3.0) == 0.0     # no sample inside


def test_the_loads_at_rest_in_a_vertical_pipe_are_the_spring_law():
    from mpc3_sim.module_springs import module_spring_force
    from mpc3_sim.world import SimWorld

    robot: RobotConfig = paper_robot()
    with SimWorld(robot, paper_network("straight"), 0.0) as world:
        squeeze, load = module_loads(world)
    # the settled robot hangs on its tracks' friction; its modules' springs press them on the wall with F0 + k x
    assert np.all((squeeze > 0.0) & (squeeze < robot.module.spring.max_compression))
    springs = np.array([module_spring_force(x, 0.0, robot.module) for x in squeeze])
    np.testing.assert_allclose(load, springs, rtol=0.05)
