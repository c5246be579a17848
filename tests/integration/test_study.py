"""Design studies: the grid file's checks, the expansion into runs with stable ids (mpc3_common.study_grid), each
run's inputs (mpc3_bringup.study), a study interrupted and started again running only what it lacks (a stand-in
`scenario` on a LocalCluster), the report (mpc3_monitor.analysis.study_report), and a real scheduler with two
workers."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import pytest
import yaml

from mpc3_bringup import dask_engine, sweep
from mpc3_bringup import study as st
from mpc3_common.config import ConfigError, config_dir, load_robot
from mpc3_common.config.scenario import load_scenario
from mpc3_common.config.study import StudyConfig, load_study
from mpc3_common.study_grid import expand
from mpc3_monitor.analysis import study_report as sr

REPO = Path(__file__).resolve().parents[2]


def study_file(tmp_path: Path, body: dict) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"study": body}))
    return path


def test_the_shipped_studies_load_and_expand():
    for path in sorted((config_dir() / "studies").glob("*.yaml")):
        runs = expand(load_study(path))
        assert runs and len({r.id for r in runs}) == len(runs), path


@pytest.mark.parametrize(("axes", "key", "words"), [
    ({"drivetrain": ["ood3", "tank"]}, "study.axes.drivetrain[1]", "ood3"),
    ({"orientation_deg": [0.0, 0.0]}, "study.axes.orientation_deg", "distinct"),
    ({"robot": {"module..k": [1]}}, "study.axes.robot", "dotted key"),
    ({"motor_speed": []}, "study.axes.motor_speed", "at least 1"),
    ({"orientation_deg": list(range(100)), "motor_speed": list(range(100))}, "study", "more than the 5000"),
    ({"differential": {"k-ratio": [1.0]}}, "study.axes.differential", "parameter name"),
])
def test_a_bad_study_names_its_key(tmp_path, axes, key, words):
    with pytest.raises(ConfigError) as info:
        load_study(study_file(tmp_path, {"name": "s", "base": "paper_mu0", "axes": axes}))
    text = str(info.value)
    assert f"{key}:" in text and words in text, text


def test_the_grid_expands_with_stable_distinct_ids_and_centred_repeats():
    study = StudyConfig.model_validate({"name": "g", "base": "paper_mu0", "axes": {
        "drivetrain": ["ood3", "rigid"], "orientation_deg": [0.0, 30.0, 60.0],
        "robot": {"module.spring.stiffness": [2800.0, 5600.0]}}, "repeats": {"count": 3, "orientation_step_deg": 0.1}})
    runs = expand(study)
    assert len(runs) == 2 * 3 * 2 * 3 and len({r.id for r in runs}) == len(runs)
    assert [r.id for r in expand(study)] == [r.id for r in runs]                 # the same every time
    assert runs[0].params == {"drivetrain": "ood3", "orientation_deg": 0.0, "robot.module.spring.stiffness": 2800.0,
                              "repeat": 0, "d_mu_deg": -0.1}
    assert [r.params["d_mu_deg"] for r in runs[:3]] == [-0.1, 0.0, 0.1]
    assert all(r.id.startswith("g-") for r in runs)
    # an id depends on the parameters only: the same point in a study with another axis order has the same id
    other = StudyConfig.model_validate({"name": "g", "base": "paper_mu0", "axes": {
        "orientation_deg": [60.0], "drivetrain": ["rigid"], "robot": {"module.spring.stiffness": [5600.0]}},
        "repeats": {"count": 3}})
    assert {r.id for r in expand(other)} <= {r.id for r in runs}


def test_a_runs_inputs_are_the_base_scenario_with_its_parameters(tmp_path):
    study = StudyConfig.model_validate({"name": "g", "base": "paper_mu30", "axes": {
        "drivetrain": ["rigid"], "motor_speed": [6.0], "robot": {"module.spring.stiffness": [2800.0]}},
        "repeats": {"count": 2, "orientation_step_deg": 0.2}, "stop": {"max_sim_time": 20.0}})
    base = st.base_scenarios(study)["paper_mu30"]
    run = expand(study)[0]
    scenario = load_scenario(st.prepare(study, base, run, tmp_path))
    assert scenario.name == run.id and scenario.drivetrain == "rigid"
    assert scenario.orientation_deg == pytest.approx(30.0 - 0.1)
    assert scenario.motor.kind == "constant" and scenario.motor.speed == 6.0
    assert scenario.stop.max_sim_time == 20.0 and scenario.stop.stall_time == base.stop.stall_time
    robot = load_robot(scenario.robot)
    assert robot.module.spring.stiffness == 2800.0
    assert robot.module.spring.pretension == load_robot(config_dir() / "robot.yaml").module.spring.pretension
    bad = StudyConfig.model_validate({"name": "g", "base": "paper_mu30",
                                      "axes": {"robot": {"module.spring.stiffness": [-1.0]}}})
    with pytest.raises(ConfigError) as info:
        st.prepare(bad, base, expand(bad)[0], tmp_path)
    assert "robot.module.spring.stiffness" in str(info.value)


def test_a_run_that_reached_no_bend_has_no_bend_metrics():
    """A robot that fell out of the first straight has analysed rows but none in the bends: its bend metrics are
    missing (-), not zero, and they do not pull an axis's means down."""
    run = expand(StudyConfig.model_validate({"name": "m", "base": "paper_mu0"}))[0]
    fell = sr.RunRecord(run, False, "robot stalled", sections=[
        {"section": "straights", "ape_pct": "", "slip_mean": "", "friction_work_j": "0.3"},
        {"section": "bends", "ape_pct": "", "slip_mean": "", "friction_work_j": "0.0"}])
    drove = sr.RunRecord(run, True, "", sections=[
        {"section": "bends", "ape_pct": "0.5", "slip_mean": "0.01", "friction_work_j": "2.0"},
        {"section": "bends", "ape_pct": "0.7", "slip_mean": "-0.02", "friction_work_j": "1.5"}])
    assert all(math.isnan(fell.metric(name)) for name in sr.METRICS)
    assert drove.metric("friction work (J)") == 3.5 and drove.metric("bend max slip") == 0.02
    assert drove.metric("bend APE (%)") == pytest.approx(0.6)


