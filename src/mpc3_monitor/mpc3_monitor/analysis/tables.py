"""The paper-style table of one run: rows per section (and section group) and track, as CSV and Markdown."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mpc3_common.interfaces import TRACK_NAMES

from .pipeline import BagResult

# CSV columns (SI units, as the names say).
SECTION_COLUMNS: tuple[str, ...] = (
    "bag", "drivetrain", "mu_deg", "section", "kind", "track", "steady_samples", "steady_duration_s",
    "sim_mean_mps", "theory_mps", "ape_pct", "min_mps", "max_mps", "whole_mean_mps", "whole_theory_mps",
    "whole_ape_pct", "whole_min_mps", "whole_max_mps", "ground_mean_mps", "slip_mean", "slip_fraction",
    "drag_fraction", "skid_mean_mps", "slip_distance_m", "friction_work_j", "compression_mean_m",
    "normal_force_mean_n", "normal_force_max_n",
)
SUMMARY_COLUMNS: tuple[str, ...] = (
    "bag", "scenario", "drivetrain", "network", "mu_deg", "mu_measured_mean_deg", "nominal_speed_mps",
    "path_length_m", "expected_time_s", "measured_time_s", "time_error_pct", "final_s_m", "completed",
    "mean_speed_mps", "mean_odom_speed_mps", "slip_distance_m", "friction_work_j", "max_normal_force_n",
)


def mu_degrees(result: BagResult) -> float:
    """The orientation of the theory in degrees (the mean of the measured mu when the theory follows it)."""
    if result.params.orientation is not None:
        return math.degrees(result.params.orientation)
    return math.degrees(float(np.mean(result.mu_theory)))


def section_rows(result: BagResult) -> list[dict[str, Any]]:
    """One row per section and track, then per group (straights, bends) and track."""
    rows: list[dict[str, Any]] = []
    mu = mu_degrees(result)
    for st in result.stats:
        totals = result.work.totals(list(st.indices))
        steady, whole = st.steady, st.whole
        for i, track in enumerate(TRACK_NAMES):
            rows.append({
                "bag": result.name, "drivetrain": result.params.drivetrain, "mu_deg": mu, "section": st.label,
                "kind": st.kind, "track": track, "steady_samples": steady.samples,
                "steady_duration_s": steady.duration, "sim_mean_mps": steady.mean[i],
                "theory_mps": steady.theory_mean[i], "ape_pct": steady.ape[i], "min_mps": steady.minimum[i],
                "max_mps": steady.maximum[i], "whole_mean_mps": whole.mean[i],
                "whole_theory_mps": whole.theory_mean[i], "whole_ape_pct": whole.ape[i],
                "whole_min_mps": whole.minimum[i], "whole_max_mps": whole.maximum[i],
                "ground_mean_mps": steady.extras["ground_speed"][i], "slip_mean": steady.extras["slip"][i],
                "slip_fraction": steady.extras["slip_fraction"][i],
                "drag_fraction": steady.extras["drag_fraction"][i], "skid_mean_mps": steady.extras["skid_speed"][i],
                "slip_distance_m": totals["slip_distance"][i], "friction_work_j": totals["friction_work"][i],
                "compression_mean_m": steady.extras["compression"][i],
                "normal_force_mean_n": whole.extras["normal_force"][i],
                "normal_force_max_n": whole.extras_max["normal_force"][i],
            })
    return rows


def summary_row(result: BagResult) -> dict[str, Any]:
    tr = result.traversal
    totals = result.work.totals()
    fn = result.tracks.normal_force[result.running]
    time_error = (abs(tr.measured_time - tr.expected_time) / tr.expected_time * 100.0
                  if tr.measured_time is not None and math.isfinite(tr.expected_time) else float("nan"))
    return {
        "bag": result.name, "scenario": result.params.scenario, "drivetrain": result.params.drivetrain,
        "network": result.params.network_path.name, "mu_deg": mu_degrees(result),
        "mu_measured_mean_deg": math.degrees(float(np.nanmean(result.data.mu))),
        "nominal_speed_mps": tr.nominal_speed, "path_length_m": tr.path_length, "expected_time_s": tr.expected_time,
        "measured_time_s": tr.measured_time if tr.measured_time is not None else float("nan"),
        "time_error_pct": time_error, "final_s_m": tr.final_s, "completed": tr.completed,
        "mean_speed_mps": tr.mean_speed, "mean_odom_speed_mps": tr.mean_odom_speed,
        "slip_distance_m": float(np.sum(totals["slip_distance"])),
        "friction_work_j": float(np.sum(totals["friction_work"])),
        "max_normal_force_n": float(np.nanmax(fn)) if fn.size and np.any(np.isfinite(fn)) else float("nan"),
    }


def _csv_value(value: Any) -> Any:
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(float(value)) else repr(float(value))
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_csv(rows: Iterable[dict[str, Any]], columns: Sequence[str], path: Path) -> Path:
    """CSV with a header; NaN and None become empty cells."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_value(row.get(c)) for c in columns])
    return path


def fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    """A number for a Markdown cell: scaled, rounded, '-' for NaN / None."""
    if value is None:
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    try:
        x = float(value) * scale
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(x):
        return "-"
    return f"{round(x, digits) + 0.0:.{digits}f}"  # + 0.0: no "-0.00"


def markdown_table(header: Sequence[str], body: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def _range(lo: Any, hi: Any) -> str:
    a, b = fmt(lo, 1000, 1), fmt(hi, 1000, 1)
    return "-" if a == "-" else f"{a} - {b}"


def section_markdown(result: BagResult) -> str:
    """The paper-style table (mm/s, mm) with the straights/bends rows and the traversal line."""
    header = ["section", "track", "sim (mm/s)", "theory (mm/s)", "APE (%)", "steady min-max (mm/s)",
              "whole min-max (mm/s)", "slip ratio", "slip / drag (% of time)", "slip dist. (mm)",
              "friction work (J)", "compression (mm)"]
    body = []
    for row in section_rows(result):
        whole = _range(row["whole_min_mps"], row["whole_max_mps"]) if row["kind"] == "bend" else ""
        body.append([
            f"**{row['section']}**" if row["section"] in ("straights", "bends") else row["section"],
            row["track"].removeprefix("track_").upper(), fmt(row["sim_mean_mps"], 1000), fmt(row["theory_mps"], 1000),
            fmt(row["ape_pct"]), _range(row["min_mps"], row["max_mps"]), whole, fmt(row["slip_mean"], 1, 3),
            f"{fmt(row['slip_fraction'], 100, 0)} / {fmt(row['drag_fraction'], 100, 0)}",
            fmt(row["slip_distance_m"], 1000, 1), fmt(row["friction_work_j"], 1, 3),
            fmt(row["compression_mean_m"], 1000),
        ])
    return markdown_table(header, body)


def summary_markdown(result: BagResult) -> str:
    s = summary_row(result)
    tr = result.traversal
    lines = [
        f"- scenario `{s['scenario']}`, drivetrain `{s['drivetrain']}`, network `{s['network']}`, "
        f"theory at mu = {fmt(s['mu_deg'], 1, 1)} deg ({result.params.sources.get('orientation', '')}), "
        f"measured mean mu = {fmt(s['mu_measured_mean_deg'], 1, 1)} deg",
        f"- v = {fmt(s['nominal_speed_mps'], 1000)} mm/s ({result.params.sources.get('speed', '')}); "
        f"D_R = {fmt(s['path_length_m'], 1000, 1)} mm; D_R / v = {fmt(s['expected_time_s'])} s",
        f"- traversal: {fmt(s['measured_time_s'])} s measured from the first movement to s = "
        f"{fmt(tr.s_end, 1000, 1)} mm (expected from the start s = {fmt(tr.s_begin, 1000, 1)} mm: "
        f"{fmt(tr.expected_time_from_start)} s), " + ("completed" if tr.completed else
                                                      f"NOT completed, final s = {fmt(tr.final_s, 1000, 1)} mm"),
        f"- robot speed: {fmt(s['mean_speed_mps'], 1000)} mm/s along the centreline, "
        f"{fmt(s['mean_odom_speed_mps'], 1000)} mm/s from /odom",
        f"- totals: slip distance {fmt(s['slip_distance_m'], 1000, 1)} mm, friction work "
        f"{fmt(s['friction_work_j'], 1, 3)} J, max normal force {fmt(s['max_normal_force_n'], 1, 1)} N",
    ]
    lines += [f"- warning: {w}" for w in result.warnings]
    return "\n".join(lines)


def bag_markdown(result: BagResult) -> str:
    return f"# {result.name}\n\n{summary_markdown(result)}\n\n{section_markdown(result)}\n"


def write_tables(result: BagResult, out_dir: Path) -> list[Path]:
    """sections.csv, summary.csv and table.md in out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_csv(section_rows(result), SECTION_COLUMNS, out_dir / "sections.csv"),
             write_csv([summary_row(result)], SUMMARY_COLUMNS, out_dir / "summary.csv")]
    md = out_dir / "table.md"
    md.write_text(bag_markdown(result), encoding="utf-8")
    files.append(md)
    return files
