"""Design studies: a study file's grid expanded into runs with stable ids, each run's inputs written beside its bag,
the runs the sweep's way (a subprocess of the installed `scenario` each, on a ROS domain no other running run
holds), and the report: docs/studies/<name>.md, a table per axis, and CSV of every run's per-section rows.

A run's id comes from its parameters alone, so a study that is interrupted and started again runs only the runs
that have no analysed bag yet (`<runs-dir>/<id>/outcome.json` and `analysis/sections.csv`).
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mpc3_common.config import resolve_config_path
from mpc3_common.config.overrides import robot_with_overrides
from mpc3_common.config.scenario import ScenarioConfig, load_scenario
from mpc3_common.config.study import StudyConfig

OUTCOME = "outcome.json"
PARAMETER_COLUMNS = ("drivetrain", "orientation_deg", "network", "motor_speed")


@dataclass(frozen=True)
class StudyRun:
    """One point of the grid (and one repeat of it)."""

    id: str
    params: dict[str, Any]          # axis -> value, the repeat's orientation offset included ("repeat", "d_mu_deg")

    @property
    def label(self) -> str:
        return ", ".join(f"{k} = {v}" for k, v in self.params.items())


def run_id(study: str, params: Mapping[str, Any]) -> str:
    """`<study>-<10 hex digits>`: the digest of the parameters' canonical JSON, the same on every machine."""
    digest = hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode()).hexdigest()[:10]
    return f"{study}-{digest}"


def expand(study: StudyConfig) -> list[StudyRun]:
    """Every combination of the axes' values, each `repeats.count` times; the first axis varies slowest."""
    axes: list[tuple[str, list[Any]]] = [(name, values) for name in PARAMETER_COLUMNS
                                         if (values := getattr(study.axes, name)) is not None]
    axes += [(f"robot.{key}", values) for key, values in study.axes.robot.items()]
    rep = study.repeats
    runs = []
    for combo in itertools.product(*(values for _, values in axes)):
        for k in range(rep.count):
            params = dict(zip((name for name, _ in axes), combo, strict=True))
            if rep.count > 1:
                params["repeat"] = k
                params["d_mu_deg"] = round((k - (rep.count - 1) / 2.0) * rep.orientation_step_deg, 9)
            runs.append(StudyRun(run_id(study.name, params), params))
    return runs


def base_scenario(study: StudyConfig) -> ScenarioConfig:
    from .scenario import scenario_path

    return load_scenario(scenario_path(study.base))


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
    data["stop"].update({k: v for k, v in study.stop.model_dump().items() if v is not None})
    return ScenarioConfig.model_validate(data)


def prepare(study: StudyConfig, base: ScenarioConfig, run: StudyRun, runs_dir: Path) -> Path:
    """Write the run's inputs (scenario.yaml, and robot.yaml when a robot key is swept) into <runs-dir>/<id>/inputs
    and return the scenario file; ConfigError when an override does not validate."""
    inputs = runs_dir / run.id / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    overrides = {k.removeprefix("robot."): v for k, v in run.params.items() if k.startswith("robot.")}
    robot_file = None
    if overrides:
        _, doc = robot_with_overrides(resolve_config_path(base.robot), overrides)
        robot_file = inputs / "robot.yaml"
        robot_file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    scenario = run_scenario_config(study, base, run, robot_file)
    path = inputs / "scenario.yaml"
    path.write_text(yaml.safe_dump({"scenario": scenario.model_dump(mode="json")}, sort_keys=False),
                    encoding="utf-8")
    return path


