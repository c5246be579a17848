"""docs/results.md, generated from the sweep's analysed runs and the paper's numbers (paper_reference).

The row builders (reproduction_rows, target_rows, traversal_rows, compression_rows, drivetrain_rows, findings)
are pure: numbers in, numbers out; render_results turns them into Markdown; write_results also copies the
figures. Every statement in the report is computed from the rows, none is written by hand.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mpc3_common.interfaces import TRACK_NAMES
from mpc3_monitor.analysis.pipeline import SMOOTHED, BagResult
from mpc3_monitor.analysis.tables import SPEED_LEGEND, fmt, markdown_table, section_rows, speed_markdown, summary_row
from mpc3_monitor.sections import compression_increase

from . import paper_reference as paper

PAPER_FAMILY, LOW_FRICTION_FAMILY, OBSTACLE_FAMILY = "paper", "low_friction", "obstacles"
REPRODUCTION_DRIVETRAIN = "ood3"
RUN_FIGURES = ("speeds", "slip", "compression")  # per-run figures copied for the paper reproduction
OBSTACLE_FIGURE = "travel"  # the modules over the wall features, copied for each obstacle scenario's 3-OOD run


@dataclass(frozen=True)
class RunFacts:
    """What the sweep knows of one run, analysed or not."""

    name: str  # unique in the sweep, e.g. paper_mu30_rigid
    family: str  # PAPER_FAMILY, LOW_FRICTION_FAMILY or OBSTACLE_FAMILY
    scenario: str
    drivetrain: str
    orientation_deg: float
    bag: Path
    ok: bool  # the scenario runner reached its stop condition
    wall_time: float = float("nan")  # s
    log: Path | None = None
    error: str = ""  # one line, when not ok
    design_orientation_deg: float | None = None  # predefined drivetrain


@dataclass
class ReportRun:
    facts: RunFacts
    result: BagResult | None = None  # None: no bag, or its analysis failed
    analysis_error: str = ""
    # the 3-OOD paper runs analysed again with Kim's theory at the orientation the sim measured, sample by sample
    measured_mu: BagResult | None = None


@dataclass(frozen=True)
class SweepFacts:
    command: str
    revision: str
    date: str
    machine: str
    runs_dir: str
    max_sim_time: float | None = None  # s, the --max-sim-time override (quick sweeps)


def group_stats(result: BagResult, group: str) -> Any | None:
    return next((st for st in result.stats if st.label == group), None)


def _paper_runs(runs: Sequence[ReportRun]) -> dict[float, ReportRun]:
    """The analysed 3-OOD runs of the paper network, by orientation (deg), the first of each."""
    out: dict[float, ReportRun] = {}
    for run in runs:
        f = run.facts
        if (f.family == PAPER_FAMILY and f.drivetrain == REPRODUCTION_DRIVETRAIN and run.result is not None
                and f.orientation_deg not in out):
            out[f.orientation_deg] = run
    return dict(sorted(out.items()))


def _nan_range(lo: float, hi: float) -> tuple[float, float]:
    return (float(lo), float(hi))


def reproduction_rows(runs: Sequence[ReportRun]) -> list[dict[str, Any]]:
    """Per orientation, group and track: our mean, theory, APE and range beside the paper's (m/s, %).

    Ours: steady window means (whole body in the section); bend ranges over the whole window (the paper's
    include the transitions), straight ranges over the steady window; the 5-95 % ranges over the steady window,
    of the raw 30 Hz speeds and of the speeds smoothed (AnalysisOptions.smoothing).
    """
    rows = []
    for mu, run in _paper_runs(runs).items():
        assert run.result is not None
        for group in paper.GROUPS:
            st = group_stats(run.result, group)
            if st is None:
                continue
            ref = paper.paper_row(mu, group)
            window = st.whole if group == "bends" else st.steady
            raw, smooth = st.steady.spreads["raw"], st.steady.spreads[SMOOTHED]
            for i, track in enumerate(TRACK_NAMES):
                rows.append({
                    "mu_deg": mu, "group": group, "track": track, "sim_mps": float(st.steady.mean[i]),
                    "theory_mps": float(st.steady.theory_mean[i]), "ape_pct": float(st.steady.ape[i]),
                    "range_mps": _nan_range(window.minimum[i], window.maximum[i]),
                    "std_mps": float(raw.std[i]), "p05_p95_mps": _nan_range(raw.p05[i], raw.p95[i]),
                    "smoothed_std_mps": float(smooth.std[i]),
                    "smoothed_p05_p95_mps": _nan_range(smooth.p05[i], smooth.p95[i]),
                    "paper_theory_mps": ref.theory[i] if ref else math.nan,
                    "paper_sim_mps": ref.simulated[i] if ref else math.nan,
                    "paper_ape_pct": ref.ape if ref and ref.ape is not None else math.nan,
                    "paper_ape_bound_pct": ref.ape_bound if ref and ref.ape_bound is not None else math.nan,
                    "paper_range_mps": ref.ranges[i] if ref and ref.ranges else None,
                })
    return rows


def target_rows(runs: Sequence[ReportRun], drivetrain: str = REPRODUCTION_DRIVETRAIN,
                measured_mu: bool = False) -> list[dict[str, Any]]:
    """Per orientation and group: our APE (mean and max over the tracks) against the target; passed is None
    when the APE could not be computed (no steady samples). `measured_mu`: the APE against Kim's theory at the
    orientation the sim measured (ReportRun.measured_mu) instead of the commanded one."""
    rows = []
    for run in runs:
        f = run.facts
        result = run.measured_mu if measured_mu else run.result
        if f.family != PAPER_FAMILY or f.drivetrain != drivetrain or result is None:
            continue
        for group in paper.GROUPS:
            st = group_stats(result, group)
            if st is None:
                continue
            ape = st.steady.ape_mean
            ape_max = float(np.nanmax(st.steady.ape)) if np.any(np.isfinite(st.steady.ape)) else math.nan
            ref = paper.paper_row(f.orientation_deg, group)
            target = paper.TARGET_APE[group]
            rows.append({"run": f.name, "drivetrain": f.drivetrain, "mu_deg": f.orientation_deg, "group": group,
                         "ape_pct": ape, "ape_max_pct": ape_max, "target_pct": target,
                         "paper_ape_pct": ref.ape if ref and ref.ape is not None else math.nan,
                         "paper_ape_bound_pct": ref.ape_bound if ref and ref.ape_bound is not None else math.nan,
                         "passed": None if not math.isfinite(ape) else bool(ape <= target)})
    return rows


def traversal_rows(runs: Sequence[ReportRun]) -> list[dict[str, Any]]:
    rows = []
    for mu, run in _paper_runs(runs).items():
        assert run.result is not None
        s = summary_row(run.result)
        rows.append({"mu_deg": mu, "measured_time_s": s["measured_time_s"], "expected_time_s": s["expected_time_s"],
                     "nominal_speed_mps": s["nominal_speed_mps"], "path_length_m": s["path_length_m"],
                     "completed": s["completed"], "final_s_m": s["final_s_m"],
                     "paper_expected_time_s": paper.expected_traversal_time(),
                     "paper_reported_time_s": paper.REPORTED_TRAVERSAL_TIME})
    return rows


def compression_rows(runs: Sequence[ReportRun]) -> list[dict[str, Any]]:
    """Per orientation and module: mean compression in the straights, and its increase in the bends (m)."""
    rows = []
    for mu, run in _paper_runs(runs).items():
        assert run.result is not None
        straights = group_stats(run.result, "straights")
        increase = compression_increase(run.result.stats)
        for i, track in enumerate(TRACK_NAMES):
            base = float(straights.steady.extras["compression"][i]) if straights is not None else math.nan
            rows.append({"mu_deg": mu, "module": track.removeprefix("track_"), "straights_m": base,
                         "bend_increase_m": float(increase[i]), "paper_preload_m": paper.PRELOAD_COMPRESSION,
                         "paper_bend_extra_m": paper.BEND_EXTRA_COMPRESSION})
    return rows


def drivetrain_rows(runs: Sequence[ReportRun]) -> list[dict[str, Any]]:
    """Per analysed run and group: slip, drag, friction work, normal forces, traversal (SI units)."""
    out = []
    for run in runs:
        if run.result is None:
            continue
        f = run.facts
        rows = [r for r in section_rows(run.result) if r["section"] in paper.GROUPS]
        summary = summary_row(run.result)
        for group in paper.GROUPS:
            g = {r["track"]: r for r in rows if r["section"] == group}
            if not g:
                continue
            slip = np.array([g[t]["slip_mean"] for t in TRACK_NAMES], dtype=float)
            k = int(np.nanargmax(np.abs(slip))) if np.any(np.isfinite(slip)) else 0

            def col(key: str, g: dict = g) -> np.ndarray:
                return np.array([g[t][key] for t in TRACK_NAMES], dtype=float)

            def agg(fn: Any, a: np.ndarray) -> float:
                return float(fn(a)) if np.any(np.isfinite(a)) else math.nan

            out.append({
                "run": f.name, "family": f.family, "scenario": f.scenario, "drivetrain": f.drivetrain,
                "mu_deg": f.orientation_deg, "group": group, "slip": tuple(float(x) for x in slip),
                "max_abs_slip": float(abs(slip[k])), "max_abs_slip_track": TRACK_NAMES[k],
                "slip_fraction": agg(np.nanmean, col("slip_fraction")),
                "drag_fraction": agg(np.nanmean, col("drag_fraction")),
                "slip_distance_m": agg(np.nansum, col("slip_distance_m")),
                "friction_work_j": agg(np.nansum, col("friction_work_j")),
                "normal_force_mean_n": agg(np.nanmean, col("normal_force_mean_n")),
                "normal_force_max_n": agg(np.nanmax, col("normal_force_max_n")),
                "ape_pct": agg(np.nanmean, col("ape_pct")),
                "traversal_time_s": summary["measured_time_s"], "expected_time_s": summary["expected_time_s"],
                "completed": bool(summary["completed"]),
            })
    return out


def obstacle_rows(runs: Sequence[ReportRun]) -> list[dict[str, Any]]:
    """Per analysed obstacle run and wall feature: passed or stopped, the largest front and rear compression and
    tilt over the modules, each track's speed dip, slip distance and friction work summed over the tracks, the
    motor's peak torque (SI units)."""
    out = []
    for run in runs:
        if run.facts.family != OBSTACLE_FAMILY or run.result is None:
            continue
        for c in run.result.crossings:
            def top(a: np.ndarray) -> float:
                return float(np.nanmax(a)) if np.any(np.isfinite(a)) else math.nan

            out.append({"run": run.facts.name, "scenario": run.facts.scenario, "drivetrain": run.facts.drivetrain,
                        "mu_deg": run.facts.orientation_deg, "feature": c.label, "verdict": c.verdict,
                        "front_rise_m": top(c.front_rise), "rear_rise_m": top(c.rear_rise),
                        "tilt_peak_rad": top(c.tilt_peak), "speed_dip_mps": tuple(float(x) for x in c.speed_dip),
                        "slip_distance_m": float(np.nansum(c.slip_distance)),
                        "friction_work_j": float(np.nansum(c.friction_work)),
                        "motor_torque_peak_nm": c.motor_torque_peak})
    return out


