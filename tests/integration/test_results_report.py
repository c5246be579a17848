"""docs/results.md generation (mpc3_bringup.results_report) from synthetic bags (tests/bagfactory.py)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import bagfactory as bf
import numpy as np
import pytest

from mpc3_bringup import paper_reference as paper
from mpc3_bringup import results_report as rr
from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_monitor.analysis import AnalysisOptions, analyze_bags
from mpc3_monitor.sections import Spread

V = 0.05024  # m/s
RATE = 10.0  # Hz
KIM = {0.0: (33.69, 58.51, 58.51), 30.0: (35.91, 64.57, 50.24), 60.0: (41.96, 66.78, 41.96)}  # mm/s
BEND_FACTOR_A = 1.06  # the mu = 30 3-OOD run: track A turns 6% too fast in the bends -> APE 2% (mean) -> FAIL
SLIP_FACTOR_A = 1.10  # the rigid run: track A spins 10% faster than it moves everywhere -> slip 0.1/1.1
FRICTION = (5.0, 0.0)  # N, rigid run
SLIDING = (0.01, 0.0)  # m/s, rigid run
FACTS = rr.SweepFacts(command="sweep --quick", revision="abc123", date="2025-01-01T00:00:00+00:00",
                      machine="testbox: 2 CPU cores", runs_dir="runs/sweep-test")


@pytest.fixture(scope="module")
def network_path() -> Path:
    return config_dir() / "networks" / "paper.yaml"


@pytest.fixture(scope="module")
def network(network_path) -> PipeNetwork:
    return PipeNetwork.from_config(load_network(network_path))


def _in_bend(network, s: np.ndarray) -> np.ndarray:
    return np.array([network.sections[network.section_index(float(x))].kind == "bend" for x in s])


def _run(tmp: Path, network, network_path, name: str, mu: float, drivetrain: str, figures: bool = False,
         family: str = rr.PAPER_FAMILY, **kwargs) -> rr.ReportRun:
    run = bf.constant_speed_run(network, math.radians(mu), V, rate_hz=RATE, **kwargs)
    custom = bf.run_custom_data(network_path, mu, drivetrain=drivetrain, scenario=name)
    custom["mpc3.nominal_speed"] = repr(V)  # theory at V exactly, so a track factor shows as APE
    bag = bf.write_bag(tmp / name, run, custom)
    report = analyze_bags([bag], tmp / "analysis" / name, AnalysisOptions(figures=figures))
    facts = rr.RunFacts(name=name, family=family, scenario=name, drivetrain=drivetrain, orientation_deg=mu,
                        bag=bag, ok=True, wall_time=12.0)
    return rr.ReportRun(facts, report.bags[0])


@pytest.fixture(scope="module")
def runs(tmp_path_factory, network, network_path) -> list[rr.ReportRun]:
    tmp = tmp_path_factory.mktemp("results")

    def bend_a(t, s):
        f = np.ones((t.size, 3))
        f[_in_bend(network, s), 0] = BEND_FACTOR_A
        return f

    def slip_a(t, s):
        f = np.ones((t.size, 3))
        f[:, 0] = SLIP_FACTOR_A
        return f

    out = [_run(tmp, network, network_path, "paper_mu0_ood3", 0.0, "ood3", figures=True),
           _run(tmp, network, network_path, "paper_mu30_ood3", 30.0, "ood3", track_factor=bend_a),
           _run(tmp, network, network_path, "paper_mu60_ood3", 60.0, "ood3"),
           _run(tmp, network, network_path, "paper_mu0_rigid", 0.0, "rigid", track_factor=slip_a,
                friction_force=FRICTION, sliding=SLIDING)]
    failed = rr.RunFacts(name="paper_mu30_rigid", family=rr.PAPER_FAMILY, scenario="paper_mu30", drivetrain="rigid",
                         orientation_deg=30.0, bag=tmp / "paper_mu30_rigid", ok=False, wall_time=3.0,
                         log=tmp / "logs" / "paper_mu30_rigid.log", error="exit code 1: error: robot stalled")
    out.append(rr.ReportRun(failed, None, "no bag"))
    return out


def _table_after(md: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after `heading` (header and separator left out)."""
    lines = md.splitlines()
    i = lines.index(heading)
    while not lines[i].startswith("|"):
        i += 1
    rows = []
    while i < len(lines) and lines[i].startswith("|"):
        rows.append([c.strip() for c in lines[i].strip("|").split(" | ")])
        i += 1
    return rows[2:]