def read_outcome(runs_dir: Path, run: StudyRun) -> dict[str, Any] | None:
    """<runs-dir>/<id>/outcome.json (ok, error, wall time, worker, the analysis's rows), None before it is written."""
    try:
        return json.loads((runs_dir / run.id / OUTCOME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def is_done(runs_dir: Path, run: StudyRun) -> bool:
    """The run has its outcome and an analysed bag (its per-section rows): a study started again leaves it be."""
    outcome = read_outcome(runs_dir, run)
    return outcome is not None and bool(outcome.get("sections"))


# ---------------------------------------------------------------------------------------------- report
@dataclass
class RunRecord:
    """What the report knows of one run: its parameters, outcome and analysis rows (from the files on disk)."""

    run: StudyRun
    ok: bool
    error: str
    worker: str = ""                                               # the Dask worker that ran it
    sections: list[dict[str, str]] = field(default_factory=list)   # the analysis's sections.csv
    summary: dict[str, str] = field(default_factory=dict)          # its summary.csv row

    def metric(self, name: str) -> float:
        return METRICS[name][1](self)

    @property
    def result(self) -> str:
        """"the end" (the body left the far end), "limit" (ran to another stop: the sim-time limit) or "failed"."""
        if not self.ok:
            return "failed"
        return "the end" if self.summary.get("completed") == "True" else "limit"


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def _group(record: RunRecord, group: str, column: str) -> list[float]:
    return [_float(r.get(column)) for r in record.sections if r.get("section") == group]


def _finite_mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


# name -> (what it is, how a run's value is computed)
METRICS: dict[str, tuple[str, Callable[[RunRecord], float]]] = {
    "bend APE (%)": ("mean over the tracks of the APE of each track's mean speed in the bends",
                     lambda r: _finite_mean(_group(r, "bends", "ape_pct"))),
    "bend max slip": ("the largest |mean slip ratio| of a track in the bends",
                        lambda r: max((abs(v) for v in _group(r, "bends", "slip_mean") if math.isfinite(v)),
                                      default=math.nan)),
    "friction work (J)": ("summed over the tracks and the bends", lambda r: sum(
        v for v in _group(r, "bends", "friction_work_j") if math.isfinite(v)) if r.sections else math.nan),
    "traversal (s)": ("first movement to the far end; - when not reached",
                      lambda r: _float(r.summary.get("measured_time_s"))),
}


def read_record(runs_dir: Path, run: StudyRun) -> RunRecord:
    outcome = read_outcome(runs_dir, run) or {"ok": False, "error": "not run"}
    return RunRecord(run, bool(outcome.get("ok")), str(outcome.get("error", "")), str(outcome.get("worker", "")),
                     list(outcome.get("sections") or []), dict(outcome.get("summary") or {}))


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else f"{x:.3f}" if abs(x) < 10 else f"{x:.2f}"
    return str(x)


def axis_rows(records: Sequence[RunRecord], axis: str) -> list[dict[str, Any]]:
    """Per value of `axis` (and drivetrain, when that is another axis): the metrics' mean over the analysed runs
    with that value, and how many runs that is."""
    by_drivetrain = axis != "drivetrain" and any("drivetrain" in r.run.params for r in records)
    groups: dict[tuple[Any, Any], list[RunRecord]] = {}
    for r in records:
        key = (r.run.params[axis], r.run.params.get("drivetrain") if by_drivetrain else None)
        groups.setdefault(key, []).append(r)
    rows = []
    for (value, drivetrain), rs in groups.items():
        analysed = [r for r in rs if r.sections]
        row: dict[str, Any] = {axis: value, "runs": f"{len(analysed)} of {len(rs)}"}
        if by_drivetrain:
            row["drivetrain"] = drivetrain
        row.update({name: _finite_mean([r.metric(name) for r in analysed]) for name in METRICS})
        rows.append(row)
    return rows


def study_axes(study: StudyConfig, records: Sequence[RunRecord]) -> list[str]:
    """The swept axes, in the file's order."""
    return [a for a in [*PARAMETER_COLUMNS, *(f"robot.{k}" for k in study.axes.robot)]
            if any(a in r.run.params for r in records)]


def axis_figure(records: Sequence[RunRecord], axis: str, path: Path) -> Path:
    """The four metrics against the values of `axis`, one line per drivetrain (bars for the drivetrain axis)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    rows = axis_rows(records, axis)
    values = list(dict.fromkeys(row[axis] for row in rows))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    x = {v: (float(v) if numeric else k) for k, v in enumerate(values)}
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), layout="constrained")
    for ax, name in zip(axes.ravel(), METRICS, strict=True):
        series: dict[Any, list[tuple[float, float]]] = {}
        for row in rows:
            series.setdefault(row.get("drivetrain"), []).append((x[row[axis]], row[name]))
        for drivetrain, points in series.items():
            xs, ys = zip(*sorted(points), strict=True)
            if axis == "drivetrain":
                ax.bar(xs, ys, color="tab:blue")
            else:
                ax.plot(xs, ys, marker="o", label=str(drivetrain) if drivetrain is not None else None)
        if not numeric:
            ax.set_xticks(list(x.values()), [str(v) for v in values], rotation=20, fontsize=8)
        ax.set(title=name, xlabel=axis)
        if axis != "drivetrain" and any(d is not None for d in series):
            ax.legend(fontsize=7)
    fig.suptitle(f"against {axis} (mean over the analysed runs with that value)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def render_study(study: StudyConfig, records: Sequence[RunRecord], facts: Mapping[str, str],
                 figures: Mapping[str, str] | None = None) -> str:
    """docs/studies/<name>.md; `figures`: axis -> the path of its figure, relative to the Markdown file."""
    figures = figures or {}
    from mpc3_monitor.analysis.tables import markdown_table

    axes = study_axes(study, records)
    analysed = sum(1 for r in records if r.sections)
    lines = [f"# Study `{study.name}`", "", study.description or "", "",
             "Generated by the sweep from the study file - do not edit by hand; rerun the command below.", "",
             *(f"- {k}: {v}" for k, v in facts.items()),
             f"- runs: {len(records)} ({' x '.join(f'{n} {a}' for a, n in study.axes.sizes().items()) or 'one'}"
             f"{f' x {study.repeats.count} repeats' if study.repeats.count > 1 else ''}); {analysed} analysed, "
             f"{sum(1 for r in records if r.result == 'the end')} reached the far end, "
             f"{sum(1 for r in records if r.result == 'limit')} ran to the sim-time limit, "
             f"{sum(1 for r in records if r.result == 'failed')} failed (a stall, a dead node)", "",
             "Metrics per run (the analysis's steady windows): " + "; ".join(
                 f"**{name}**: {what}" for name, (what, _) in METRICS.items()) + ".", ""]
    for axis in axes:
        rows = axis_rows(records, axis)
        header = [axis, *(["drivetrain"] if axis != "drivetrain" and "drivetrain" in rows[0] else []), "runs",
                  *METRICS]
        lines += [f"## By {axis}", "", markdown_table(header, [[_fmt(row[h]) for h in header] for row in rows]), ""]
        if axis in figures:
            lines += [f"![the metrics against {axis}]({figures[axis]})", ""]
    failed = [r for r in records if not r.ok]
    lines += ["## Runs that failed", ""]
    lines += ([f"- `{r.run.id}` ({r.run.label}): {r.error}" for r in failed] if failed else ["None."]) + [""]
    workers = sorted({r.worker for r in records if r.worker})
    lines += ["## Every run", "", f"Workers: {', '.join(f'`{w}`' for w in workers) or 'none'}.", "", markdown_table(
        ["id", *axes, "result", "worker", *METRICS],
        [[f"`{r.run.id}`", *(_fmt(r.run.params.get(a, "")) for a in axes), r.result, f"`{r.worker}`" if r.worker
          else "-", *(_fmt(r.metric(m)) if r.sections else "-" for m in METRICS)] for r in records]), ""]
    return "\n".join(lines)


def write_study_report(study: StudyConfig, records: Sequence[RunRecord], facts: Mapping[str, str],
                       out_dir: Path, figures: bool = True) -> list[Path]:
    """<out>/<name>.md, <name>_runs.csv (one row per run), <name>_sections.csv (every run's per-section rows) and,
    with `figures`, figures/<name>_<axis>.png per axis."""
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / f"{study.name}.md"
    drawn = {}
    if figures and any(r.sections for r in records):
        for axis in study_axes(study, records):
            path = axis_figure(records, axis, out_dir / "figures" / f"{study.name}_{axis.replace('.', '_')}.png")
            drawn[axis] = path.relative_to(out_dir).as_posix()
    md.write_text(render_study(study, records, facts, drawn), encoding="utf-8")
    params = sorted({k for r in records for k in r.run.params}, key=lambda k: (k.startswith("robot."), k))
    runs_csv = out_dir / f"{study.name}_runs.csv"
    with runs_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["id", *params, "result", "error", "worker", *METRICS])
        for r in records:
            writer.writerow([r.run.id, *(r.run.params.get(p, "") for p in params), r.result, r.error, r.worker,
                             *(repr(v) if math.isfinite(v := r.metric(m)) else "" for m in METRICS)])
    sections_csv = out_dir / f"{study.name}_sections.csv"
    columns = next((list(r.sections[0]) for r in records if r.sections), [])
    with sections_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["id", *params, *columns])
        for r in records:
            for row in r.sections:
                writer.writerow([r.run.id, *(r.run.params.get(p, "") for p in params), *(row[c] for c in columns)])
    return [md, runs_csv, sections_csv]


# ---------------------------------------------------------------------------------------------- running
def study_jobs(study: StudyConfig, runs: Sequence[StudyRun], runs_dir: Path) -> tuple[list[Any], dict[str, dict]]:
    """(a sweep Job per run that is not done yet, each job's inputs: absolute path -> text), the inputs written
    here too (ConfigError for an override that does not validate, before anything runs)."""
    from .sweep import Job

    base = base_scenario(study)
    jobs, inputs = [], {}
    for run in runs:
        if is_done(runs_dir, run):
            continue
        scenario = prepare(study, base, run, runs_dir)
        jobs.append(Job(len(jobs), run.id, "study", str(scenario), run.params.get("drivetrain", base.drivetrain),
                        float(run.params.get("orientation_deg", base.orientation_deg)), False,
                        runs_dir / run.id / "bag", runs_dir / run.id / "scenario.log"))
        inputs[run.id] = {str(p): p.read_text(encoding="utf-8") for p in sorted(scenario.parent.iterdir())}
    return jobs, inputs


def write_outcome(runs_dir: Path, result: Any) -> None:
    """<runs-dir>/<id>/outcome.json from a dask_engine.TaskResult."""
    path = runs_dir / result.name / OUTCOME
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"ok": result.ok, "error": result.error, "wall_time_s": result.wall_time,
                                "worker": result.worker, "sections": result.sections, "summary": result.summary},
                               indent=1), encoding="utf-8")


def study_path(text: str) -> Path:
    """A study file: a path, or a name in config/studies/."""
    from mpc3_common.config import config_dir

    p = Path(text)
    return resolve_config_path(p) if p.suffix in (".yaml", ".yml") else config_dir() / "studies" / f"{text}.yaml"


def set_aside(bag: Path) -> Path | None:
    """An interrupted run's bag (the run is not done, yet its bag exists) moves to bag.interrupted-<n>: recorded
    data is never deleted, and the run records again."""
    if not bag.exists():
        return None
    n = 1
    while bag.with_name(f"bag.interrupted-{n}").exists():
        n += 1
    return bag.rename(bag.with_name(f"bag.interrupted-{n}"))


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

    from mpc3_common.config.study import load_study

    from .dask_engine import local_cluster, run_on_cluster
    from .sweep import EXIT_FAILED, EXIT_OK, git_revision, machine_description

    study = load_study(study_path(args.study))
    runs = expand(study)
    runs_dir = (args.runs_dir or Path("runs") / f"study-{study.name}").resolve()
    jobs, inputs = study_jobs(study, runs, runs_dir)
    print(f"study {study.name}: {len(runs)} runs, {len(runs) - len(jobs)} done already, {len(jobs)} to run; "
          f"in {runs_dir}", file=sys.stderr)
    if jobs:
        cluster = None if args.scheduler else local_cluster(min(args.jobs, len(jobs)))
        with Client(args.scheduler or cluster) as client:
            limit = [] if args.max_sim_time is None else ["--max-sim-time", f"{args.max_sim_time:g}"]
            for result in run_on_cluster(client, jobs, inputs, limit, args.run_timeout, args.figures,
                                         progress=not args.quiet):
                write_outcome(runs_dir, result)
        if cluster is not None:
            cluster.close()
    records = [read_record(runs_dir, run) for run in runs]
    facts = {"command": f"`{shlex.join(['sweep', *argv])}`", "git revision": f"`{git_revision(Path.cwd())}`",
             "date": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
             "machine": machine_description(), "bags and logs": f"`{_shown(runs_dir)}`",
             "engine": f"the Dask scheduler at `{args.scheduler}`" if args.scheduler else
             f"a Dask LocalCluster of {min(args.jobs, max(len(jobs), 1))} workers"}
    md, *_ = write_study_report(study, records, facts, args.out / "studies", figures=args.figures)
    failed = [r for r in records if not r.ok]
    print(f"study {study.name}: {len(records) - len(failed)} of {len(records)} runs ok; wrote {md}")
    return EXIT_FAILED if failed else EXIT_OK