def _obstacle_section(runs: Sequence[ReportRun], figures: Mapping[str, str]) -> list[str]:
    rows = obstacle_rows(runs)
    if not rows:
        return []
    lines = ["## Obstacles", "",
             "The paper network with wall features (config/networks/paper_weld_beads.yaml, paper_deposit.yaml; "
             "docs/configuration.md), per drivetrain. While a roller is on a feature (the body centre within the "
             "roller row's half span and a roller radius of it): whether the robot got past it, how far the modules' "
             "front and rear ends went in beyond their compression just before it (the largest over the modules), "
             "the largest tilt, how far each track's speed (0.5 s smoothed) dipped below its speed just before, the "
             "slip distance and friction work summed over the tracks, and the motor's peak torque. At a joint of a "
             "straight and a bend the bend's own compression is in these numbers.", ""]
    for drivetrain in dict.fromkeys(r["drivetrain"] for r in rows):
        body = [[r["scenario"], fmt(r["mu_deg"], 1, 0), _cell(r["feature"]), r["verdict"],
                 fmt(r["front_rise_m"], 1000), fmt(r["rear_rise_m"], 1000),
                 fmt(math.degrees(r["tilt_peak_rad"]) if math.isfinite(r["tilt_peak_rad"]) else math.nan),
                 " / ".join(fmt(x, 1000, 1) for x in r["speed_dip_mps"]), fmt(r["slip_distance_m"], 1000, 1),
                 fmt(r["friction_work_j"], 1, 3), fmt(r["motor_torque_peak_nm"], 1, 3)]
                for r in rows if r["drivetrain"] == drivetrain]
        lines += [f"### `{drivetrain}`", "",
                  markdown_table(["scenario", "mu (deg)", "feature", "result", "front in (mm)", "rear in (mm)",
                                  "peak tilt (deg)", "speed dip A / B / C (mm/s)", "slip dist. (mm)",
                                  "friction work (J)", "peak motor torque (N m)"], body), ""]
    for run in _obstacle_figure_runs(runs):
        fig = _figure(figures, f"{run.facts.name}_{OBSTACLE_FIGURE}", f"{run.facts.name}: the modules over the "
                      "wall features")
        if fig:
            lines += [fig, ""]
    return lines