def _mm(x: float) -> str:
    return f"{x * 1000:.2f}"


@pytest.mark.parametrize("mu", [0.0, 30.0, 60.0])
def test_reproduction_table_holds_our_numbers_and_the_papers(runs, mu):
    md = rr.render_results(runs, FACTS)
    rows = _table_after(md, f"### mu = {mu:g} deg")
    assert [(r[0], r[1]) for r in rows] == [(g, t) for g in ("straights", "bends") for t in "ABC"]
    for r in rows:
        group, i = r[0], "ABC".index(r[1])
        ref = paper.paper_row(mu, group)
        assert r[4] == _mm(ref.theory[i]) and r[5] == _mm(ref.simulated[i])
        factor = BEND_FACTOR_A if (mu == 30.0 and group == "bends" and i == 0) else 1.0
        expected = (KIM[mu][i] if group == "bends" else V * 1000) * factor
        assert float(r[2]) == pytest.approx(expected, abs=0.02)  # ours: the synthetic track speed
        assert float(r[3]) == pytest.approx(KIM[mu][i] if group == "bends" else V * 1000, abs=0.02)
        assert float(r[6]) == pytest.approx((factor - 1.0) * 100.0, abs=0.05)
        if group == "bends":
            assert r[7] == f"{ref.ape:.1f}"
            lo, hi = ref.ranges[i]
            assert r[12] == f"{lo * 1000:.2f} - {hi * 1000:.2f}"
            window = rr.group_stats(runs[[0.0, 30.0, 60.0].index(mu)].result, "bends").whole
            assert r[8] == f"{window.minimum[i] * 1000:.2f} - {window.maximum[i] * 1000:.2f}"
        else:
            assert r[7] == f"< {paper.STRAIGHT_APE_BOUND:.1f}" and r[12] == "-"
        steady = rr.group_stats(runs[[0.0, 30.0, 60.0].index(mu)].result, group).steady
        raw, smooth = steady.spreads["raw"], steady.spreads["smoothed"]
        assert r[9] == f"{raw.std[i] * 1000:.2f}"
        assert r[10] == f"{raw.p05[i] * 1000:.2f} - {raw.p95[i] * 1000:.2f}"
        assert r[11] == f"{smooth.p05[i] * 1000:.2f} - {smooth.p95[i] * 1000:.2f}"


def test_paper_reference_matches_the_paper():
    # the derived theory at 30 and 60 deg follows from Kim's law with the paper's r / R and v
    from mpc3_common.kinematics import kim_track_speeds

    for mu in (0.0, 30.0, 60.0):
        kim = kim_track_speeds(paper.MEAN_SPEED, 0.4188, 0.1379, math.radians(mu))
        assert np.allclose(kim, paper.paper_row(mu, "bends").theory, atol=0.02e-3)
        assert paper.paper_row(mu, "straights").theory == pytest.approx((paper.MEAN_SPEED,) * 3)
    assert math.isclose(paper.ROBOT_PATH, paper.PIPE_LENGTH - paper.ROBOT_LENGTH)
    assert paper.expected_traversal_time() == pytest.approx(56.17, abs=0.01)
    assert paper.paper_row(45.0, "bends") is None


