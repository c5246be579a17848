"""The sweep (mpc3_bringup.sweep): job matrix, domain ids, argument parsing, failure reporting, and (slow) a real
quick sweep of one scenario."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO
from mpc3_bringup import sweep
from mpc3_common.config import config_dir

SCENARIOS = config_dir() / "scenarios"


def _jobs(tmp_path: Path, **kwargs) -> list[sweep.Job]:
    args = {"drivetrains": sweep.DRIVETRAINS, "orientations": sweep.ORIENTATIONS_DEG, "runs_dir": tmp_path,
            "scenario_dir": SCENARIOS, **kwargs}
    return sweep.job_matrix(**args)


def test_default_matrix_covers_every_drivetrain_orientation_and_the_low_friction_scenario(tmp_path):
    jobs = _jobs(tmp_path)
    assert len(jobs) == 4 * 3 + 4 + 4 * len(sweep.OBSTACLE_SCENARIOS)
    obstacles = [(j.scenario, j.drivetrain, j.orientation_deg) for j in jobs if j.family == "obstacles"]
    assert sorted(obstacles) == sorted((sc, d, 60.0 if sc in ("weld_bead_mu60", "deposit_between_tracks") else 0.0)
                                       for sc in sweep.OBSTACLE_SCENARIOS for d in sweep.DRIVETRAINS)
    assert all((SCENARIOS / f"{sc}.yaml").is_file() for sc in sweep.OBSTACLE_SCENARIOS)
    paper = [(j.drivetrain, j.orientation_deg) for j in jobs if j.family == "paper"]
    assert sorted(paper) == sorted((d, mu) for d in sweep.DRIVETRAINS for mu in (0.0, 30.0, 60.0))
    low = [j for j in jobs if j.family == "low_friction"]
    assert [j.drivetrain for j in low] == list(sweep.DRIVETRAINS)
    assert all(j.scenario == "low_friction_mu0" and j.orientation_deg == 0.0 for j in low)
    assert (SCENARIOS / "low_friction_mu0.yaml").is_file()
    for j in jobs:
        if j.family == "paper":
            assert j.scenario == f"paper_mu{j.orientation_deg:g}" and not j.orientation_override
    assert len({j.name for j in jobs}) == len(jobs)
    assert all(j.bag == tmp_path / j.name and j.log.parent == tmp_path / "logs" for j in jobs)


def test_a_run_gets_a_domain_of_its_own_while_it_runs(tmp_path, monkeypatch):
    import threading

    env = sweep.job_env({"ROS_LOCALHOST_ONLY": "1", "PATH": "/bin"}, 43)
    assert env["ROS_DOMAIN_ID"] == "43" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in env and env["PATH"] == "/bin"
    # runs that overlap in time never share a domain; the runs take turns on len(domains) of them
    lock, running, seen = threading.Lock(), {}, []
    started = threading.Barrier(2)

    def fake_run(job, argv, env, timeout):
        domain = env["ROS_DOMAIN_ID"]
        with lock:
            assert domain not in running.values(), (job.name, domain, running)
            running[job.name] = domain
            seen.append(domain)
        if job.index < 2:
            started.wait(10.0)                       # the first two runs are running at the same time
        with lock:
            del running[job.name]
        return sweep.JobOutcome(job, 0, 0.0, "")

    monkeypatch.setattr(sweep, "run_job", fake_run)
    jobs = _jobs(tmp_path)
    outcomes = sweep.run_jobs(jobs, lambda job: ["x"], {}, [60, 61], progress=False)
    assert [o.job for o in outcomes] == jobs and set(seen) == {"60", "61"} and len(seen) == len(jobs)


def test_an_orientation_without_its_own_scenario_overrides_paper_mu0(tmp_path):
    (job,) = _jobs(tmp_path, drivetrains=["rigid"], orientations=[45.0], low_friction=False, obstacles=False)
    assert job.scenario == "paper_mu0" and job.orientation_override and job.name == "paper_mu45_rigid"
    argv = sweep.scenario_argv("/x/scenario", job, 6.0)
    assert argv[:2] == ["/x/scenario", "paper_mu0"]
    assert argv[argv.index("--orientation-deg") + 1] == "45"
    assert argv[argv.index("--drivetrain") + 1] == "rigid"
    assert argv[argv.index("--bag") + 1] == str(job.bag)
    assert argv[argv.index("--max-sim-time") + 1] == "6"
    assert "--no-analysis" in argv and "--quiet" in argv
    (plain,) = _jobs(tmp_path, drivetrains=["ood3"], orientations=[30.0], low_friction=False, obstacles=False)
    argv = sweep.scenario_argv("scenario", plain, None)
    assert "--orientation-deg" not in argv and "--max-sim-time" not in argv and argv[1] == "paper_mu30"


def test_argument_parsing():
    p = sweep.build_parser()
    a = p.parse_args([])
    assert a.drivetrains == list(sweep.DRIVETRAINS) and a.orientations == [0.0, 30.0, 60.0] and a.jobs == 2
    assert a.low_friction and a.figures and a.out == Path("docs") and a.runs_dir is None and not a.quick
    a = p.parse_args(["--drivetrains", "ood3, predefined", "--orientations", "0,45", "--jobs", "3",
                      "--no-low-friction", "--no-obstacles", "--quick", "--max-sim-time", "2.5"])
    assert a.drivetrains == ["ood3", "predefined"] and a.orientations == [0.0, 45.0] and a.jobs == 3
    assert not a.low_friction and a.quick and a.max_sim_time == 2.5
    for bad in (["--drivetrains", "tank"], ["--drivetrains", "ood3,ood3"], ["--orientations", "x"],
                ["--orientations", "400"], ["--jobs", "0"], ["--max-sim-time", "-1"], ["--drivetrains", ""]):
        with pytest.raises(SystemExit) as exc:
            p.parse_args(bad)
        assert exc.value.code == 2


def test_failing_and_passing_jobs_are_told_apart(tmp_path):
    jobs = _jobs(tmp_path, drivetrains=["ood3", "rigid"], orientations=[0.0], low_friction=False, obstacles=False)
    script = {"ood3": "print('fine')", "rigid": "import sys; print('error: robot stalled at s = 1.2 m'); sys.exit(1)"}
    outcomes = sweep.run_jobs(jobs, lambda j: [sys.executable, "-c", script[j.drivetrain]], dict(os.environ),
                              [60, 61], progress=False)
    assert [o.job.name for o in outcomes] == [j.name for j in jobs]
    ok, bad = outcomes
    assert ok.ok and ok.error == "" and "fine" in ok.job.log.read_text()
    assert not bad.ok and bad.returncode == 1
    assert bad.error == "exit code 1: error: robot stalled at s = 1.2 m"
    runs = sweep.analyse_outcomes(outcomes, tmp_path / "analysis", figures=False)
    assert [r.analysis_error for r in runs] == ["no bag", "no bag"] and all(r.result is None for r in runs)
    assert runs[1].facts.log == bad.job.log and not runs[1].facts.ok


def test_a_run_past_its_timeout_is_killed_and_reported(tmp_path):
    (job,) = _jobs(tmp_path, drivetrains=["ood3"], orientations=[0.0], low_friction=False, obstacles=False)
    out = sweep.run_job(job, [sys.executable, "-c", "import time; time.sleep(30)"], dict(os.environ), timeout=0.5)
    assert not out.ok and "longer than 0.5 s" in out.error


FAKE_SCENARIO = """\
#!{python}
# A stand-in for the installed `scenario` executable: writes a synthetic bag, or fails for the rigid drivetrain.
import argparse, math, os, sys
sys.path[:0] = {paths!r}   # the source tree and bagfactory, as an installed executable would find its packages
import bagfactory as bf
from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
p = argparse.ArgumentParser()
p.add_argument("scenario"); p.add_argument("--drivetrain"); p.add_argument("--bag")
p.add_argument("--orientation-deg", type=float); p.add_argument("--max-sim-time", type=float)
p.add_argument("--no-analysis", action="store_true"); p.add_argument("--quiet", action="store_true")
a = p.parse_args()
print("domain", os.environ["ROS_DOMAIN_ID"], os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], "max", a.max_sim_time)
if a.drivetrain == "rigid":
    print("scenario: error: paper_mu0_rigid failed: robot stalled", file=sys.stderr)
    sys.exit(1)