def _obstacle_figure_runs(runs: Sequence[ReportRun]) -> list[ReportRun]:
    """The analysed 3-OOD run of each obstacle scenario."""
    return [run for run in runs if run.facts.family == OBSTACLE_FAMILY and run.result is not None
            and run.facts.drivetrain == REPRODUCTION_DRIVETRAIN and run.result.crossings]


def _smoothing(run: ReportRun) -> str:
    assert run.result is not None
    return f"{run.result.options.smoothing:g} s"


def _mu(mu: float) -> str:
    return f"mu = {mu:g} deg"


def _where(row: Mapping[str, Any]) -> str:
    where = _mu(row["mu_deg"]) if row["family"] == PAPER_FAMILY else f"{row['scenario']} ({_mu(row['mu_deg'])})"
    return f"`{row['drivetrain']}` at {where}"


def findings(targets: Sequence[Mapping[str, Any]], drivetrains: Sequence[Mapping[str, Any]],
             runs: Sequence[ReportRun], measured: Sequence[Mapping[str, Any]] = ()) -> list[str]:
    """Statements computed from the rows (each one only when its numbers exist); `measured`: target_rows at
    the measured orientation."""
    out: list[str] = []
    out += range_findings(reproduction_rows(runs))
    for rows, what in ((targets, "Paper reproduction (3-OOD)"),
                       (measured, "The same at the measured orientation")):
        judged = [r for r in rows if r["passed"] is not None]
        if not judged:
            continue
        failed = [r for r in judged if not r["passed"]]
        text = (f"{what}: {len(judged) - len(failed)} of {len(judged)} rows meet the target "
                f"(APE <= {paper.TARGET_APE['straights']:g}% in straights, <= {paper.TARGET_APE['bends']:g}% in "
                "bends)")
        if failed:
            text += "; missed: " + ", ".join(f"{_mu(r['mu_deg'])} {r['group']} {fmt(r['ape_pct'])}%" for r in failed)
        out.append(text + ".")
    bends = [r for r in drivetrains if r["group"] == "bends" and math.isfinite(r["max_abs_slip"])]
    if bends:
        worst = max(bends, key=lambda r: r["max_abs_slip"])
        out.append(f"Largest |slip ratio| in the bends: {fmt(worst['max_abs_slip'], 1, 3)} (track "
                   f"{worst['max_abs_slip_track'].removeprefix('track_').upper()}) with {_where(worst)}.")
        paper_bends = [r for r in bends if r["family"] == PAPER_FAMILY]
        by_dt: dict[str, list[Mapping[str, Any]]] = {}
        for r in paper_bends:
            by_dt.setdefault(r["drivetrain"], []).append(r)
        if len(by_dt) > 1:
            mean_slip = {dt: float(np.mean([r["max_abs_slip"] for r in rs])) for dt, rs in by_dt.items()}
            out.append("Bend slip on the paper network (max |slip ratio| of a track, mean over the "
                       "orientations), smallest first: "
                       + ", ".join(f"`{dt}` {fmt(v, 1, 3)}" for dt, v in sorted(mean_slip.items(),
                                                                                key=lambda kv: kv[1])) + ".")
            work = {dt: float(np.nansum([r["friction_work_j"] for r in rs])) for dt, rs in by_dt.items()}
            ref = work.get(REPRODUCTION_DRIVETRAIN)
            parts = []
            for dt, w in sorted(work.items(), key=lambda kv: kv[1]):
                ratio = f" ({w / ref:.1f}x the 3-OOD's)" if ref and dt != REPRODUCTION_DRIVETRAIN and ref > 0 else ""
                parts.append(f"`{dt}` {fmt(w, 1, 3)} J{ratio}")
            out.append("Friction work in the bends of the paper network, summed over the orientations: "
                       + ", ".join(parts) + ".")
            ape = {dt: float(np.nanmean([r["ape_pct"] for r in rs])) for dt, rs in by_dt.items()
                   if np.any(np.isfinite([r["ape_pct"] for r in rs]))}
            if ape:
                out.append("APE of the bend speeds against Kim's theory (mean over tracks and orientations), "
                           "closest first: " + ", ".join(f"`{dt}` {fmt(v)}%" for dt, v in
                                                         sorted(ape.items(), key=lambda kv: kv[1])) + ".")
    predefined = [r for r in drivetrains if r["drivetrain"] == "predefined" and r["group"] == "bends"
                  and r["family"] == PAPER_FAMILY]
    if predefined:
        design = next((run.facts.design_orientation_deg for run in runs if run.facts.drivetrain == "predefined"
                       and run.facts.design_orientation_deg is not None), None)
        head = "`predefined`" + (f" (bend speeds computed for {_mu(design)})" if design is not None else "")
        out.append(f"{head}: bend APE " + ", ".join(f"{fmt(r['ape_pct'])}% at {_mu(r['mu_deg'])}" for r in
                                                   sorted(predefined, key=lambda r: r["mu_deg"])) + ".")
    low = [r for r in drivetrains if r["family"] == LOW_FRICTION_FAMILY and r["group"] == "bends"]
    if low:
        out.append("Low-friction bends: " + ", ".join(
            f"`{r['drivetrain']}` slip distance {fmt(r['slip_distance_m'], 1000, 1)} mm, friction work "
            f"{fmt(r['friction_work_j'], 1, 3)} J, "
            + ("reached the end" if r["completed"] else "did NOT reach the end")
            for r in low) + ".")
    analysed = {r["run"]: r for r in drivetrains}
    incomplete = [r for r in analysed.values() if not r["completed"]]
    if analysed:
        out.append("Every analysed run reached the end of the network." if not incomplete else
                   "Runs that did not reach the end: " + ", ".join(f"`{r['run']}`" for r in incomplete) + ".")
    failed_runs = [run.facts.name for run in runs if not run.facts.ok or run.result is None]
    if failed_runs:
        out.append("Runs failed or not analysed (see the run table): " + ", ".join(f"`{n}`" for n in failed_runs)
                   + ".")
    return out


