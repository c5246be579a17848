"""The analysis against numbers it did not make: track speeds written into a bag from Kim's law as this file writes
it out (checked against the paper's own numbers), with a stated slip on one track in the bends; `analyze` must
find the APE and the slip that were put in, to 0.01, per section and track."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import bagfactory as bf
import numpy as np
import pytest
from kim_by_hand import PAPER_FILE, ground_law, kim, pipe_radius, sections_by_hand

from mpc3_common.config import config_dir, load_network, load_robot
from mpc3_common.geometry import PipeNetwork
from mpc3_common.kinematics import contact_band_error, rigid_row_track_speeds
from mpc3_monitor import analyze

V = 0.05024                        # m/s, the paper's mean speed
# The paper's bend speeds (mm/s) at v = 50.24 mm/s, R = 418.8 mm, r = 137.9 mm: A, B, C
PAPER_NUMBERS = {0: (33.70, 58.51, 58.51), 30: (35.91, 64.57, 50.24), 60: (41.96, 66.78, 41.96)}
SLIP_FACTOR = 1.03                 # track B turns 3 % faster than it rolls over the wall, in the bends only
ROW = load_robot(config_dir() / "robot.yaml").module.track.rigid_row()


@pytest.mark.parametrize("mu_deg", sorted(PAPER_NUMBERS))
def test_the_closed_form_gives_the_papers_numbers(mu_deg):
    got = kim(V, 0.4188, 0.1379, mu_deg, 0.0) * 1e3
    np.testing.assert_allclose(got, PAPER_NUMBERS[mu_deg], atol=0.01)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("mu_deg", [60.0, 45.0])
def test_analyze_finds_the_ape_and_slip_that_were_put_in(tmp_path, mu_deg):
    network = PipeNetwork.from_config(load_network(PAPER_FILE))
    bends = [(a, b) for a, b, sec in sections_by_hand() if sec["type"] == "bend"]

    def factor(t: np.ndarray, s: np.ndarray) -> np.ndarray:
        in_bend = np.zeros(s.shape, dtype=bool)
        for a, b in bends:
            in_bend |= (s >= a) & (s < b)
        out = np.ones((s.size, 3))
        out[in_bend, 1] = SLIP_FACTOR
        return out

    run = bf.constant_speed_run(network, math.radians(mu_deg), V, rate_hz=10.0, track_factor=factor,
                                ground_speeds=ground_law(mu_deg, V))
    bag = bf.write_bag(tmp_path / "bag", run, bf.run_custom_data(PAPER_FILE, mu_deg))
    # --speed: Kim's v is the commanded speed (by default the analysis takes the tracks' measured mean)
    assert analyze.main([str(bag), "--no-figures", "--quiet", "--speed", str(V)]) == 0
    rows = {(r["section"], r["track"]): r for r in _rows(bag / "analysis" / "sections.csv")}
    expected_slip = (SLIP_FACTOR - 1.0) / SLIP_FACTOR          # (track - ground) / track
    for label, (start, end, sec) in zip(("0", "1", "2", "3"), sections_by_hand(), strict=False):
        theory = ground_law(mu_deg, V)((start + end) / 2.0)
        for i, track in enumerate(("track_a", "track_b", "track_c")):
            row = next(r for (section, t), r in rows.items() if section.split()[0] == label and t == track)
            slipping = sec["type"] == "bend" and i == 1
            assert float(row["theory_mps"]) == pytest.approx(theory[i], abs=1e-5), (label, track)
            assert float(row["ape_pct"]) == pytest.approx(3.0 if slipping else 0.0, abs=0.01), (label, track)
            assert float(row["slip_mean"]) == pytest.approx(expected_slip if slipping else 0.0, abs=0.01)
            assert float(row["sim_mean_mps"]) == pytest.approx(theory[i] * (SLIP_FACTOR if slipping else 1.0),
                                                              abs=1e-5), (label, track)
            assert float(row["kim_error_pct"]) == pytest.approx(3.0 if slipping else 0.0, abs=0.01), (label, track)
            # a constant speed: no spread, raw or smoothed
            for key in ("std_mps", "smoothed_std_mps"):
                assert float(row[key]) == pytest.approx(0.0, abs=1e-6), (label, track, key)
            assert float(row["p05_mps"]) == pytest.approx(float(row["sim_mean_mps"]), abs=1e-6)
            assert float(row["p95_mps"]) == pytest.approx(float(row["sim_mean_mps"]), abs=1e-6)
            if sec["type"] == "bend":
                rigid = rigid_row_track_speeds(V, sec["radius"], pipe_radius(), math.radians(mu_deg), *ROW,
                                               math.radians(sec.get("plane_deg", 0.0)))
                band = contact_band_error(float(row["sim_mean_mps"]), theory[i], rigid[i])
                assert float(row["rigid_theory_mps"]) == pytest.approx(rigid[i], abs=1e-5), (label, track)
                assert float(row["band_error_pct"]) == pytest.approx(float(band), abs=0.01), (label, track)
        if sec["type"] == "bend":      # the slipping track is listed first
            first = next(r for (section, _), r in rows.items() if section.split()[0] == label)
            assert first["track"] == "track_b", label