path = config_dir() / "networks" / "paper.yaml"
net = PipeNetwork.from_config(load_network(path))
run = bf.constant_speed_run(net, 0.0, 0.05024, rate_hz=5.0)
if a.drivetrain == "predefined":  # stalls half way: a bag, and a failed run
    run = run.subset(run.s < net.length / 2)
bf.write_bag(a.bag, run, bf.run_custom_data(path, 0.0, drivetrain=a.drivetrain, scenario=a.scenario))
if a.drivetrain == "predefined":
    print("scenario: error: paper_mu0 failed: robot stalled", file=sys.stderr)
    sys.exit(1)
"""


@pytest.fixture
def fake_install(tmp_path, monkeypatch) -> Path:
    prefix = tmp_path / "prefix"
    exe = prefix / "lib" / "mpc3_bringup" / "scenario"
    exe.parent.mkdir(parents=True)
    from conftest import SOURCE_PATH

    paths = [str(REPO / "tests" / "integration"), *SOURCE_PATH.split(os.pathsep)]
    exe.write_text(FAKE_SCENARIO.format(python=sys.executable, paths=paths))
    exe.chmod(0o755)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    return prefix


def test_main_runs_the_matrix_reports_the_failure_and_writes_results(tmp_path, fake_install, capsys):
    runs_dir, out = tmp_path / "runs", tmp_path / "docs"
    code = sweep.main(["--drivetrains", "ood3,rigid,predefined", "--orientations", "0", "--no-low-friction",
                       "--no-obstacles", "--quick",
                       "--runs-dir", str(runs_dir), "--out", str(out), "--quiet", "--no-figures",
                       "--domain-base", "60"])
    assert code == sweep.EXIT_FAILED
    err = capsys.readouterr().err
    assert ("paper_mu0_rigid: exit code 1: scenario: error: paper_mu0_rigid failed: robot stalled; log: "
            f"{runs_dir / 'logs'}") in err
    ok_log = (runs_dir / "logs" / "paper_mu0_ood3.log").read_text()
    assert re.search(f"domain 6[01] LOCALHOST max {sweep.QUICK_SIM_TIME}", ok_log), ok_log
    for name in ("paper_mu0_rigid", "paper_mu0_predefined"):     # --jobs 2: the runs take turns on 60 and 61
        assert re.search("domain 6[01] LOCALHOST", (runs_dir / "logs" / f"{name}.log").read_text())
    md = (out / "results.md").read_text()
    assert "- runs: 1 of 3 ran and were analysed" in md
    stalled = next(ln for ln in md.splitlines() if ln.startswith("| paper_mu0_predefined |"))
    assert "FAILED: exit code 1: scenario: error: paper_mu0 failed: robot stalled; bag analysed" in stalled
    assert "Runs that did not reach the end: `paper_mu0_predefined`." in md
    # it got into the elbow before it stalled; its design orientation is the scenario file's
    assert "- `predefined` (bend speeds computed for mu = 0 deg): bend APE 0.00% at mu = 0 deg." in md
    assert "FAILED: exit code 1: scenario: error: paper_mu0_rigid failed: robot stalled" in md
    assert "paper_mu0_rigid.log" in md
    assert "- command: `sweep --drivetrains ood3,rigid" in md and "sim time limited to 6 s" in md
    assert "### mu = 0 deg" in md
    assert "Runs failed or not analysed (see the run table): `paper_mu0_rigid`, `paper_mu0_predefined`." in md
    assert (runs_dir / "analysis" / "paper_mu0_ood3" / "sections.csv").is_file()


def test_main_refuses_an_existing_bag_and_a_missing_executable(tmp_path, fake_install, monkeypatch, capsys):
    runs_dir = tmp_path / "runs"
    (runs_dir / "paper_mu0_ood3").mkdir(parents=True)
    args = ["--drivetrains", "ood3", "--orientations", "0", "--no-low-friction", "--no-obstacles", "--runs-dir",
            str(runs_dir),
            "--out", str(tmp_path / "docs"), "--quiet"]
    assert sweep.main(args) == sweep.EXIT_USAGE
    assert "bag exists already" in capsys.readouterr().err
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nothing"))
    args[args.index(str(runs_dir))] = str(tmp_path / "runs2")
    assert sweep.main(args) == sweep.EXIT_USAGE
    assert "no executable 'scenario'" in capsys.readouterr().err
    assert sweep.main([*args, "--domain-base", "101", "--drivetrains", "ood3,rigid"]) == sweep.EXIT_USAGE
    assert "allowed 0..101" in capsys.readouterr().err
    assert not (tmp_path / "docs").exists()


@pytest.mark.slow
@pytest.mark.ros
def test_quick_sweep_of_one_scenario_end_to_end(tmp_path, node_env, ros_domain):
    runs_dir, out = tmp_path / "runs", tmp_path / "docs"
    cmd = [sys.executable, "-m", "mpc3_bringup.sweep", "--drivetrains", "ood3", "--orientations", "0",
           "--no-low-friction", "--no-obstacles", "--quick", "--jobs", "1", "--runs-dir", str(runs_dir),
           "--out", str(out),
           "--domain-base", str(ros_domain), "--quiet", "--run-timeout", "240"]
    proc = subprocess.run(cmd, env=node_env, capture_output=True, text=True, timeout=420, cwd=tmp_path)
    log = runs_dir / "logs" / "paper_mu0_ood3.log"
    assert proc.returncode == 0, f"{proc.stdout}\n{proc.stderr}\n{log.read_text() if log.is_file() else ''}"
    assert (runs_dir / "paper_mu0_ood3" / "metadata.yaml").is_file()
    md = (out / "results.md").read_text()
    assert "- runs: 1 of 1 ran and were analysed" in md and "| paper_mu0_ood3 | paper_mu0 | ood3 | 0 | ok |" in md
    assert "### mu = 0 deg" in md and "| straights | A |" in md
    assert (out / "figures" / "paper_mu0_ood3_speeds.png").is_file()