def range_widths(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Mean width (m/s) of the paper's bend ranges and of each of ours over the same rows (those the paper gives a
    range for): the whole-section min-max, the raw 5-95 % and the smoothed 5-95 % of the steady window."""
    rows = [r for r in rows if r["paper_range_mps"] is not None and r["group"] == "bends"]
    keys = {"paper": "paper_range_mps", "whole min-max": "range_mps", "raw 5-95 %": "p05_p95_mps",
            "smoothed 5-95 %": "smoothed_p05_p95_mps"}
    widths = {name: [r[key][1] - r[key][0] for r in rows] for name, key in keys.items()}
    return {name: float(np.mean(w)) for name, w in widths.items() if w and np.all(np.isfinite(w))}


def range_findings(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Which of our spreads compares with the paper's min-max ranges: the one closest in mean width."""
    widths = range_widths(rows)
    if "paper" not in widths or len(widths) < 2:
        return []
    ours = {name: w for name, w in widths.items() if name != "paper"}
    closest = min(ours, key=lambda name: abs(ours[name] - widths["paper"]))
    return [f"The paper's bend ranges are {fmt(widths['paper'], 1000, 1)} mm/s wide on average; ours over the same "
            "rows: " + ", ".join(f"{name} {fmt(w, 1000, 1)} mm/s" for name, w in ours.items())
            + f". The closest is our {closest}: the paper's ranges compare with that, not with the others."]


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _range_text(r: tuple[float, float] | None) -> str:
    if r is None:
        return "-"
    a, b = fmt(r[0], 1000), fmt(r[1], 1000)
    return "-" if a == "-" else f"{a} - {b}"


