"""Slow: the whole paper network driven by the real 3-OOD (bench/paper_run.py), every 15 degrees of mu, at the
shipped torque exchange rate (config/params/sim.yaml)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from paper_run import kim_errors, paper_network, paper_robot, paper_run, traversal_faults

from conftest import REPO

pytestmark = pytest.mark.slow
ROBOT = paper_robot()
CONTROL_RATE = yaml.safe_load((REPO / "config" / "params" / "sim.yaml").read_text())[
    "mpc3_sim"]["ros__parameters"]["control_rate_hz"]
_RUNS: dict[float, object] = {}


def _run(mu_deg: float):
    if mu_deg not in _RUNS:   # the accuracy test reuses the passing test's run
        _RUNS[mu_deg] = paper_run(mu_deg, robot=ROBOT, network=paper_network(), max_time=80.0,
                                  control_rate_hz=CONTROL_RATE)
    return _RUNS[mu_deg]


@pytest.mark.parametrize("mu_deg", [15.0 * k for k in range(24)])
def test_passes_the_whole_network(mu_deg):
    # without wedging (stuck, or slower than 1.15 x the paper's 56 s), sliding back, or falling (the body running
    # ahead of its tracks, or a track running backwards: see paper_run.traversal_faults)
    res = _run(mu_deg)
    assert res.finished
    assert traversal_faults(res, paper_network(), ROBOT.body.length / 2) == []


# The run is chaotic: an insertion 1e-4 deg off moves a bend's mean track speed by up to half a percent (s.d. of
# 0.1-0.5 % between runs, docs/model.md), so the accuracy is judged on the mean of an ensemble, as
# `bench/bench_physics.py --ensemble` does: runs inserted at mu + k x SPREAD deg, k = 0..ENSEMBLE-1.
ENSEMBLE, SPREAD = 3, 1e-4


def _ensemble_speeds(mu_deg: float, measured: bool) -> list[tuple[int, str, np.ndarray, np.ndarray]]:
    """Per steady section: (index, kind, ensemble mean of the measured speeds, ensemble mean of Kim's)."""
    per_run = [kim_errors(_run(mu_deg + k * SPREAD), paper_network(), ROBOT.body.length / 2, measured=measured)
               for k in range(ENSEMBLE)]
    return [(idx, kind, np.mean([run[j][2] for run in per_run], axis=0), np.mean([run[j][3] for run in per_run],
                                                                                  axis=0))
            for j, (idx, kind, *_rest) in enumerate(per_run[0])]


@pytest.mark.parametrize("mu_deg", [0.0, 30.0, 60.0])
def test_track_speeds_match_kim_in_the_bends(mu_deg):
    for idx, kind, measured, theory in _ensemble_speeds(mu_deg, measured=False):
        tol = 0.01 if kind == "straight" else 0.015
        assert measured == pytest.approx(theory, rel=tol), f"section {idx}"


@pytest.mark.parametrize("mu_deg", [0.0, 30.0, 60.0])
def test_track_speeds_match_kim_at_the_measured_orientation_and_speed(mu_deg):
    for idx, kind, measured, theory in _ensemble_speeds(mu_deg, measured=True):
        tol = 0.01 if kind == "straight" else 0.015
        assert measured == pytest.approx(theory, rel=tol), f"section {idx}"