def test_target_pass_fail(runs):
    rows = {(r["mu_deg"], r["group"]): r for r in rr.target_rows(runs)}
    assert set(rows) == {(mu, g) for mu in (0.0, 30.0, 60.0) for g in ("straights", "bends")}
    bad = rows[(30.0, "bends")]
    assert bad["ape_pct"] == pytest.approx((BEND_FACTOR_A - 1.0) * 100.0 / 3.0, abs=0.02)
    assert bad["ape_max_pct"] == pytest.approx((BEND_FACTOR_A - 1.0) * 100.0, abs=0.05)
    assert bad["passed"] is False
    assert all(r["passed"] is True for k, r in rows.items() if k != (30.0, "bends"))
    table = _table_after(rr.render_results(runs, FACTS), "### Target")
    verdicts = {(r[0], r[1]): r[6] for r in table}
    assert verdicts[("mu = 30 deg", "bends")] == "**FAIL**"
    assert verdicts[("mu = 0 deg", "straights")] == "**pass**"
    assert [r[5] for r in table if r[1] == "bends"] == ["<= 1.5"] * 3


def test_target_with_nan_ape_is_not_judged(runs):
    # a group without steady samples has no APE: neither pass nor fail
    run = runs[0]
    bends = rr.group_stats(run.result, "bends")
    nan3 = np.full(3, np.nan)
    nans = {k: nan3 for k in bends.steady.extras}
    empty = dataclasses.replace(bends.steady, samples=0, duration=0.0, mean=nan3, minimum=nan3, maximum=nan3,
                                theory_mean=nan3, ape=nan3, extras=nans, extras_max=dict(nans),
                                spreads={k: Spread(nan3, nan3, nan3) for k in bends.steady.spreads})
    stats = [type(bends)(st.label, st.kind, st.indices, empty, st.whole) if st.label == "bends" else st
             for st in run.result.stats]
    result = type(run.result)(**{**run.result.__dict__, "stats": stats})
    rows = rr.target_rows([rr.ReportRun(run.facts, result)])
    assert next(r for r in rows if r["group"] == "bends")["passed"] is None
    assert "| n/a |" in rr.render_results([rr.ReportRun(run.facts, result)], FACTS)


def test_traversal_and_compression(runs, network):
    trav = rr.traversal_rows(runs)
    assert [r["mu_deg"] for r in trav] == [0.0, 30.0, 60.0]
    for r in trav:
        assert r["expected_time_s"] == pytest.approx((network.length - 0.2) / V, rel=1e-6)
        assert r["measured_time_s"] == pytest.approx(r["expected_time_s"], abs=2.0 / RATE)
        assert r["paper_expected_time_s"] == pytest.approx(2823.49 / 50.27)
    comp = rr.compression_rows(runs)
    assert len(comp) == 9
    for r in comp:
        assert r["straights_m"] == pytest.approx(bf.PRELOAD)
        assert r["bend_increase_m"] == pytest.approx(bf.BEND_EXTRA)
    md = rr.render_results(runs, FACTS)
    rows = _table_after(md, "### Spring compression")
    assert rows[0] == ["mu = 0 deg", "A", "1.25", "1.25", "1.50", "+1.50"]