def _paper_ape_text(row: Mapping[str, Any]) -> str:
    if math.isfinite(row["paper_ape_pct"]):
        return fmt(row["paper_ape_pct"], 1, 1)
    if math.isfinite(row["paper_ape_bound_pct"]):
        return f"< {fmt(row['paper_ape_bound_pct'], 1, 1)}"
    return "-"


def _verdict(passed: bool | None) -> str:
    return "n/a" if passed is None else ("**pass**" if passed else "**FAIL**")


def _run_table(runs: Sequence[ReportRun]) -> str:
    header = ["run", "scenario", "drivetrain", "mu (deg)", "status", "wall (s)", "bag / log"]
    body = []
    for run in runs:
        f = run.facts
        if not f.ok:
            status = f"FAILED: {f.error}" + ("; bag analysed" if run.result is not None else "")
        elif run.result is None:
            status = f"analysis failed: {run.analysis_error}"
        else:
            status = "ok"
        where = f"`{f.bag}`" + (f", log `{f.log}`" if f.log is not None and (not f.ok or run.result is None) else "")
        body.append([f.name, f.scenario, f.drivetrain, fmt(f.orientation_deg, 1, 0), _cell(status),
                     fmt(f.wall_time, 1, 0), where])
    return markdown_table(header, body)