def test_several_base_scenarios_are_the_grids_first_axis():
    study = StudyConfig.model_validate({"name": "b", "base": ["paper_mu0", "low_friction_mu0"],
                                        "axes": {"drivetrain": ["ood3", "rigid"]}})
    runs = expand(study)
    assert [(r.params["scenario"], r.params["drivetrain"]) for r in runs] == [
        ("paper_mu0", "ood3"), ("paper_mu0", "rigid"), ("low_friction_mu0", "ood3"), ("low_friction_mu0", "rigid")]
    bases = st.base_scenarios(study)
    assert st.run_base(study, bases, runs[2]).name == "low_friction_mu0"
    # a single base is no axis: the ids of the studies written before base lists stay as they were
    single = StudyConfig.model_validate({"name": "b", "base": "paper_mu0", "axes": {"drivetrain": ["ood3"]}})
    assert expand(single)[0].params == {"drivetrain": "ood3"}


def test_the_paper_study_is_the_default_sweep():
    """config/studies/paper.yaml names the same 36 runs as `sweep` with no study (name, family, scenario,
    drivetrain, orientation), so its docs/results.md is the default sweep's."""
    study = load_study(config_dir() / "studies" / "paper.yaml")
    assert study.report == "results"

    def key(job):
        return job.name, job.family, job.scenario, job.drivetrain, job.orientation_deg

    default = sweep.job_matrix(list(sweep.DRIVETRAINS), list(sweep.ORIENTATIONS_DEG), Path("runs"),
                               config_dir() / "scenarios")
    assert sorted(map(key, st.results_jobs(study, expand(study), Path("runs")))) == sorted(map(key, default))