def test_drivetrain_rows_and_findings(runs, network):
    rows = {(r["run"], r["group"]): r for r in rr.drivetrain_rows(runs)}
    rigid = rows[("paper_mu0_rigid", "bends")]
    slip = (SLIP_FACTOR_A - 1.0) / SLIP_FACTOR_A
    assert rigid["slip"] == pytest.approx((slip, 0.0, 0.0), abs=1e-6)
    assert rigid["max_abs_slip"] == pytest.approx(slip, abs=1e-6) and rigid["max_abs_slip_track"] == "track_a"
    bend_time = sum(sec.length for sec in network.sections if sec.kind == "bend") / V
    power = 3 * abs(FRICTION[0] * SLIDING[0])  # W, three tracks
    assert rigid["friction_work_j"] == pytest.approx(power * bend_time, rel=0.01)
    assert rigid["slip_distance_m"] == pytest.approx(3 * SLIDING[0] * bend_time, rel=0.01)
    assert rows[("paper_mu0_ood3", "bends")]["friction_work_j"] == pytest.approx(0.0, abs=1e-12)
    assert rigid["normal_force_mean_n"] == pytest.approx(40.0)
    md = rr.render_results(runs, FACTS)
    table = _table_after(md, "## Drivetrain comparison")
    line = next(r for r in table if r[1] == "rigid" and r[3] == "bends")
    assert line[4] == f"{slip:.3f} / 0.000 / 0.000"
    assert line[7] == f"{rigid['friction_work_j']:.3f}" and line[6] == f"{rigid['slip_distance_m'] * 1000:.1f}"
    found = rr.findings(rr.target_rows(runs), rr.drivetrain_rows(runs), runs)
    assert f"Largest |slip ratio| in the bends: {slip:.3f} (track A) with `rigid` at mu = 0 deg." in found
    assert any(s.startswith("Paper reproduction (3-OOD): 5 of 6 rows meet the target") and "mu = 30 deg bends"
               in s for s in found)
    ood3_slip = (BEND_FACTOR_A - 1.0) / BEND_FACTOR_A / 3.0  # only mu = 30 slips, track A in the bends
    assert any(s.endswith(f"smallest first: `ood3` {ood3_slip:.3f}, `rigid` {slip:.3f}.") for s in found)
    work = next(s for s in found if s.startswith("Friction work in the bends"))
    assert work.endswith(f"`ood3` 0.000 J, `rigid` {rigid['friction_work_j']:.3f} J.")  # no ratio to zero work
    assert any("`paper_mu30_rigid`" in s for s in found if s.startswith("Runs failed"))
    for s in found:
        assert f"- {s}" in md


def test_failed_run_is_reported(runs):
    md = rr.render_results(runs, FACTS)
    row = next(r for r in _table_after(md, "## Runs") if r[0] == "paper_mu30_rigid")
    assert row[4].startswith("FAILED: exit code 1: error: robot stalled")
    assert "paper_mu30_rigid.log" in row[6]
    assert "- runs: 4 of 5 ran and were analysed" in md
    assert f"- command: `{FACTS.command}`" in md and "`abc123`" in md and FACTS.machine in md


def test_write_results_copies_figures(runs, tmp_path):
    written = rr.write_results(runs, FACTS, tmp_path / "docs")
    md = written.markdown.read_text()
    for kind in rr.RUN_FIGURES:
        fig = tmp_path / "docs" / "figures" / f"paper_mu0_ood3_{kind}.png"
        assert fig.is_file() and fig.stat().st_size > 1000
        assert f"(figures/paper_mu0_ood3_{kind}.png)" in md
    assert (tmp_path / "docs" / "figures" / "drivetrains.png").is_file()
    assert "(figures/drivetrains.png)" in md
    assert "paper_mu30_ood3_speeds" not in md  # that bag was analysed without figures


def test_no_runs_renders_a_report_that_says_so():
    md = rr.render_results([], FACTS)
    assert "No analysed 3-OOD run of the paper network." in md and "No analysed run." in md


def test_target_at_the_measured_orientation_follows_the_robots_roll(tmp_path, network, network_path):
    """The tracks follow Kim at 35 deg while the run was commanded at 30 deg (the robot rolled): the bends miss
    against the commanded mu and match at the measured one, and the report says so with the orientation."""
    run = bf.constant_speed_run(network, math.radians(35.0), V, rate_hz=RATE)
    custom = bf.run_custom_data(network_path, 30.0, drivetrain="ood3", scenario="paper_mu30_ood3")
    custom["mpc3.nominal_speed"] = repr(V)
    bag = bf.write_bag(tmp_path / "rolled", run, custom)
    facts = rr.RunFacts(name="paper_mu30_ood3", family=rr.PAPER_FAMILY, scenario="paper_mu30",
                        drivetrain="ood3", orientation_deg=30.0, bag=bag, ok=True, wall_time=10.0)
    commanded = analyze_bags([bag], tmp_path / "a", AnalysisOptions(figures=False)).bags[0]
    measured = analyze_bags([bag], tmp_path / "b", AnalysisOptions(figures=False, measured_mu=True)).bags[0]
    runs = [rr.ReportRun(facts, commanded, measured_mu=measured)]
    at_commanded = {r["group"]: r for r in rr.target_rows(runs)}
    at_measured = {r["group"]: r for r in rr.target_rows(runs, measured_mu=True)}
    assert at_commanded["bends"]["ape_pct"] > 1.0
    assert at_measured["bends"]["ape_pct"] < 0.1 and at_measured["bends"]["passed"]
    text = rr.render_results(runs, rr.SweepFacts("sweep", "rev", "date", "machine", "runs"))
    assert "### Target at the measured orientation" in text
    assert "mu = 30 deg: 35.00 deg" in text
    assert "The same at the measured orientation: 2 of 2 rows meet the target" in text


