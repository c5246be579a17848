"""A design study's report (pure, from files on disk): each run's outcome and per-section rows
(<runs-dir>/<id>/outcome.json), the metrics per run, a table and a figure per axis, the runs that failed, and CSV
and Parquet of every run's rows. The scenario runner's study writes the outcomes; `analyze --study` writes them
again from the bags alone."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mpc3_common.config.study import StudyConfig
from mpc3_common.study_grid import StudyRun

OUTCOME = "outcome.json"


def write_outcome(run_dir: Path, ok: bool, error: str, wall_time: float, worker: str,
                  sections: Sequence[Mapping[str, str]], summary: Mapping[str, str]) -> Path:
    """<run-dir>/outcome.json: whether the run reached a stop, why not, its wall time, its worker, the analysis's
    per-section rows and summary."""
    path = run_dir / OUTCOME
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"ok": ok, "error": error, "wall_time_s": wall_time, "worker": worker,
                                "sections": list(sections), "summary": dict(summary)}, indent=1),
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


def _work_in_bends(record: RunRecord) -> float:
    """J, the bends' friction work summed over the tracks; NaN for a run that entered no bend (its bend rows hold
    nothing but zeros: a robot in a bend always does some)."""
    work = [v for v in _group(record, "bends", "friction_work_j") if math.isfinite(v)]
    return sum(work) if any(v != 0.0 for v in work) else math.nan


# name -> (what it is, how a run's value is computed)
METRICS: dict[str, tuple[str, Callable[[RunRecord], float]]] = {
    "bend APE (%)": ("mean over the tracks of the APE of each track's mean speed in the bends",
                     lambda r: _finite_mean(_group(r, "bends", "ape_pct"))),
    "bend max slip": ("the largest |mean slip ratio| of a track in the bends",
                      lambda r: max((abs(v) for v in _group(r, "bends", "slip_mean") if math.isfinite(v)),
                                    default=math.nan)),
    "friction work (J)": ("summed over the tracks and the bends; - when the run reached no bend",
                          _work_in_bends),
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

    axes = [name for name, _ in study.swept()]
    analysed = sum(1 for r in records if r.sections)
    lines = [f"# Study `{study.name}`", "", study.description or "", "",
             "Generated by the sweep from the study file - do not edit by hand; rerun the command below.", "",
             *(f"- {k}: {v}" for k, v in facts.items()),
             f"- runs: {len(records)} ({' x '.join(f'{n} {a}' for a, n in study.sizes().items()) or 'one'}"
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


def _column(values: Sequence[Any]) -> list[Any]:
    """A CSV column for Parquet: numbers where every cell is one (empty cells: null), else the text."""
    try:
        return [None if v in ("", None) else float(v) for v in values]
    except (TypeError, ValueError):
        return [None if v is None else str(v) for v in values]


def write_parquet(header: Sequence[str], rows: Sequence[Sequence[Any]], path: Path) -> Path:
    """The same table as a CSV, as Parquet (pyarrow), numeric columns typed as numbers."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {name: _column([row[k] for row in rows]) for k, name in enumerate(header)}
    pq.write_table(pa.table(columns), path)
    return path


def write_study_report(study: StudyConfig, records: Sequence[RunRecord], facts: Mapping[str, str],
                       out_dir: Path, figures: bool = True) -> list[Path]:
    """<out>/<name>.md, <name>_runs.csv (one row per run), <name>_sections.csv and .parquet (every run's per-section
    rows) and, with `figures`, figures/<name>_<axis>.png per axis."""
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / f"{study.name}.md"
    drawn = {}
    if figures and any(r.sections for r in records):
        for axis, _ in study.swept():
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
    # the rows' own columns, less those the run's parameters already give (its drivetrain)
    columns = [c for c in next((list(r.sections[0]) for r in records if r.sections), []) if c not in params]
    header = ["id", *params, *columns]
    rows = [[r.run.id, *(r.run.params.get(p, "") for p in params), *(row[c] for c in columns)]
            for r in records for row in r.sections]
    with sections_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    sections_parquet = write_parquet(header, rows, out_dir / f"{study.name}_sections.parquet")
    return [md, runs_csv, sections_csv, sections_parquet]


def analyse_run(bag: Path, figures: bool) -> tuple[Any, list[dict[str, str]], dict[str, str]]:
    """Analyse a run's bag into <run>/analysis: (the BagResult, its per-section rows, its summary row), the rows as
    sections.csv and summary.csv hold them; AnalysisError when the bag cannot be analysed."""
    from . import AnalysisOptions, analyze_bags
    from .tables import csv_cell, section_rows, summary_row

    def text(row: Mapping[str, Any]) -> dict[str, str]:
        return {k: "" if (c := csv_cell(v)) is None else str(c) for k, v in row.items()}

    result = analyze_bags([bag], bag.parent / "analysis", AnalysisOptions(figures=figures)).bags[0]
    return result, [text(r) for r in section_rows(result)], text(summary_row(result))


def rebuild_outcomes(study: StudyConfig, runs_dir: Path, figures: bool = False) -> int:
    """Analyse every run's bag again (<runs-dir>/<id>/bag) and write its outcome from that: the rows from the bag,
    the rest (reached a stop, its error, wall time, worker) from the outcome already there, else what the bag
    says (it reached the far end, or not). The number of bags analysed."""
    from mpc3_common.study_grid import expand

    from . import AnalysisError

    analysed = 0
    for run in expand(study):
        run_dir = runs_dir / run.id
        bag = run_dir / "bag"
        if not bag.exists():
            continue
        before = read_outcome(runs_dir, run) or {}
        try:
            result, sections, summary = analyse_run(bag, figures)
        except AnalysisError as exc:
            write_outcome(run_dir, False, f"analysis: {str(exc).splitlines()[0]}", 0.0, "", [], {})
            continue
        completed = result.traversal.completed
        write_outcome(run_dir, bool(before.get("ok", completed)),
                      str(before.get("error", "" if completed else "did not reach the far end (from the bag)")),
                      float(before.get("wall_time_s", 0.0)), str(before.get("worker", "")), sections, summary)
        analysed += 1
    return analysed
