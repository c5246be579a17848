"""`sweep STUDY`: a study's runs (mpc3_common.study_grid) with their inputs written beside their bags, run on Dask
(mpc3_bringup.dask_engine), their outcomes recorded, and the report written (mpc3_monitor.analysis.study_report).

A run's id comes from its parameters alone, so a study that is interrupted and started again runs only the runs
that have no analysed bag yet (an `<runs-dir>/<id>/outcome.json` with its per-section rows).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from mpc3_common.config import resolve_config_path
from mpc3_common.config.overrides import robot_with_overrides
from mpc3_common.config.scenario import ScenarioConfig, load_scenario
from mpc3_common.config.study import StudyConfig
from mpc3_common.study_grid import StudyRun, expand
from mpc3_monitor.analysis.study_report import is_done, read_record, write_outcome, write_study_report

SCHEDULER_TIMEOUT = 30.0   # s, to reach a --scheduler


def base_scenarios(study: StudyConfig) -> dict[str, ScenarioConfig]:
    """Each base scenario of the study by the name the study gives it."""
    from .scenario import scenario_path

    return {name: load_scenario(scenario_path(name)) for name in study.bases}


def run_base(study: StudyConfig, bases: Mapping[str, ScenarioConfig], run: StudyRun) -> ScenarioConfig:
    return bases[run.params.get("scenario", study.bases[0])]


def run_scenario_config(study: StudyConfig, base: ScenarioConfig, run: StudyRun, robot_file: Path | None
                        ) -> ScenarioConfig:
    """The base scenario with the run's parameters (and the study's stop conditions) in place."""
    p = run.params
    data = base.model_dump()
    data.update(name=run.id, description=f"study {study.name}: {run.label}",
                drivetrain=p.get("drivetrain", base.drivetrain),
                orientation_deg=(p.get("orientation_deg", base.orientation_deg) + p.get("d_mu_deg", 0.0)) % 360.0,
                network=str(resolve_config_path(p.get("network", base.network))),
                robot=str(robot_file if robot_file is not None else resolve_config_path(base.robot)))
    if "motor_speed" in p:
        data["motor"] = {"kind": "constant", "speed": float(p["motor_speed"])}
    data["differential"].update({k.removeprefix("differential."): v for k, v in p.items()
                                 if k.startswith("differential.")})
    data["stop"].update({k: v for k, v in study.stop.model_dump().items() if v is not None})
    return ScenarioConfig.model_validate(data)


def prepare(study: StudyConfig, base: ScenarioConfig, run: StudyRun, runs_dir: Path) -> Path:
    """Write the run's inputs (scenario.yaml, and robot.yaml when a robot key is swept) into <runs-dir>/<id>/inputs
    and return the scenario file; ConfigError when an override does not validate (a robot key, or a differential
    parameter the node's table refuses)."""
    from .scenario import differential_parameters

    inputs = runs_dir / run.id / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    overrides = {k.removeprefix("robot."): v for k, v in run.params.items() if k.startswith("robot.")}
    robot_file = None
    if overrides:
        _, doc = robot_with_overrides(resolve_config_path(base.robot), overrides)
        robot_file = inputs / "robot.yaml"
        robot_file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    scenario = run_scenario_config(study, base, run, robot_file)
    differential_parameters(scenario, f"{study.name}: run {run.id} ({run.label})")
    path = inputs / "scenario.yaml"
    path.write_text(yaml.safe_dump({"scenario": scenario.model_dump(mode="json")}, sort_keys=False),
                    encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------- running
def study_jobs(study: StudyConfig, runs: Sequence[StudyRun], runs_dir: Path) -> tuple[list[Any], dict[str, dict]]:
    """(a sweep Job per run that is not done yet, each job's inputs: absolute path -> text), the inputs written
    here too (ConfigError for an override that does not validate, before anything runs)."""
    from .sweep import Job

    bases = base_scenarios(study)
    jobs, inputs = [], {}
    for run in runs:
        if is_done(runs_dir, run):
            continue
        base = run_base(study, bases, run)
        scenario = prepare(study, base, run, runs_dir)
        jobs.append(Job(len(jobs), run.id, "study", str(scenario), run.params.get("drivetrain", base.drivetrain),
                        float(run.params.get("orientation_deg", base.orientation_deg)), False,
                        runs_dir / run.id / "bag", runs_dir / run.id / "scenario.log"))
        inputs[run.id] = {str(p): p.read_text(encoding="utf-8") for p in sorted(scenario.parent.iterdir())}
    return jobs, inputs


def record_result(runs_dir: Path, result: Any) -> None:
    """<runs-dir>/<id>/outcome.json from a dask_engine.TaskResult."""
    write_outcome(runs_dir / result.name, result.ok, result.error, result.wall_time, result.worker, result.sections,
                  result.summary)


def set_aside(bag: Path) -> Path | None:
    """An interrupted run's bag (the run is not done, yet its bag exists) moves to bag.interrupted-<n>: recorded
    data is never deleted, and the run records again."""
    if not bag.exists():
        return None
    n = 1
    while bag.with_name(f"bag.interrupted-{n}").exists():
        n += 1
    return bag.rename(bag.with_name(f"bag.interrupted-{n}"))


# ---------------------------------------------------------------------------------------------- report: results
def results_jobs(study: StudyConfig, runs: Sequence[StudyRun], runs_dir: Path, file: str = "study") -> list[Any]:
    """A sweep Job per run for the results report (report: results): named `<base scenario>_<drivetrain>` as the
    default sweep names its runs, in the family of its base scenario; ConfigError for a base scenario that is
    none of the paper sweep's."""
    from mpc3_common.config import ConfigError

    from .sweep import Job, scenario_family

    bases = base_scenarios(study)
    jobs = []
    for run in runs:
        base = run_base(study, bases, run)
        family = scenario_family(base)
        if family is None:
            raise ConfigError.single(file, "study.base", f"{base.name}: report `results` takes the paper "
                                     "sweep's scenarios (the paper network, the low-friction one, the obstacles)")
        drivetrain = run.params.get("drivetrain", base.drivetrain)
        name = f"{base.name}_{drivetrain}"
        jobs.append(Job(len(jobs), name, family, base.name, drivetrain, base.orientation_deg, False,
                        runs_dir / run.id / "bag", runs_dir / run.id / "scenario.log"))
    return jobs


def write_results_report(runs: Sequence[StudyRun], jobs: Sequence[Any], runs_dir: Path, facts: Any, out: Path,
                         figures: bool) -> Path:
    """<out>/results.md from the study's bags (on this machine: the runs folder is local or shared), as the
    default sweep writes it; `jobs`: results_jobs of the runs."""
    import sys

    from mpc3_monitor.analysis.study_report import read_outcome

    from .results_report import write_results
    from .sweep import JobOutcome, analyse_outcomes, design_orientation_of, write_comparison

    outcomes, elsewhere = [], []
    for run, job in zip(runs, jobs, strict=True):
        outcome = read_outcome(runs_dir, run)
        if outcome is not None and not job.bag.exists():
            elsewhere.append(job.name)
        outcome = outcome or {"ok": False, "error": "not run"}
        ok = bool(outcome.get("ok"))
        outcomes.append(JobOutcome(job, 0 if ok else 1, float(outcome.get("wall_time_s", float("nan"))),
                                   "" if ok else str(outcome.get("error", ""))))
    if elsewhere:
        print(f"sweep: warning: runs with an outcome but no bag in {runs_dir}: {len(elsewhere)} (recorded on a "
              f"worker whose runs folder this machine does not share?); results.md lists them without analysis: "
              f"{', '.join(elsewhere[:4])}{' ...' if len(elsewhere) > 4 else ''}", file=sys.stderr)
    analysed = analyse_outcomes(outcomes, runs_dir / "analysis", figures, design_orientation_of)
    write_comparison(analysed, runs_dir / "analysis", figures)
    return write_results(analysed, facts, out, figures=figures).markdown


def _shown(path: Path) -> Path:
    """`path` relative to the working directory when it lies below it."""
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path


def study_main(args: Any, argv: Sequence[str]) -> int:
    """`sweep STUDY`: run what the study still lacks on a Dask cluster (a LocalCluster of --jobs workers, or the one
    at --scheduler), then write its report from every run's outcome."""
    import datetime as dt
    import shlex
    import sys

    from distributed import Client

    from mpc3_common.config.study import load_study, study_file

    from .dask_engine import local_cluster, run_on_cluster
    from .sweep import EXIT_FAILED, EXIT_OK, EXIT_USAGE, git_revision, machine_description

    path = study_file(args.study)
    study = load_study(path)
    runs = expand(study)
    runs_dir = (args.runs_dir or Path("runs") / f"study-{study.name}").resolve()
    # report `results`: its bases are the paper sweep's (checked before anything runs)
    report_jobs = results_jobs(study, runs, runs_dir, str(path)) if study.report == "results" else []
    jobs, inputs = study_jobs(study, runs, runs_dir)
    print(f"study {study.name}: {len(runs)} runs, {len(runs) - len(jobs)} done already, {len(jobs)} to run; "
          f"in {runs_dir}", file=sys.stderr)
    if jobs:
        at_once = min(args.jobs, len(jobs))
        cluster = None if args.scheduler else local_cluster(at_once)
        try:
            try:
                client = Client(args.scheduler or cluster, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                print(f"sweep: error: --scheduler {args.scheduler}: cannot reach the Dask scheduler: {exc}",
                      file=sys.stderr)
                return EXIT_USAGE
            with client:
                limit = [] if args.max_sim_time is None else ["--max-sim-time", f"{args.max_sim_time:g}"]
                # report `results` draws its figures on the client, from its own analysis of the bags
                worker_figures = args.figures and study.report == "study"
                for result in run_on_cluster(client, jobs, inputs, limit, args.run_timeout, worker_figures,
                                             progress=not args.quiet):
                    record_result(runs_dir, result)
        finally:
            if cluster is not None:
                cluster.close()
    records = [read_record(runs_dir, run) for run in runs]
    command = shlex.join(['sweep', *argv])
    revision, date = git_revision(Path.cwd()), dt.datetime.now().astimezone().isoformat(timespec="seconds")
    if study.report == "results":
        from .results_report import SweepFacts

        md = write_results_report(runs, report_jobs, runs_dir, SweepFacts(
            command=command, revision=revision, date=date, machine=machine_description(),
            runs_dir=str(_shown(runs_dir)), max_sim_time=args.max_sim_time or study.stop.max_sim_time),
            args.out, args.figures)
    else:
        facts = {"command": f"`{command}`", "git revision": f"`{revision}`", "date": date,
                 "machine": machine_description(), "bags and logs": f"`{_shown(runs_dir)}`"}
        if jobs:
            facts["engine of the runs this call made"] = (
                f"the Dask scheduler at `{args.scheduler}`" if args.scheduler
                else f"a Dask LocalCluster of {at_once} workers")
        md, *_ = write_study_report(study, records, facts, args.out / "studies", figures=args.figures)
    failed = [r for r in records if not r.ok]
    print(f"study {study.name}: {len(records) - len(failed)} of {len(records)} runs ok; wrote {md}")
    return EXIT_FAILED if failed else EXIT_OK
