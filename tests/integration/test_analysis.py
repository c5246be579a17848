"""The bag analysis (mpc3_monitor.analysis, `analyze` CLI) on synthetic bags written by tests/bagfactory.py."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import bagfactory as bf
import numpy as np
import pytest

from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_monitor import analyze
from mpc3_monitor.analysis import AnalysisOptions, analyze_bag, analyze_bags
from mpc3_monitor.analysis.bag_reader import read_bag

V = 0.05024  # m/s, the paper's mean speed
RATE = 10.0  # Hz, enough samples for every window and quick to write
KIM = {0: (33.69, 58.51, 58.51), 30: (35.91, 64.57, 50.24), 60: (41.96, 66.78, 41.96)}  # mm/s


@pytest.fixture(scope="module")
def network_path() -> Path:
    return config_dir() / "networks" / "paper.yaml"


@pytest.fixture(scope="module")
def paper(network_path) -> PipeNetwork:
    return PipeNetwork.from_config(load_network(network_path))


def _bag(tmp_path: Path, network, network_path, mu_deg: float, name: str = "bag", storage: str = "mcap",
         **kwargs) -> Path:
    custom = kwargs.pop("custom", None)
    omit = kwargs.pop("omit_topics", ())
    offset = kwargs.pop("log_time_offset", 0.0)
    stamp = kwargs.pop("progress_stamp", True)
    run = bf.constant_speed_run(network, math.radians(mu_deg), V, rate_hz=RATE, **kwargs)
    data = custom if custom is not None else bf.run_custom_data(network_path, mu_deg)
    return bf.write_bag(tmp_path / name, run, data, storage=storage, omit_topics=omit, log_time_offset=offset,
                        progress_stamp=stamp)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _row(rows, section, track):
    return next(r for r in rows if r["section"] == section and r["track"] == track)


@pytest.mark.parametrize("mu_deg", [0, 30, 60])
def test_table_holds_the_synthetic_speeds(tmp_path, paper, network_path, mu_deg, capsys):
    bag = _bag(tmp_path, paper, network_path, mu_deg)
    assert analyze.main([str(bag), "--no-figures"]) == 0
    out_dir = bag / "analysis"
    rows = _rows(out_dir / "sections.csv")
    for i, track in enumerate(("track_a", "track_b", "track_c")):
        bends = _row(rows, "bends", track)
        assert float(bends["sim_mean_mps"]) * 1000 == pytest.approx(KIM[mu_deg][i], abs=0.02)
        assert float(bends["theory_mps"]) * 1000 == pytest.approx(KIM[mu_deg][i], abs=0.02)
        assert float(bends["ape_pct"]) == pytest.approx(0.0, abs=1e-6)
        assert float(bends["slip_mean"]) == pytest.approx(0.0, abs=1e-9)
        straights = _row(rows, "straights", track)
        assert float(straights["sim_mean_mps"]) == pytest.approx(V, rel=1e-9)
        # bend modules are compressed by preload + 1.5 mm in the synthetic run
        assert float(bends["compression_mean_m"]) == pytest.approx(2.75e-3)
        assert float(straights["compression_mean_m"]) == pytest.approx(1.25e-3)
    summary = _rows(out_dir / "summary.csv")[0]
    assert summary["drivetrain"] == "ood3" and float(summary["mu_deg"]) == pytest.approx(mu_deg)
    assert summary["completed"] == "True"
    assert float(summary["expected_time_s"]) == pytest.approx((paper.length - 0.2) / V, rel=1e-6)
    assert float(summary["measured_time_s"]) == pytest.approx((paper.length - 0.2) / V, abs=2.0 / RATE)
    text = (out_dir / "table.md").read_text()
    a = _row(rows, "bends", "track_a")
    assert f"| **bends** | A | {float(a['sim_mean_mps']) * 1000:.2f} | {float(a['theory_mps']) * 1000:.2f} |" in text
    assert "| bends" not in capsys.readouterr().err


def test_figures_and_markdown_are_written(tmp_path, paper, network_path):
    bag = _bag(tmp_path, paper, network_path, 30)
    out = tmp_path / "out"
    report = analyze_bags([bag], out)
    names = {p.name for p in report.files}
    assert names == {"sections.csv", "summary.csv", "table.md", "speeds.png", "slip.png", "compression.png",
                     "path3d.png"}
    for p in report.files:
        assert p.parent == out and p.stat().st_size > 0
    assert (out / "speeds.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_known_slip_and_drag_give_their_ratio_and_ape(tmp_path, paper, network_path):
    # track B spins 5 % fast (slip), track C 4 % slow (drag) over the ground speed everywhere
    bag = _bag(tmp_path, paper, network_path, 0, track_factor=lambda t, s: np.tile([1.0, 1.05, 0.96], (t.size, 1)))
    result = analyze_bag(bag, AnalysisOptions(speed=V, slip_threshold=0.03))
    bends = next(st for st in result.stats if st.label == "bends")
    np.testing.assert_allclose(bends.steady.ape, [0.0, 5.0, 4.0], atol=1e-6)
    np.testing.assert_allclose(bends.steady.extras["slip"], [0.0, 0.05 / 1.05, -0.04], atol=1e-9)
    np.testing.assert_allclose(bends.steady.extras["slip_fraction"], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(bends.steady.extras["drag_fraction"], [0.0, 0.0, 1.0])


def test_friction_work_of_a_constant_force_and_sliding(tmp_path, paper, network_path):
    bag = _bag(tmp_path, paper, network_path, 0, friction_force=(-3.0, 0.0), sliding=(0.002, 0.0))
    result = analyze_bag(bag)
    duration = result.t[-1] - result.t[0]
    np.testing.assert_allclose(result.work.totals()["friction_work"], 3.0 * 0.002 * duration, rtol=1e-9)
    np.testing.assert_allclose(result.work.totals()["slip_distance"], 0.002 * duration, rtol=1e-9)
    per_section = sum(result.work.totals(i)["friction_work"] for i in range(len(paper.sections)))
    np.testing.assert_allclose(per_section, 3.0 * 0.002 * duration, rtol=1e-9)


def test_sliding_after_the_body_left_the_far_end_is_not_counted(tmp_path, paper, network_path):
    """Past the end the tracks spin in the open air: that is no slip in the pipe (it used to add metres)."""
    from dataclasses import replace

    run = bf.constant_speed_run(paper, 0.0, V, rate_hz=RATE, friction_force=(-3.0, 0.0), sliding=(0.002, 0.0))
    tail = run.t > run.t[-1] - 2.0                       # the last 2 s: carried beyond the far end
    s = np.where(tail, paper.length + 0.01 + (run.t - run.t[-1] + 2.0) * V, run.s)
    bag = bf.write_bag(tmp_path / "bag", replace(run, s=s), bf.run_custom_data(network_path, 0))
    result = analyze_bag(bag)
    inside = 0.002 * (run.t[~tail][-1] - run.t[0])       # sliding 2 mm/s while inside
    counted = result.work.totals()["slip_distance"]
    # at most the one sample interval that straddles the end (trapezoid), never the 2 s outside (+4 mm)
    assert np.all(counted >= inside - 1e-12) and np.all(counted <= inside + 0.002 / RATE + 1e-12), counted


def _stalled_run(paper, stall_at: float, tail: float):
    """A run that stops advancing at t = stall_at s and spins its tracks (2 mm/s of sliding) for `tail` s more."""
    from dataclasses import replace

    run = bf.constant_speed_run(paper, 0.0, V, rate_hz=RATE, friction_force=(-3.0, 0.0), sliding=(0.0, 0.0))
    moving = run.subset(run.t <= stall_at)
    extra = np.arange(1, round(tail * RATE) + 1) / RATE + moving.t[-1]
    k = np.concatenate([np.arange(len(moving)), np.full(extra.size, len(moving) - 1)])
    stalled = moving.subset(k)                        # index arrays repeat the last sample
    sliding = stalled.sliding.copy()
    sliding[len(moving):, :, 0] = 0.002
    return replace(stalled, t=np.concatenate([moving.t, extra]), sliding=sliding)


def test_a_stalled_run_is_analysed_up_to_the_runners_verdict(tmp_path, paper, network_path):
    """The runner stops a run once s has not advanced stall_distance in stall_time s (paper_mu0: 5 mm in 5 s);
    the nodes then run on until stopped, for as long as the wall clock takes. The analysis ends at the verdict, so
    a stalled run's slip totals repeat."""
    data = bf.run_custom_data(network_path, 0, scenario="paper_mu0")
    short = bf.write_bag(tmp_path / "short", _stalled_run(paper, 10.0, 8.0), data)
    long = bf.write_bag(tmp_path / "long", _stalled_run(paper, 10.0, 20.0), data)
    a, b = analyze_bag(short), analyze_bag(long)
    verdict = 10.0 + 5.0                               # 5 s after the last advance (the sample at t = 10 s)
    assert a.t[-1] == pytest.approx(verdict, abs=1.0 / RATE + 1e-9) and b.t[-1] == a.t[-1]
    np.testing.assert_allclose(a.work.totals()["slip_distance"], b.work.totals()["slip_distance"], rtol=1e-12)
    ramp = 0.5 / RATE                                  # the trapezoid's half interval where the sliding starts
    np.testing.assert_allclose(a.work.totals()["slip_distance"], 0.002 * (a.t[-1] - 10.0 - ramp), rtol=1e-9)
    assert any("the robot stalled" in w and "the analysis ends at t = " in w for w in b.warnings)
    whole = analyze_bag(long, AnalysisOptions(end_at_stop=False))
    assert whole.t[-1] == pytest.approx(30.0, abs=1e-9)
    np.testing.assert_allclose(whole.work.totals()["slip_distance"], 0.002 * (20.0 - ramp), rtol=1e-9)
    # a run that never stalls is analysed whole
    moving = analyze_bag(_bag(tmp_path, paper, network_path, 0, name="moving", custom=data))
    assert not any("stalled" in w for w in moving.warnings)