def _figure(figures: Mapping[str, str], key: str, caption: str) -> str:
    return f"![{caption}]({figures[key]})" if key in figures else ""


def _bend_orientations(runs: Sequence[ReportRun]) -> dict[float, float]:
    """deg, per commanded orientation: the circular mean of the measured mu while the robot is in a bend."""
    out = {}
    for mu, run in _paper_runs(runs).items():
        result = run.result
        if result is None:
            continue
        kinds = np.array([result.params.network.sections[i].kind for i in result.section])
        mask = kinds == "bend"
        if np.any(mask):
            out[mu] = math.degrees(float(np.angle(np.exp(1j * result.data.mu[mask]).mean()))) % 360.0
    return out


def render_results(runs: Sequence[ReportRun], facts: SweepFacts, figures: Mapping[str, str] | None = None) -> str:
    """The whole of docs/results.md. `figures`: figure key (e.g. 'paper_mu0_ood3_speeds', 'drivetrains') ->
    path relative to the Markdown file."""
    figures = figures or {}
    ok = sum(1 for r in runs if r.facts.ok and r.result is not None)
    lines = [
        "# Results: the paper reproduced, and the drivetrains compared",
        "",
        "Generated by `mpc3_bringup.sweep` - do not edit by hand; rerun the command below.",
        "",
        f"- command: `{facts.command}`",
        f"- git revision: `{facts.revision}`",
        f"- date: {facts.date}",
        f"- machine: {facts.machine}",
        f"- runs: {ok} of {len(runs)} ran and were analysed; bags in `{facts.runs_dir}`",
    ]
    if facts.max_sim_time is not None:
        lines.append(f"- **sim time limited to {facts.max_sim_time:g} s** (quick sweep): the runs do not cover "
                     "the whole network, so these numbers are not a reproduction")
    lines += ["", "## Runs", "", _run_table(runs), ""]

    lines += ["## Paper reproduction (3-OOD)", "",
              "Ours: the mean track surface speed while the whole body is inside a section (steady window), "
              "against Kim et al.'s theory at our own v (the mean of the three track speeds), and the paper's "
              "theory and MSC Adams values. Min-max: the bends over the whole section (as the paper's ranges), "
              "the straights over the steady window. sd and 5-95 %: the spread over the steady window, of the raw "
              "30 Hz samples and after a centred moving average (which of ours compares with the paper's "
              "ranges: see the findings). Speeds in mm/s.", ""]
    repro = reproduction_rows(runs)
    paper_runs = _paper_runs(runs)
    if not repro:
        lines += ["No analysed 3-OOD run of the paper network.", ""]
    for mu, run in paper_runs.items():
        rows = [r for r in repro if r["mu_deg"] == mu]
        lines += [f"### {_mu(mu)}", ""]
        body = [[r["group"], r["track"].removeprefix("track_").upper(), fmt(r["sim_mps"], 1000),
                 fmt(r["theory_mps"], 1000), fmt(r["paper_theory_mps"], 1000), fmt(r["paper_sim_mps"], 1000),
                 fmt(r["ape_pct"]), _paper_ape_text(r), _range_text(r["range_mps"]),
                 fmt(r["std_mps"], 1000), _range_text(r["p05_p95_mps"]), _range_text(r["smoothed_p05_p95_mps"]),
                 _range_text(r["paper_range_mps"])] for r in rows]
        lines += [markdown_table(["group", "track", "ours", "theory (our v)", "paper theory", "paper sim",
                                  "APE ours (%)", "APE paper (%)", "min-max ours", "sd ours", "5-95 % ours",
                                  f"5-95 % ours, {_smoothing(run)}", "min-max paper"], body), ""]
        assert run.result is not None
        lines += [f"Every section of this run, the worst track first. {SPEED_LEGEND}", "",
                  speed_markdown(run.result), ""]
        for kind in RUN_FIGURES:
            fig = _figure(figures, f"{run.facts.name}_{kind}", f"{run.facts.name} {kind}")
            if fig:
                lines += [fig, ""]

    targets = target_rows(runs)
    if targets:
        lines += ["### Target", "",
                  "APE of the row: the mean over the three tracks of the APE of each track's mean speed (the "
                  "paper quotes one number per row).", ""]
        body = [[_mu(r["mu_deg"]), r["group"], fmt(r["ape_pct"]), fmt(r["ape_max_pct"]), _paper_ape_text(r),
                 f"<= {r['target_pct']:g}", _verdict(r["passed"])] for r in targets]
        lines += [markdown_table(["orientation", "group", "APE (%)", "worst track APE (%)", "paper APE (%)",
                                  "target (%)", "result"], body), ""]
    measured = target_rows(runs, measured_mu=True)
    if measured:
        lines += ["### Target at the measured orientation", "",
                  "The same rows with Kim's theory evaluated sample by sample at the orientation mu the sim "
                  "measured from the body pose, not at the commanded one: nothing holds the passive robot's "
                  "roll about its axis in the bends (docs/model.md), and each track's theoretical speed "
                  "follows its actual angle. Mean measured orientation while the body centre is in a bend "
                  "(less the commanded one, how far it rolled): "
                  + "; ".join(f"{_mu(mu)}: {fmt(m)} deg" for mu, m in _bend_orientations(runs).items()) + ".", ""]
        body = [[_mu(r["mu_deg"]), r["group"], fmt(r["ape_pct"]), fmt(r["ape_max_pct"]),
                 f"<= {r['target_pct']:g}", _verdict(r["passed"])] for r in measured]
        lines += [markdown_table(["orientation", "group", "APE (%)", "worst track APE (%)", "target (%)",
                                  "result"], body), ""]

    trav = traversal_rows(runs)
    if trav:
        lines += ["### Traversal time", "",
                  f"D_R / v with our D_R and v; the paper: {fmt(paper.ROBOT_PATH, 1000)} mm / "
                  f"{fmt(paper.TRACK_SPEED, 1000)} mm/s = {fmt(paper.expected_traversal_time())} s, and it reports "
                  f"about {paper.REPORTED_TRAVERSAL_TIME:g} s.", ""]
        body = [[_mu(r["mu_deg"]), fmt(r["measured_time_s"]), fmt(r["path_length_m"], 1000, 1),
                 fmt(r["nominal_speed_mps"], 1000), fmt(r["expected_time_s"]),
                 fmt(100.0 * (r["measured_time_s"] - r["expected_time_s"]) / r["expected_time_s"]),
                 fmt(r["paper_expected_time_s"]), fmt(r["paper_reported_time_s"], 1, 0),
                 "yes" if r["completed"] else f"no (s = {fmt(r['final_s_m'], 1000, 0)} mm)"] for r in trav]
        lines += [markdown_table(["orientation", "measured (s)", "D_R (mm)", "v (mm/s)", "D_R / v (s)",
                                  "difference (%)", "paper D_R / v (s)", "paper reported (s)", "completed"],
                                 body), ""]

    comp = compression_rows(runs)
    if comp:
        lines += ["### Spring compression", "",
                  f"Paper: {fmt(paper.PRELOAD_COMPRESSION, 1000)} mm preload in every module, "
                  f"+{fmt(paper.BEND_EXTRA_COMPRESSION, 1000, 1)} mm for the inner and outer modules in the "
                  "bends. Ours: steady-window means (mm).", ""]
        body = [[_mu(r["mu_deg"]), r["module"].upper(), fmt(r["straights_m"], 1000),
                 fmt(r["paper_preload_m"], 1000), fmt(r["bend_increase_m"], 1000),
                 "+" + fmt(r["paper_bend_extra_m"], 1000)] for r in comp]
        lines += [markdown_table(["orientation", "module", "straights", "paper preload", "bends minus straights",
                                  "paper bends extra"], body), ""]

    lines += ["## Drivetrain comparison", "",
              "Per run and section group: mean slip ratio per track (+ slip, - drag), the share of the time a track "
              "slips / is dragged (mean over tracks), slip distance and friction work (summed over the tracks), "
              "normal force (mean of the tracks' means, and the maximum), and the traversal time.", ""]
    dts = drivetrain_rows(runs)
    if dts:
        body = [[r["scenario"], r["drivetrain"], fmt(r["mu_deg"], 1, 0), r["group"],
                 " / ".join(fmt(x, 1, 3) for x in r["slip"]),
                 f"{fmt(r['slip_fraction'], 100, 0)} / {fmt(r['drag_fraction'], 100, 0)}",
                 fmt(r["slip_distance_m"], 1000, 1), fmt(r["friction_work_j"], 1, 3), fmt(r["ape_pct"]),
                 fmt(r["normal_force_mean_n"], 1, 1), fmt(r["normal_force_max_n"], 1, 1),
                 fmt(r["traversal_time_s"]), fmt(r["expected_time_s"])] for r in dts]
        lines += [markdown_table(["scenario", "drivetrain", "mu (deg)", "group", "slip ratio A / B / C",
                                  "slip / drag (% time)", "slip dist. (mm)", "friction work (J)", "APE (%)",
                                  "mean F_n (N)", "max F_n (N)", "traversal (s)", "D_R / v (s)"], body), ""]
        fig = _figure(figures, "drivetrains", "drivetrain comparison")
        if fig:
            lines += [fig, ""]
    else:
        lines += ["No analysed run.", ""]
    found = findings(targets, dts, runs, measured)
    if found:
        lines += ["### What the numbers show", ""] + [f"- {s}" for s in found] + [""]
    lines += _obstacle_section(runs, figures)
    return "\n".join(lines)