def test_report_results_takes_only_the_paper_sweeps_runs(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_study(study_file(tmp_path, {"name": "r", "base": "paper_mu0", "report": "results",
                                         "axes": {"orientation_deg": [0.0, 15.0]}}))
    assert "one run per base scenario and drivetrain" in str(info.value) and "orientation_deg" in str(info.value)
    other = tmp_path / "elbow.yaml"
    other.write_text(yaml.safe_dump({"scenario": {**yaml.safe_load(
        (config_dir() / "scenarios" / "paper_mu0.yaml").read_text())["scenario"], "name": "elbow",
        "network": "networks/short_radius_elbow.yaml"}}))
    study = load_study(study_file(tmp_path, {"name": "r", "base": [str(other)], "report": "results"}))
    with pytest.raises(ConfigError) as info:
        st.results_jobs(study, expand(study), tmp_path)
    assert "study.base: elbow: report `results` takes the paper sweep's scenarios" in str(info.value)


def test_a_differential_parameter_axis_reaches_the_node_and_a_bad_value_is_refused(tmp_path):
    from mpc3_bringup import scenario as runner

    study = StudyConfig.model_validate({"name": "gears", "base": "paper_mu0",
                                        "axes": {"differential": {"k": [10, 40], "j": [2.0]}}})
    runs = expand(study)
    assert [r.params for r in runs] == [{"differential.k": 10, "differential.j": 2.0},
                                        {"differential.k": 40, "differential.j": 2.0}]
    base = st.base_scenarios(study)["paper_mu0"]
    scenario = load_scenario(st.prepare(study, base, runs[1], tmp_path))
    assert scenario.differential == {"k": 40, "j": 2.0}
    assert runner.differential_parameters(scenario) == {"k": 40.0, "j": 2.0}     # typed as the node declares
    argv = runner.node_commands(scenario, tmp_path / "bag", dict(os.environ))["differential"]
    assert "k:=40.0" in argv and "j:=2.0" in argv and "drivetrain:=ood3" in argv
    for axis, words in (({"k": [0.5]}, ["scenario.differential.k", "0.5 is not in [1, 1000]"]),
                        ({"gear": [3.0]}, ["scenario.differential.gear", "has no parameter 'gear'"]),
                        ({"drivetrain": ["rigid"]}, ["scenario.differential.drivetrain", "own key"])):
        bad = StudyConfig.model_validate({"name": "gears", "base": "paper_mu0", "axes": {"differential": axis}})
        with pytest.raises(ConfigError) as info:
            st.prepare(bad, base, expand(bad)[0], tmp_path)
        assert all(w in str(info.value) for w in words), str(info.value)


FAKE_SCENARIO = """\
#!{python}
# A stand-in for the installed `scenario`: reads the run's scenario file, writes a synthetic bag, fails for rigid.
import argparse, sys
sys.path[:0] = {paths!r}
import bagfactory as bf
from mpc3_common.config import resolve_config_path, load_network
from mpc3_common.config.scenario import load_scenario
from mpc3_common.geometry import PipeNetwork
p = argparse.ArgumentParser()
p.add_argument("scenario"); p.add_argument("--bag"); p.add_argument("--max-sim-time", type=float)
p.add_argument("--no-analysis", action="store_true"); p.add_argument("--quiet", action="store_true")
a = p.parse_args()
sc = load_scenario(a.scenario)
print("ran", sc.name)
if sc.drivetrain == "rigid":
    print("scenario: error: " + sc.name + " failed: robot stalled", file=sys.stderr)
    sys.exit(1)
path = resolve_config_path(sc.network)
net = PipeNetwork.from_config(load_network(path))
bf.write_bag(a.bag, bf.constant_speed_run(net, 0.0, 0.05024, rate_hz=5.0),
             bf.run_custom_data(path, sc.orientation_deg, drivetrain=sc.drivetrain, scenario=sc.name))
"""


@pytest.fixture
def fake_install(tmp_path, monkeypatch) -> Path:
    from conftest import SOURCE_PATH

    prefix = tmp_path / "prefix"
    exe = prefix / "lib" / "mpc3_bringup" / "scenario"
    exe.parent.mkdir(parents=True)
    exe.write_text(FAKE_SCENARIO.format(python=sys.executable,
                                        paths=[str(REPO / "tests" / "integration"), *SOURCE_PATH.split(os.pathsep)]))
    exe.chmod(0o755)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    monkeypatch.setenv(dask_engine.PURPOSE_VAR, "tests")      # the workers' domains: from the tests' range
    return prefix


def test_a_study_started_again_runs_only_what_it_lacks_and_reports_every_run(tmp_path, fake_install, capsys):
    path = study_file(tmp_path, {"name": "demo", "base": "paper_mu0", "axes": {
        "drivetrain": ["ood3", "rigid"], "orientation_deg": [0.0, 30.0]}})
    runs_dir, out = tmp_path / "runs", tmp_path / "docs"
    args = [str(path), "--runs-dir", str(runs_dir), "--out", str(out), "--quiet", "--no-figures"]
    runs = expand(load_study(path))
    # interrupted: one run done before, one with a bag but no outcome (killed while recording)
    first = runs[0]
    assert sweep.main(args) == sweep.EXIT_FAILED                    # the rigid runs fail (a result, not a crash)
    err = capsys.readouterr().err
    assert "4 runs, 0 done already, 4 to run" in err
    for run in runs:
        outcome = json.loads((runs_dir / run.id / sr.OUTCOME).read_text())
        assert outcome["ok"] == (run.params["drivetrain"] == "ood3"), outcome
        assert outcome["worker"].startswith("tcp://") and bool(outcome["sections"]) == outcome["ok"]
    (runs_dir / first.id / sr.OUTCOME).unlink()                     # as if killed before its outcome was written
    assert sweep.main(args) == sweep.EXIT_FAILED
    err = capsys.readouterr().err
    assert "4 runs, 1 done already, 3 to run" in err                # the failed rigid runs have no analysed bag
    assert (runs_dir / first.id / "bag.interrupted-1").exists()     # the earlier bag is kept, not overwritten
    assert "ran " + first.id in (runs_dir / first.id / "scenario.log").read_text()
    md = (out / "studies" / "demo.md").read_text()
    assert "## By drivetrain" in md and "## By orientation_deg" in md
    assert "| drivetrain | runs |" in md and "| orientation_deg | drivetrain | runs |" in md
    assert md.count("| failed |") == 2 and md.count("| the end |") == 2
    assert md.count("`demo-") >= 4 + 2                              # every run, and the failed ones listed
    assert "robot stalled" in md
    rows = (out / "studies" / "demo_sections.csv").read_text().splitlines()
    assert rows[0].startswith("id,drivetrain,orientation_deg,") and len(rows) > 1
    assert {line.split(",")[1] for line in rows[1:]} == {"ood3"}    # only the analysed runs have rows
    import pyarrow.parquet as pq

    table = pq.read_table(out / "studies" / "demo_sections.parquet")
    assert table.num_rows == len(rows) - 1 and table.column_names == rows[0].split(",")
    assert str(table.schema.field("sim_mean_mps").type) == "double" and str(table.schema.field("drivetrain").type) \
        == "string"
    # analyze rebuilds the report from the bags alone: the same rows as the workers sent
    before = {run.id: sr.read_record(runs_dir, run).sections for run in runs}
    from mpc3_monitor import analyze

    assert analyze.main(["--study", str(path), str(runs_dir), "--out", str(tmp_path / "rebuilt"), "--quiet",
                         "--no-figures"]) == 0
    assert {run.id: sr.read_record(runs_dir, run).sections for run in runs} == before
    assert "## By drivetrain" in (tmp_path / "rebuilt" / "demo.md").read_text()
    # the figures: one per axis, linked from its table
    records = [sr.read_record(runs_dir, run) for run in runs]
    sr.write_study_report(load_study(path), records, {}, tmp_path / "figs")
    md = (tmp_path / "figs" / "demo.md").read_text()
    for axis in ("drivetrain", "orientation_deg"):
        assert (tmp_path / "figs" / "figures" / f"demo_{axis}.png").stat().st_size > 10_000
        assert f"](figures/demo_{axis}.png)" in md


def test_a_study_with_report_results_writes_the_sweeps_results_md(tmp_path, fake_install, capsys):
    path = study_file(tmp_path, {"name": "paperlet", "report": "results", "base": ["paper_mu0", "paper_mu30"],
                                 "axes": {"drivetrain": ["ood3", "mrinspect"]}})
    out = tmp_path / "docs"
    assert sweep.main([str(path), "--runs-dir", str(tmp_path / "runs"), "--out", str(out), "--quiet",
                       "--no-figures"]) == sweep.EXIT_OK
    md = (out / "results.md").read_text()
    assert f"- command: `sweep {path} --runs-dir" in md
    assert "## Paper reproduction (3-OOD)" in md and "## Drivetrain comparison" in md
    for name in ("paper_mu0_ood3", "paper_mu30_ood3", "paper_mu0_mrinspect", "paper_mu30_mrinspect"):
        assert name in md, name
    assert not (out / "studies").exists()
    # from the bags alone: analyze writes every run's outcome again, and the sweep then only rewrites results.md
    import shutil

    from mpc3_monitor import analyze

    for outcome in (tmp_path / "runs").glob(f"*/{sr.OUTCOME}"):
        outcome.unlink()
    (out / "results.md").unlink()
    assert analyze.main(["--study", str(path), str(tmp_path / "runs"), "--no-figures"]) == 0
    assert f"`sweep {path} --runs-dir" in capsys.readouterr().out
    shutil.rmtree(tmp_path / "prefix")                # no scenario executable: nothing can run again
    assert sweep.main([str(path), "--runs-dir", str(tmp_path / "runs"), "--out", str(out), "--quiet",
                       "--no-figures"]) == sweep.EXIT_OK
    assert "paper_mu30_mrinspect" in (out / "results.md").read_text()
    # a bag that stayed on another worker's disk: said, and the run listed without its analysis
    shutil.rmtree(next((tmp_path / "runs").glob("*/bag")))
    capsys.readouterr()
    sweep.main([str(path), "--runs-dir", str(tmp_path / "runs"), "--out", str(out), "--quiet", "--no-figures"])
    assert f"runs with an outcome but no bag in {tmp_path / 'runs'}: 1 (" in capsys.readouterr().err


@pytest.mark.ros
def test_a_study_through_a_real_scheduler_and_two_workers(tmp_path, node_env):
    """`dask scheduler` and two `dask worker` processes on localhost, as a user starts them; a 4-run study (2
    orientations x 2 drivetrains, cut to 15 s of sim) sent to them with --scheduler: both workers run runs, and
    every run has its per-section rows."""
    import subprocess

    from distributed import Client

    from conftest import wait_for

    dask_cli = Path(sys.executable).with_name("dask")
    env = {**node_env, dask_engine.PURPOSE_VAR: "tests"}
    scheduler_file = tmp_path / "scheduler.json"
    logs = [(tmp_path / f"{name}.log").open("wb") for name in ("scheduler", "worker1", "worker2")]
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--scheduler-file", str(scheduler_file), "--host",
                               "127.0.0.1", "--port", "0", "--no-dashboard"], env=env, stdout=logs[0],
                              stderr=subprocess.STDOUT, cwd=tmp_path)]
    try:
        wait_for(scheduler_file.is_file, 60.0, what="the scheduler's file")
        procs += [subprocess.Popen([str(dask_cli), "worker", "--scheduler-file", str(scheduler_file), "--nthreads",
                                    "1", "--no-dashboard", "--name", f"w{k}"], env=env, stdout=logs[k],
                                   stderr=subprocess.STDOUT, cwd=tmp_path) for k in (1, 2)]
        with Client(scheduler_file=str(scheduler_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            address = client.scheduler.address
        path = study_file(tmp_path, {"name": "dask_demo", "base": "paper_mu0", "axes": {
            "drivetrain": ["ood3", "mrinspect"], "orientation_deg": [0.0, 60.0]}})
        out = tmp_path / "docs"
        code = sweep.main([str(path), "--scheduler", address, "--runs-dir", str(tmp_path / "runs"), "--out",
                           str(out), "--max-sim-time", "15", "--quiet", "--no-figures"])
        assert code == sweep.EXIT_OK, (tmp_path / "docs" / "studies" / "dask_demo.md").read_text()
        records = [sr.read_record(tmp_path / "runs", run) for run in expand(load_study(path))]
        assert all(r.ok and r.sections for r in records), [(r.run.id, r.error) for r in records]
        workers = {r.worker for r in records}
        assert len(workers) == 2, workers                         # both workers ran runs
        md = (out / "studies" / "dask_demo.md").read_text()
        assert all(f"`{w}`" in md for w in workers) and f"the Dask scheduler at `{address}`" in md
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
        for log in logs:
            log.close()


@pytest.mark.ros
def test_a_differential_parameter_reaches_the_node_in_a_run(tmp_path, node_env):
    """A scenario's `differential` block (what a study's differential axes write) is the node's: with k = 40 the
    bag's run facts say so and the tracks run at half the speed of the shipped k = 20. The servo acts on the input
    shaft, where the tracks' inertia appears divided by (k / j)^2, so its gains go with k: a quarter of the
    shipped ones keep the loop as it is (with the shipped gains the loop is four times stiffer and the robot
    falls)."""
    from rosbags.rosbag2 import Reader

    from conftest import write_level_pipe
    from mpc3_bringup.scenario import run_scenario
    from mpc3_common import interfaces as api
    from mpc3_common.config.scenario import ScenarioConfig
    from mpc3_differential.params import SPEC
    from mpc3_monitor.analysis import AnalysisOptions, analyze_bags
    from mpc3_monitor.analysis.tables import section_rows

    gains = ("servo_kp", "servo_ki", "servo_kii")
    network = write_level_pipe(tmp_path / "level.yaml", 1.2, name="level_gears")
    scenario = ScenarioConfig.model_validate({
        "name": "gears", "network": str(network), "motor": {"kind": "constant", "speed": 12.566370614359172},
        "differential": {"k": 2.0 * SPEC["k"].default, **{g: SPEC[g].default / 4.0 for g in gains}},
        "stop": {"max_sim_time": 8.0, "max_wall_time": 300.0}})
    result = run_scenario(scenario, tmp_path / "bag", tmp_path / "logs", env=node_env, progress=False)
    with Reader(result.bag) as reader:
        custom = dict(reader.storage.metadata.custom or {})
    assert custom.get(api.BAG_GEAR_K) == "40" and custom.get(api.BAG_GEAR_J) == "2", custom
    report = analyze_bags([result.bag], tmp_path / "analysis", AnalysisOptions(figures=False))
    speeds = [row["sim_mean_mps"] for row in section_rows(report.bags[0]) if row["section"] == "straights"]
    assert len(speeds) == 3, speeds
    # 120 rpm through k = 40 and j = 2 on 80 mm sprockets: 25.13 mm/s (50.27 at the shipped k = 20)
    assert all(abs(v - 0.025133) < 0.0005 for v in speeds), speeds


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(st, "SCHEDULER_TIMEOUT", 2.0)
    path = study_file(tmp_path, {"name": "lost", "base": "paper_mu0", "axes": {"drivetrain": ["ood3"]}})
    code = sweep.main([str(path), "--scheduler", "tcp://127.0.0.1:9", "--runs-dir", str(tmp_path / "runs"),
                       "--out", str(tmp_path / "docs"), "--quiet"])
    assert code == sweep.EXIT_USAGE
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