def test_a_finished_run_is_analysed_up_to_the_first_sample_past_the_far_end(tmp_path, paper, network_path):
    """The sim reports /mpc3/finished once s > length; the runner stops there, the nodes run on a while."""
    from dataclasses import replace

    run = bf.constant_speed_run(paper, 0.0, V, rate_hz=RATE)
    extra = np.arange(1, 31) / RATE + run.t[-1]          # 3 s more, carried out of the pipe
    k = np.concatenate([np.arange(len(run)), np.full(extra.size, len(run) - 1)])
    longer = run.subset(k)
    s = np.concatenate([run.s, paper.length + 0.01 + (extra - extra[0]) * V])
    bag = bf.write_bag(tmp_path / "bag", replace(longer, t=np.concatenate([run.t, extra]), s=s),
                       bf.run_custom_data(network_path, 0))
    result = analyze_bag(bag)
    first_past = np.nonzero(s > paper.length)[0][0]
    assert len(result.t) == first_past + 1 and result.data.s[-1] > paper.length
    assert len(analyze_bag(bag, AnalysisOptions(end_at_stop=False)).t) == len(s)


def test_runs_are_told_apart_where_the_stamps_go_back():
    from mpc3_monitor.analysis.bag_reader import run_spans

    stamps = [0.0, 0.1, 0.2, 0.3, 0.0, 0.1, 0.2]
    logs = [1.0, 1.1, 1.2, 1.3, 1.5, 1.6, 1.7]
    first, second = run_spans(stamps, logs)
    assert (first.start, first.end, first.info_until) == (-math.inf, 1.5, 1.3)
    assert (second.start, second.end, second.info_after, second.info_until) == (1.5, math.inf, 1.3, math.inf)
    assert len(run_spans([0.0, 0.2, 0.1, 0.3], [0.0, 0.1, 0.2, 0.3])) == 1    # one step out of order is no new run


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_of_two_runs_is_analysed_run_by_run(tmp_path, paper, network_path, storage):
    """The sim reset (or started again) while the monitor recorded: the stamps start over at 0, the log times go on.
    The last run is analysed by default, with a warning; `--run` picks the other; there is no third."""
    from dataclasses import replace

    fast = bf.constant_speed_run(paper, 0.0, V, rate_hz=RATE)
    slow = bf.constant_speed_run(paper, 0.0, 0.8 * V, rate_hz=RATE)
    k = np.arange(len(fast) // 2)                        # the first run stopped half way
    both = fast.subset(k)
    both = replace(both, **{name: np.concatenate([getattr(both, name), getattr(slow, name)])
                            for name in ("t", "s", "mu", "section", "centre_distance", "omega", "ground_speed",
                                         "sliding", "force", "compression", "position", "velocity",
                                         "motor_speed")})
    logs = np.concatenate([fast.t[k], fast.t[k][-1] + 1.0 + slow.t])
    bag = bf.write_bag(tmp_path / "bag", both, bf.run_custom_data(network_path, 0), storage=storage, log_times=logs)
    last = analyze_bag(bag)
    assert (last.data.run_count, last.data.run_number) == (2, 2) and len(last.t) == len(slow)
    assert "the bag holds 2 runs" in last.warnings[0]
    assert last.params.speed is None and float(np.median(last.speed_ref)) == pytest.approx(0.8 * V, rel=1e-3)
    first = analyze_bag(bag, AnalysisOptions(run=1))
    assert first.data.run_number == 1 and len(first.t) == len(k)
    assert float(np.median(first.speed_ref)) == pytest.approx(V, rel=1e-3)
    with pytest.raises(analyze.AnalysisError, match="no run 3: the bag holds 2 runs"):
        analyze_bag(bag, AnalysisOptions(run=3))


def test_sqlite3_bag_with_wall_clock_log_times(tmp_path, paper, network_path):
    # log times far from sim time (a recorder stamping wall time): /mpc3/progress is mapped through the stamps
    bag = _bag(tmp_path, paper, network_path, 30, storage="sqlite3", log_time_offset=1.7e9 + 0.013,
               progress_stamp=False)
    data = read_bag(bag)
    run = bf.constant_speed_run(paper, math.radians(30), V, rate_hz=RATE)
    np.testing.assert_allclose(data.t, run.t, atol=1e-9)
    np.testing.assert_allclose(data.s, run.s, atol=1e-9)
    assert data.custom["mpc3.drivetrain"] == "ood3"
    result = analyze_bag(bag)
    bends = next(st for st in result.stats if st.label == "bends")
    np.testing.assert_allclose(bends.steady.mean * 1000, KIM[30], atol=0.02)


def test_progress_is_aligned_by_its_own_stamp_not_by_when_it_was_recorded(tmp_path, paper, network_path):
    run = bf.constant_speed_run(paper, math.radians(30), V, rate_hz=RATE)
    late = 1.5 / RATE                                         # received a step and a half after it was sent
    stamped = read_bag(bf.write_bag(tmp_path / "stamped", run, progress_log_delay=late))
    np.testing.assert_allclose(stamped.s, run.s, atol=1e-12)
    # a bag from before the stamp element: the log times put every progress sample a step late or more
    old = read_bag(bf.write_bag(tmp_path / "old", run, progress_stamp=False, progress_log_delay=late))
    assert np.max(np.abs(old.s - run.s)) > 0.5 * V / RATE


def test_standing_start_is_left_out(tmp_path, paper, network_path):
    bag = _bag(tmp_path, paper, network_path, 0, t_before=3.0)
    result = analyze_bag(bag)
    straights = next(st for st in result.stats if st.label == "straights")
    np.testing.assert_allclose(straights.steady.mean, V, rtol=1e-9)
    assert result.traversal.measured_time == pytest.approx((paper.length - 0.2) / V, abs=2.0 / RATE)
    assert not result.running[0]


def test_theory_at_the_measured_mu_and_overrides(tmp_path, paper, network_path):
    # the bag names no orientation: the theory follows the measured mu (30 deg here), with a warning
    custom = {"mpc3.network_config": str(network_path)}
    bag = _bag(tmp_path, paper, network_path, 30, custom=custom)
    result = analyze_bag(bag)
    assert result.params.orientation is None and any("measured" in w for w in result.warnings)
    bends = next(st for st in result.stats if st.label == "bends")
    np.testing.assert_allclose(bends.steady.ape, 0.0, atol=1e-6)
    # --orientation-deg 0 against a run at 30 deg: track A at theory 33.69 but running 35.91
    forced = analyze_bag(bag, AnalysisOptions(orientation_deg=0.0))
    bends0 = next(st for st in forced.stats if st.label == "bends")
    assert bends0.steady.ape[0] == pytest.approx(abs(35.91 - 33.69) / 33.69 * 100, abs=0.1)


def test_several_bags_give_a_comparison(tmp_path, paper, network_path):
    bags = [_bag(tmp_path, paper, network_path, mu, name=f"run_mu{mu}") for mu in (0, 60)]
    out = tmp_path / "cmp"
    assert analyze.main([*map(str, bags), "--out", str(out), "--quiet"]) == 0
    rows = _rows(out / "comparison.csv")
    assert len(rows) == 2 * 2 * 3
    assert {r["bag"] for r in rows} == {"run_mu0", "run_mu60"}
    a60 = next(r for r in rows if r["bag"] == "run_mu60" and r["group"] == "bends" and r["track"] == "track_a")
    assert float(a60["sim_mean_mps"]) * 1000 == pytest.approx(41.96, abs=0.02)
    for name in ("comparison.md", "comparison_speeds.png", "comparison_slip.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "run_mu0" / "sections.csv").is_file() and (out / "run_mu60" / "speeds.png").is_file()


def _fails(args, capsys, *needles):
    assert analyze.main([*map(str, args), "--quiet"]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in err


def test_missing_path(tmp_path, capsys):
    _fails([tmp_path / "nope"], capsys, "nope", "no such file or directory")


def test_empty_bag(tmp_path, capsys):
    _fails([bf.write_empty_bag(tmp_path / "empty")], capsys, "empty bag")


def test_foreign_bags(tmp_path, capsys):
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "notes.txt").write_text("hello")
    _fails([plain], capsys, "plain", "not a rosbag2 bag")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    _fails([broken], capsys, "broken", "not a readable rosbag2 bag")
    text = tmp_path / "data.csv"
    text.write_text("1,2,3\n")
    _fails([text], capsys, "data.csv", "not a readable rosbag2 bag")
    fake = tmp_path / "fake.mcap"
    fake.write_bytes(b"this is no mcap file at all" * 10)
    _fails([fake], capsys, "fake.mcap")


def test_bag_without_the_needed_topics(tmp_path, paper, network_path, capsys):
    bag = _bag(tmp_path, paper, network_path, 0, omit_topics=("/odom", "/mpc3/track_b/contact"))
    _fails([bag], capsys, "lacks the topics", "/odom", "/mpc3/track_b/contact")


def test_bag_without_its_network(tmp_path, paper, network_path, capsys):
    bag = _bag(tmp_path, paper, network_path, 0, custom={"mpc3.orientation_deg": "0.0"})
    _fails([bag], capsys, "--network")
    assert analyze.main([str(bag), "--network", str(network_path), "--quiet", "--no-figures"]) == 0
    _fails([bag, "--network", str(tmp_path / "missing.yaml")], capsys, "missing.yaml", "file not found")


def test_bad_options(tmp_path, capsys):
    _fails([tmp_path, "--speed", "-1"], capsys, "--speed", "must be > 0")
    _fails([tmp_path, "--measured-mu", "--orientation-deg", "30"], capsys, "exclude each other")


def test_cli_process_exits_2_without_traceback(tmp_path):
    from conftest import SOURCE_PATH

    env = dict(os.environ, PYTHONPATH=SOURCE_PATH)
    proc = subprocess.run([sys.executable, "-m", "mpc3_monitor.analyze", str(tmp_path / "none")], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "no such file or directory" in proc.stderr


def test_the_orientation_table_gives_each_sections_roll(tmp_path, paper, network_path):
    # the run rolls +3 deg along the U-bend (section 3) and holds its orientation elsewhere
    run = bf.constant_speed_run(paper, math.radians(30.0), V, rate_hz=RATE)
    start, length = paper.section_starts[3], paper.sections[3].length
    roll = 3.0 * np.clip((run.s - start) / length, 0.0, 1.0)
    run = replace(run, mu=np.radians(30.0 + roll))
    bag = bf.write_bag(tmp_path / "bag", run, bf.run_custom_data(network_path, 30.0))
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--no-figures", "--quiet", "--out", str(out)]) == 0
    rows = _rows(out / "sections.csv")
    # the steady window: the body (L_R = 0.2 m) inside the bend, the settle margin off both ends
    inset = 0.1 + AnalysisOptions().settle_margin
    expected = 3.0 * (length - 2 * inset) / length
    spacing = 3.0 * 2 * (V / RATE) / length       # the window's first and last samples lie up to one step inside
    for track in ("track_a", "track_b", "track_c"):
        assert float(_row(rows, "3 bend", track)["mu_steady_roll_deg"]) == pytest.approx(expected, abs=spacing)
        assert float(_row(rows, "1 bend", track)["mu_steady_roll_deg"]) == pytest.approx(0.0, abs=1e-6)
        assert float(_row(rows, "1 bend", track)["mu_steady_mean_deg"]) == pytest.approx(30.0, abs=1e-6)
    assert float(_row(rows, "3 bend", "track_a")["mu_steady_mean_deg"]) == pytest.approx(31.5, abs=0.05)
    table = (out / "table.md").read_text()
    assert "## Orientation" in table and "| 3 bend | 31.5 | +1.5 |" in table