def drivetrain_figure(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Bars per condition (orientation / scenario) and drivetrain: bend slip, friction work, traversal time."""
    from mpc3_monitor.analysis.figures import _pyplot

    plt = _pyplot()
    conditions = list(dict.fromkeys((r["scenario"], r["mu_deg"]) for r in rows))
    drivetrains = list(dict.fromkeys(r["drivetrain"] for r in rows))
    bends = {(r["scenario"], r["mu_deg"], r["drivetrain"]): r for r in rows if r["group"] == "bends"}
    work: dict[tuple[str, float, str], float] = {}
    for r in rows:
        key = (r["scenario"], r["mu_deg"], r["drivetrain"])
        work[key] = work.get(key, 0.0) + (r["friction_work_j"] if math.isfinite(r["friction_work_j"]) else 0.0)
    panels = (("max |slip ratio| in the bends", lambda k: bends[k]["max_abs_slip"] if k in bends else np.nan),
              ("friction work, whole run (J)", lambda k: work.get(k, np.nan)),
              ("traversal time (s; no bar: did not reach the end)",
               lambda k: bends[k]["traversal_time_s"] if k in bends else np.nan))
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), layout="constrained")
    x = np.arange(len(conditions))
    width = 0.8 / max(len(drivetrains), 1)
    for ax, (title, value) in zip(axes, panels, strict=True):
        for j, dt in enumerate(drivetrains):
            y = [value((sc, mu, dt)) for sc, mu in conditions]
            ax.bar(x + (j - (len(drivetrains) - 1) / 2) * width, y, width, label=dt)
        ax.set_xticks(x, [f"{sc}\nmu {mu:g}" for sc, mu in conditions], fontsize=7)
        ax.set_title(title, fontsize=9)
    axes[0].legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


@dataclass
class WrittenReport:
    markdown: Path
    figures: dict[str, Path] = field(default_factory=dict)


def write_results(runs: Sequence[ReportRun], facts: SweepFacts, out_dir: Path,
                  figures: bool = True) -> WrittenReport:
    """out_dir/results.md, with the paper runs' figures copied and the drivetrain figure drawn to out_dir/figures/."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    written: dict[str, Path] = {}
    if figures:
        for run in _paper_runs(runs).values():
            assert run.result is not None
            for kind in RUN_FIGURES:
                src = next((p for p in run.result.files if p.name == f"{kind}.png"), None)
                if src is not None and src.is_file():
                    fig_dir.mkdir(parents=True, exist_ok=True)
                    written[f"{run.facts.name}_{kind}"] = Path(shutil.copyfile(src, fig_dir /
                                                                               f"{run.facts.name}_{kind}.png"))
        for run in _obstacle_figure_runs(runs):
            assert run.result is not None
            src = next((p for p in run.result.files if p.name == f"{OBSTACLE_FIGURE}.png"), None)
            if src is not None and src.is_file():
                fig_dir.mkdir(parents=True, exist_ok=True)
                key = f"{run.facts.name}_{OBSTACLE_FIGURE}"
                written[key] = Path(shutil.copyfile(src, fig_dir / f"{key}.png"))
        rows = drivetrain_rows(runs)
        if rows:
            written["drivetrains"] = drivetrain_figure(rows, fig_dir / "drivetrains.png")
    relative = {k: p.relative_to(out_dir).as_posix() for k, p in written.items()}
    md = out_dir / "results.md"
    md.write_text(render_results(runs, facts, relative), encoding="utf-8")
    return WrittenReport(md, written)
