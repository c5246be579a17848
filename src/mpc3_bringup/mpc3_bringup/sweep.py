"""The sweep: every drivetrain at every orientation on the paper network, on the low-friction one and over the
obstacles, then docs/results.md generated from the bags.

    ros2 run mpc3_bringup sweep [--drivetrains ood3,rigid,mrinspect,predefined] [--orientations 0,30,60]
                                [--jobs 2] [--runs-dir runs/sweep-<date>] [--out docs] [--quick]

Each run is the installed `scenario` executable in a subprocess with a ROS_DOMAIN_ID no other run holds while it
runs (one per run at once: domain base .. base + jobs - 1) and localhost discovery, so parallel runs never see each
other. The ids are locked from the sweep's range (mpc3_common.domains) for the sweep's lifetime unless
--domain-base names them.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import queue
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from mpc3_common import interfaces as api
from mpc3_common.cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, ArgumentParser, cli_main
from mpc3_common.cli_types import positive_float, positive_int
from mpc3_common.config.scenario import ScenarioConfig
from mpc3_common.domains import MAX_DOMAIN_ID, RANGES, DomainsBusyError, claim_domains

from .results_report import (
    LOW_FRICTION_FAMILY,
    OBSTACLE_FAMILY,
    PAPER_FAMILY,
    REPRODUCTION_DRIVETRAIN,
    ReportRun,
    RunFacts,
    SweepFacts,
)

DRIVETRAINS = api.DRIVETRAINS
ORIENTATIONS_DEG = (0.0, 30.0, 60.0)
LOW_FRICTION_SCENARIO = "low_friction_mu0"
# wall features: the paper network with weld beads or a deposit, a level reducer (config/networks/)
OBSTACLE_SCENARIOS = ("weld_bead_mu0", "weld_bead_mu60", "deposit_under_track", "deposit_between_tracks",
                      "reducer_mu0")
PAPER_NETWORK = "networks/paper.yaml"
QUICK_SIM_TIME = 6.0  # s, --quick


def scenario_family(scenario: ScenarioConfig) -> str | None:
    """The results report's family of a scenario: the low-friction one, an obstacle scenario, another on the
    paper network (a paper run), or None (not a run of the paper sweep)."""
    from mpc3_common.config import resolve_config_path

    if scenario.name == LOW_FRICTION_SCENARIO:
        return LOW_FRICTION_FAMILY
    if scenario.name in OBSTACLE_SCENARIOS:
        return OBSTACLE_FAMILY
    if resolve_config_path(scenario.network) == resolve_config_path(PAPER_NETWORK):
        return PAPER_FAMILY
    return None


@dataclass(frozen=True)
class Job:
    index: int
    name: str  # unique: the bag's directory name
    family: str
    scenario: str  # scenario name (config/scenarios/<name>.yaml)
    drivetrain: str
    orientation_deg: float
    orientation_override: bool  # pass --orientation-deg (no scenario file for this orientation)
    bag: Path
    log: Path


@dataclass(frozen=True)
class JobOutcome:
    job: Job
    returncode: int
    wall_time: float  # s
    error: str  # last error line of the log when returncode != 0

    @property
    def ok(self) -> bool:
        return self.returncode == 0


def _scenario_for(mu: float, scenario_dir: Path) -> tuple[str, bool]:
    """The paper scenario of orientation mu (deg): its own file if there is one, else paper_mu0 overridden."""
    name = f"paper_mu{mu:g}"
    return (name, False) if (scenario_dir / f"{name}.yaml").is_file() else ("paper_mu0", True)


def _orientation_of(scenario: str, scenario_dir: Path) -> float:
    from mpc3_common.config.scenario import load_scenario

    return load_scenario(scenario_dir / f"{scenario}.yaml").orientation_deg


def job_matrix(drivetrains: Sequence[str], orientations: Sequence[float], runs_dir: Path, scenario_dir: Path,
               low_friction: bool = True, obstacles: bool = True) -> list[Job]:
    """Paper network: every drivetrain at every orientation; then the low-friction scenario per drivetrain; then
    each obstacle scenario (OBSTACLE_SCENARIOS, at its own orientation) per drivetrain."""
    specs: list[tuple[str, str, str, float, bool]] = []
    for drivetrain in drivetrains:
        for mu in orientations:
            scenario, override = _scenario_for(mu, scenario_dir)
            specs.append((f"paper_mu{mu:g}_{drivetrain}", PAPER_FAMILY, scenario, drivetrain, mu, override))
    if low_friction:
        for drivetrain in drivetrains:
            specs.append((f"{LOW_FRICTION_SCENARIO}_{drivetrain}", LOW_FRICTION_FAMILY, LOW_FRICTION_SCENARIO,
                          drivetrain, 0.0, False))
    if obstacles:
        for scenario in OBSTACLE_SCENARIOS:
            mu = _orientation_of(scenario, scenario_dir)
            for drivetrain in drivetrains:
                specs.append((f"{scenario}_{drivetrain}", OBSTACLE_FAMILY, scenario, drivetrain, mu, False))
    jobs = []
    for i, (name, family, scenario, drivetrain, mu, override) in enumerate(specs):
        jobs.append(Job(i, name, family, scenario, drivetrain, float(mu), override,
                        runs_dir / name, runs_dir / "logs" / f"{name}.log"))
    return jobs


def scenario_argv(executable: Path | str, job: Job, max_sim_time: float | None) -> list[str]:
    argv = [str(executable), job.scenario, "--drivetrain", job.drivetrain, "--bag", str(job.bag),
            "--no-analysis", "--quiet"]
    if job.orientation_override:
        argv += ["--orientation-deg", f"{job.orientation_deg:g}"]
    if max_sim_time is not None:
        argv += ["--max-sim-time", f"{max_sim_time:g}"]
    return argv


def job_env(base: Mapping[str, str], domain_id: int) -> dict[str, str]:
    """A run's environment: its own ROS domain, discovery on this host only."""
    env = dict(base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def last_error_line(log: Path) -> str:
    """The runner's `scenario: error: ...` line of a log, else its last non-empty line."""
    try:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return "no log"
    errors = [ln for ln in lines if ln.startswith("scenario: error:")]
    return (errors[-1] if errors else lines[-1] if lines else "no output")[:300]


def run_job(job: Job, argv: Sequence[str], env: Mapping[str, str], timeout: float | None = None) -> JobOutcome:
    """One run as a subprocess; its stdout and stderr go to job.log. Never raises for a failing run."""
    job.log.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with job.log.open("wb") as log:
        log.write(("$ " + shlex.join(argv) + f"\n# ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID')}\n").encode())
        log.flush()
        try:
            proc = subprocess.run(list(argv), env=dict(env), stdout=log, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, timeout=timeout, check=False)
            code = proc.returncode
        except subprocess.TimeoutExpired:
            log.write(f"\nerror: the run took longer than {timeout} s and was killed\n".encode())
            code = -9
        except OSError as exc:
            log.write(f"\nerror: cannot start {argv[0]}: {exc}\n".encode())
            code = 127
    wall = time.monotonic() - start
    return JobOutcome(job, code, wall, "" if code == 0 else f"exit code {code}: {last_error_line(job.log)}")


def run_jobs(jobs: Sequence[Job], make_argv: Callable[[Job], list[str]], base_env: Mapping[str, str],
             domains: Sequence[int], progress: bool = True, timeout: float | None = None) -> list[JobOutcome]:
    """Run the jobs len(domains) at a time with a progress bar; outcomes in job order. A run takes a ROS domain
    from `domains` that no other run holds while it runs, and gives it back when it ends."""
    from tqdm import tqdm

    free: queue.SimpleQueue[int] = queue.SimpleQueue()
    for domain in domains:
        free.put(domain)

    def run_in_a_free_domain(job: Job) -> JobOutcome:
        domain = free.get()
        try:
            return run_job(job, make_argv(job), job_env(base_env, domain), timeout)
        finally:
            free.put(domain)

    outcomes: dict[int, JobOutcome] = {}
    with ThreadPoolExecutor(max_workers=max(1, len(domains))) as pool, \
            tqdm(total=len(jobs), unit="run", desc="sweep", disable=not progress, file=sys.stderr) as bar:
        futures = {pool.submit(run_in_a_free_domain, job): job for job in jobs}
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[outcome.job.index] = outcome
            bar.set_postfix_str(f"{outcome.job.name} {'ok' if outcome.ok else 'FAILED'}", refresh=False)
            bar.update(1)
            if not outcome.ok:
                tqdm.write(f"sweep: {outcome.job.name} failed ({outcome.error}); log: {outcome.job.log}",
                           file=sys.stderr)
    return [outcomes[job.index] for job in jobs]


def analyse_outcomes(outcomes: Sequence[JobOutcome], analysis_dir: Path, figures: bool,
                     design_orientation: Callable[[Job], float | None] = lambda job: None) -> list[ReportRun]:
    """Analyse every bag that exists (a failed run's bag too: a stalled robot is a result), one at a time so
    that one bad bag does not lose the others."""
    from mpc3_monitor.analysis import AnalysisError, AnalysisOptions, analyze_bags

    runs = []
    for outcome in outcomes:
        job = outcome.job
        facts = RunFacts(name=job.name, family=job.family, scenario=job.scenario, drivetrain=job.drivetrain,
                         orientation_deg=job.orientation_deg, bag=job.bag, ok=outcome.ok,
                         wall_time=outcome.wall_time, log=job.log, error=outcome.error,
                         design_orientation_deg=design_orientation(job))
        run = ReportRun(facts)
        if job.bag.exists():
            try:
                report = analyze_bags([job.bag], analysis_dir / job.name, AnalysisOptions(figures=figures))
                run.result = report.bags[0]
                if job.family == PAPER_FAMILY and job.drivetrain == REPRODUCTION_DRIVETRAIN:
                    run.measured_mu = analyze_bags([job.bag], analysis_dir / f"{job.name}_measured_mu",
                                                   AnalysisOptions(figures=False, measured_mu=True)).bags[0]
            except AnalysisError as exc:
                run.analysis_error = str(exc).splitlines()[0]
        else:
            run.analysis_error = "no bag"
        runs.append(run)
    return runs


def write_comparison(runs: Sequence[ReportRun], analysis_dir: Path, figures: bool) -> list[Path]:
    """The analysis package's comparison (CSV, Markdown, figures) of all analysed runs."""
    from mpc3_monitor.analysis import compare
    from mpc3_monitor.analysis import figures as figs

    results = [r.result for r in runs if r.result is not None]
    if len(results) < 2:
        return []
    out = analysis_dir / "comparison"
    files = compare.write_comparison(results, out)
    if figures:
        files += figs.comparison_figures(results, compare.comparison_rows(results), out)
    return files


def git_revision(repo: Path) -> str:
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=20,
                              check=True).stdout.strip()
    try:
        rev = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return rev + (" with uncommitted changes" if dirty else "")