def test_the_spread_closest_to_the_papers_ranges_is_named():
    row = {"group": "bends", "paper_range_mps": (0.030, 0.037), "range_mps": (0.001, 0.071),
           "p05_p95_mps": (0.024, 0.042), "smoothed_p05_p95_mps": (0.032, 0.035)}
    widths = rr.range_widths([row, {**row, "group": "straights"}])
    assert widths == pytest.approx({"paper": 0.007, "whole min-max": 0.070, "raw 5-95 %": 0.018,
                                    "smoothed 5-95 %": 0.003})
    [text] = rr.range_findings([row])
    assert "The closest is our smoothed 5-95 %" in text
    wide = {**row, "smoothed_p05_p95_mps": (0.0335, 0.0336), "p05_p95_mps": (0.030, 0.038)}
    assert "The closest is our raw 5-95 %" in rr.range_findings([wide])[0]
    assert rr.range_findings([{**row, "paper_range_mps": None}]) == []


def test_the_obstacles_table_has_a_row_per_feature_and_drivetrain(runs):
    from types import SimpleNamespace

    from mpc3_monitor.analysis.obstacles import FeatureCrossing

    def crossing(label: str, passed: bool) -> FeatureCrossing:
        return FeatureCrossing(label, "weld_bead", 0.4, 0.6, True, passed, np.array([0.003, 0.0028, np.nan]),
                               np.array([0.001, 0.002, 0.0029]), np.radians([1.0, 2.5, 0.5]),
                               np.array([50.0, 40.0, 45.0]), np.array([0.010, 0.002, 0.0]),
                               np.array([0.01, 0.02, 0.03]), np.array([0.1, 0.2, 0.3]), 0.25)

    def obstacle_run(name: str, drivetrain: str, crossings: list) -> rr.ReportRun:
        facts = rr.RunFacts(name=name, family=rr.OBSTACLE_FAMILY, scenario="weld_bead_mu0", drivetrain=drivetrain,
                            orientation_deg=0.0, bag=Path(name), ok=True)
        return rr.ReportRun(facts, SimpleNamespace(crossings=crossings))

    extra = [obstacle_run("wb_ood3", "ood3", [crossing("weld_bead 'j1' at s = 0.500 m", True)]),
             obstacle_run("wb_rigid", "rigid", [crossing("weld_bead 'j1' at s = 0.500 m", False)])]
    rows = rr.obstacle_rows([*runs, *extra])
    assert [(r["run"], r["verdict"]) for r in rows] == [("wb_ood3", "passed"), ("wb_rigid", "stopped")]
    assert rows[0]["front_rise_m"] == pytest.approx(0.003) and rows[0]["rear_rise_m"] == pytest.approx(0.0029)
    assert rows[0]["slip_distance_m"] == pytest.approx(0.06) and rows[0]["friction_work_j"] == pytest.approx(0.6)
    md = "\n".join(rr._obstacle_section([*runs, *extra], {}))
    table = _table_after(md, "### `rigid`")
    assert table == [["weld_bead_mu0", "0", "weld_bead 'j1' at s = 0.500 m", "stopped", "3.00", "2.90", "2.50",
                      "10.0 / 2.0 / 0.0", "60.0", "0.600", "0.250"]]
    assert rr._obstacle_section(runs, {}) == []          # no obstacle run, no section