def machine_description() -> str:
    import psutil

    mem = psutil.virtual_memory().total / 2**30
    cpu = platform.processor() or platform.machine()
    return (f"{platform.node()}: {os.cpu_count()} CPU cores ({cpu}), {mem:.1f} GiB RAM, "
            f"{platform.system()} {platform.release()}, Python {platform.python_version()}")


def _list(text: str, allowed: Sequence[str] | None = None) -> list[str]:
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise argparse.ArgumentTypeError("empty list")
    if allowed is not None:
        bad = [x for x in items if x not in allowed]
        if bad:
            raise argparse.ArgumentTypeError(f"unknown {', '.join(bad)} (choose from {', '.join(allowed)})")
    if len(set(items)) != len(items):
        raise argparse.ArgumentTypeError(f"repeated entries in {text!r}")
    return items


def _drivetrains(text: str) -> list[str]:
    return _list(text, DRIVETRAINS)


def _orientations(text: str) -> list[float]:
    try:
        values = [float(x) for x in _list(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    bad = [v for v in values if not 0.0 <= v < 360.0]
    if bad:
        raise argparse.ArgumentTypeError(f"orientations must be in [0, 360) deg, got {bad}")
    return values


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="sweep", description=__doc__.splitlines()[0])
    p.add_argument("study", nargs="?", help="a study file (config/studies/*.yaml, or a name like spring_stiffness): "
                   "its grid instead of the paper sweep, its report in <out>/studies/ (the matrix options do not "
                   "apply)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with a study: the Dask scheduler to send its runs to "
                   "(tcp://HOST:PORT); default: a LocalCluster of --jobs workers on this machine")
    p.add_argument("--drivetrains", type=_drivetrains, default=list(DRIVETRAINS),
                   help=f"comma-separated (default: {','.join(DRIVETRAINS)})")
    p.add_argument("--orientations", type=_orientations, default=list(ORIENTATIONS_DEG),
                   help="comma-separated orientations mu in deg (default: 0,30,60)")
    p.add_argument("--no-low-friction", dest="low_friction", action="store_false",
                   help=f"leave out the {LOW_FRICTION_SCENARIO} scenario")
    p.add_argument("--no-obstacles", dest="obstacles", action="store_false",
                   help=f"leave out the obstacle scenarios ({', '.join(OBSTACLE_SCENARIOS)})")
    p.add_argument("--jobs", type=positive_int, default=2, help="runs at once (default 2)")
    p.add_argument("--runs-dir", type=Path, help="where bags and logs go (default runs/sweep-<date>)")
    p.add_argument("--out", type=Path, default=Path("docs"), help="where results.md and figures/ go (default docs)")
    p.add_argument("--max-sim-time", type=positive_float, help="sim-time limit of every run (s)")
    p.add_argument("--quick", action="store_true",
                   help=f"short runs for tests: --max-sim-time {QUICK_SIM_TIME:g} unless given")
    p.add_argument("--domain-base", type=int,
                   help=f"the first of the --jobs ROS_DOMAIN_IDs the runs take turns on (default: the first free "
                        f"block of the sweep's range {RANGES['sweep'].start}..{RANGES['sweep'].stop - 1}, locked)")
    p.add_argument("--run-timeout", type=positive_float, help="kill a run after this many wall seconds")
    p.add_argument("--no-figures", dest="figures", action="store_false", help="no PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def design_orientation_of(job: Job) -> float | None:
    """The predefined drivetrain's design orientation, as the scenario file sets it (deg)."""
    if job.drivetrain != "predefined":
        return None
    from mpc3_common.config import ConfigError, config_dir
    from mpc3_common.config.scenario import load_scenario

    try:
        return load_scenario(config_dir() / "scenarios" / f"{job.scenario}.yaml").design_orientation_deg
    except ConfigError:
        return None


def run_domains(domain_base: int | None, at_once: int) -> tuple[range | str, object | None]:
    """(the ROS domains the runs take turns on, the lock that holds them): a block of the sweep's range, locked
    while the caller keeps the lock, or `at_once` from `domain_base` (no lock); a message instead of the domains
    when those would pass MAX_DOMAIN_ID."""
    if domain_base is None:
        claim = claim_domains("sweep", at_once)
        return range(claim.ids[0], claim.ids[0] + at_once), claim
    if domain_base < 0 or domain_base + at_once - 1 > MAX_DOMAIN_ID:
        return (f"--domain-base: {at_once} runs at once need ROS_DOMAIN_ID {domain_base}.."
                f"{domain_base + at_once - 1}, allowed 0..{MAX_DOMAIN_ID}"), None
    return range(domain_base, domain_base + at_once), None


def ready_to_run(domain_base: int | None, at_once: int) -> tuple[range, object | None, Path] | str:
    """(domains, their lock, the installed `scenario` executable) for `at_once` runs at a time, or the message
    that says why not (a domain range past MAX_DOMAIN_ID, no installed executable)."""
    from .ros2run import ExecutableNotFoundError, find_executable

    domains, claim = run_domains(domain_base, at_once)
    if isinstance(domains, str):
        return domains
    try:
        return domains, claim, find_executable("mpc3_bringup", "scenario")
    except ExecutableNotFoundError as exc:
        return str(exc)


@cli_main("sweep", input_errors=(DomainsBusyError,))
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    if args.study is not None:
        from .study import study_main

        return study_main(args, argv)
    from mpc3_common.config import config_dir

    from .results_report import write_results

    max_sim_time = args.max_sim_time if args.max_sim_time is not None else (QUICK_SIM_TIME if args.quick else None)
    runs_dir = args.runs_dir or Path("runs") / f"sweep-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    jobs = job_matrix(args.drivetrains, args.orientations, runs_dir, config_dir() / "scenarios",
                      args.low_friction, args.obstacles)
    ready = ready_to_run(args.domain_base, min(args.jobs, len(jobs)))
    existing = [j.bag for j in jobs if j.bag.exists()]
    if isinstance(ready, str) or existing:
        why = ready if isinstance(ready, str) else f"{existing[0]}: bag exists already; choose another --runs-dir"
        print(f"sweep: error: {why}", file=sys.stderr)
        return EXIT_USAGE
    domains, _claim, executable = ready            # the lock is held until the return

    runs_dir.mkdir(parents=True, exist_ok=True)
    date = dt.datetime.now().astimezone().isoformat(timespec="seconds")
    print(f"sweep: {len(jobs)} runs, {args.jobs} at a time; bags and logs in {runs_dir}", file=sys.stderr)
    outcomes = run_jobs(jobs, lambda job: scenario_argv(executable, job, max_sim_time), os.environ, domains,
                        progress=not args.quiet, timeout=args.run_timeout)
    analysis_dir = runs_dir / "analysis"
    runs = analyse_outcomes(outcomes, analysis_dir, args.figures, design_orientation_of)
    write_comparison(runs, analysis_dir, args.figures)
    facts = SweepFacts(command=shlex.join(["sweep", *argv]), revision=git_revision(Path.cwd()), date=date,
                       machine=machine_description(), runs_dir=str(runs_dir), max_sim_time=max_sim_time)
    written = write_results(runs, facts, args.out, figures=args.figures)
    failed = [r for r in runs if not r.facts.ok or r.result is None]
    for r in failed:
        why = r.facts.error if not r.facts.ok else f"analysis: {r.analysis_error}"
        print(f"sweep: {r.facts.name}: {why}; log: {r.facts.log}", file=sys.stderr)
    print(f"sweep: {len(runs) - len(failed)} of {len(runs)} runs ok; wrote {written.markdown}")
    return EXIT_FAILED if failed else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
