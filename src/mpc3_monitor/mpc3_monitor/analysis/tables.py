"""The paper-style table of one run: rows per section (and section group) and track, as CSV and Markdown."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpc3_common.interfaces import TRACK_NAMES
from mpc3_common.kinematics import angle_difference_deg, contact_band_error

from .pipeline import RIGID_THEORY, SMOOTHED, BagResult

# CSV columns (SI units, as the names say).
SECTION_COLUMNS: tuple[str, ...] = (
    "bag", "drivetrain", "mu_deg", "section", "kind", "track", "steady_samples", "steady_duration_s",
    "sim_mean_mps", "theory_mps", "ape_pct", "kim_error_pct", "rigid_theory_mps", "rigid_error_pct",
    "band_error_pct", "std_mps", "p05_mps", "p95_mps", "smoothed_std_mps", "smoothed_p05_mps", "smoothed_p95_mps",
    "min_mps", "max_mps", "whole_mean_mps", "whole_theory_mps",
    "whole_ape_pct", "whole_min_mps", "whole_max_mps", "ground_mean_mps", "slip_mean", "slip_fraction",
    "drag_fraction", "skid_mean_mps", "slip_distance_m", "friction_work_j", "compression_mean_m",
    "normal_force_mean_n", "normal_force_max_n", "mu_steady_mean_deg", "mu_steady_roll_deg",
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


@dataclass(frozen=True)
class SectionErrors:
    """Signed % errors of a window's mean track speeds, (3,) each: from Kim's law, from the rigid-row law, and from
    the band between them (kinematics.contact_band_error)."""

    kim: np.ndarray
    rigid: np.ndarray
    band: np.ndarray


def worst_first(kind: str, errors: SectionErrors) -> list[int]:
    """Track indices, the worst first: by the distance from the contact band in a bend (then from Kim's law, so
    that tracks inside the band come in the order of how far they are from it), from v in a straight; a track
    without a steady window last."""
    def badness(i: int) -> tuple[float, float]:
        band, kim = abs(errors.band[i]), abs(errors.kim[i])
        if not math.isfinite(kim):
            return (math.inf, math.inf)
        return (-band, -kim) if kind == "bend" else (-kim, 0.0)

    return sorted(range(len(errors.kim)), key=badness)


def section_errors(window: Any) -> SectionErrors:
    """The errors of a WindowStats (a section's steady or whole window)."""
    rigid = window.extras[RIGID_THEORY]
    with np.errstate(invalid="ignore", divide="ignore"):
        return SectionErrors(100.0 * (window.mean - window.theory_mean) / window.theory_mean,
                             100.0 * (window.mean - rigid) / rigid,
                             contact_band_error(window.mean, window.theory_mean, rigid))


def section_rows(result: BagResult) -> list[dict[str, Any]]:
    """One row per section and track, then per group (straights, bends) and track; in each, the worst track
    first (worst_first)."""
    rows: list[dict[str, Any]] = []
    mu = mu_degrees(result)
    for st in result.stats:
        totals = result.work.totals(list(st.indices))
        steady, whole = st.steady, st.whole
        errors = section_errors(steady)
        raw, smooth = steady.spreads["raw"], steady.spreads[SMOOTHED]
        for i in worst_first(st.kind, errors):
            rows.append({
                "bag": result.name, "drivetrain": result.params.drivetrain, "mu_deg": mu, "section": st.label,
                "kind": st.kind, "track": TRACK_NAMES[i], "steady_samples": steady.samples,
                "steady_duration_s": steady.duration, "sim_mean_mps": steady.mean[i],
                "theory_mps": steady.theory_mean[i], "ape_pct": steady.ape[i], "kim_error_pct": errors.kim[i],
                "rigid_theory_mps": steady.extras[RIGID_THEORY][i], "rigid_error_pct": errors.rigid[i],
                "band_error_pct": errors.band[i], "std_mps": raw.std[i], "p05_mps": raw.p05[i],
                "p95_mps": raw.p95[i], "smoothed_std_mps": smooth.std[i], "smoothed_p05_mps": smooth.p05[i],
                "smoothed_p95_mps": smooth.p95[i], "min_mps": steady.minimum[i],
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
                "mu_steady_mean_deg": math.degrees(steady.orientation.mean),
                "mu_steady_roll_deg": math.degrees(steady.orientation.roll),
            })
    return rows



def circular_mean_deg(angles: np.ndarray) -> float:
    """deg in [0, 360): the mean direction of `angles` (rad, NaN ignored; the reader unwraps them, so a plain mean
    of a run at mu = 0 can read 360.1); NaN without a finite angle."""
    a = np.asarray(angles, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return math.nan
    return math.degrees(float(np.angle(np.exp(1j * a).mean()))) % 360.0

def summary_row(result: BagResult) -> dict[str, Any]:
    tr = result.traversal
    totals = result.work.totals()
    fn = result.tracks.normal_force[result.running]
    time_error = (abs(tr.measured_time - tr.expected_time) / tr.expected_time * 100.0
                  if tr.measured_time is not None and math.isfinite(tr.expected_time) else float("nan"))
    return {
        "bag": result.name, "scenario": result.params.scenario, "drivetrain": result.params.drivetrain,
        "network": result.params.network_path.name, "mu_deg": mu_degrees(result),
        "mu_measured_mean_deg": circular_mean_deg(result.data.mu),
        "nominal_speed_mps": tr.nominal_speed, "path_length_m": tr.path_length, "expected_time_s": tr.expected_time,
        "measured_time_s": tr.measured_time if tr.measured_time is not None else float("nan"),
        "time_error_pct": time_error, "final_s_m": tr.final_s, "completed": tr.completed,
        "mean_speed_mps": tr.mean_speed, "mean_odom_speed_mps": tr.mean_odom_speed,
        "slip_distance_m": float(np.sum(totals["slip_distance"])),
        "friction_work_j": float(np.sum(totals["friction_work"])),
        "max_normal_force_n": float(np.nanmax(fn)) if fn.size and np.any(np.isfinite(fn)) else float("nan"),
    }


FEATURE_COLUMNS: tuple[str, ...] = (
    "bag", "drivetrain", "mu_deg", "feature", "kind", "verdict", "s_from_m", "s_to_m", "track",
    "front_rise_m", "rear_rise_m", "tilt_peak_rad", "normal_force_peak_n", "speed_dip_mps", "slip_distance_m",
    "friction_work_j", "motor_torque_peak_nm",
)


def feature_rows(result: BagResult) -> list[dict[str, Any]]:
    """One row per wall feature and track (module): what crossing it did (obstacles.FeatureCrossing)."""
    rows = []
    for c in result.crossings:
        for i, track in enumerate(TRACK_NAMES):
            rows.append({
                "bag": result.name, "drivetrain": result.params.drivetrain, "mu_deg": mu_degrees(result),
                "feature": c.label, "kind": c.kind, "verdict": c.verdict, "s_from_m": c.s_from, "s_to_m": c.s_to,
                "track": track, "front_rise_m": c.front_rise[i], "rear_rise_m": c.rear_rise[i],
                "tilt_peak_rad": c.tilt_peak[i], "normal_force_peak_n": c.normal_force_peak[i],
                "speed_dip_mps": c.speed_dip[i], "slip_distance_m": c.slip_distance[i],
                "friction_work_j": c.friction_work[i], "motor_torque_peak_nm": c.motor_torque_peak,
            })
    return rows


def feature_markdown(result: BagResult) -> str:
    """The wall features' table (mm, deg, N, mm/s, J, N m), one row per feature and module."""
    header = ["feature", "result", "module", "front in (mm)", "rear in (mm)", "peak tilt (deg)",
              "peak normal force (N)", "speed dip (mm/s)", "slip dist. (mm)", "friction work (J)",
              "peak motor torque (N m)"]
    body = [[row["feature"], row["verdict"], _track(row), fmt(row["front_rise_m"], 1000),
             fmt(row["rear_rise_m"], 1000), fmt(math.degrees(row["tilt_peak_rad"]) if math.isfinite(
                 row["tilt_peak_rad"]) else math.nan), fmt(row["normal_force_peak_n"], 1, 1),
             fmt(row["speed_dip_mps"], 1000), fmt(row["slip_distance_m"], 1000, 1), fmt(row["friction_work_j"], 1, 3),
             fmt(row["motor_torque_peak_nm"], 1, 3)] for row in feature_rows(result)]
    return markdown_table(header, body)


FEATURE_LEGEND = (
    "While a roller is on the feature (the body centre within the row's half span and a roller radius of it): "
    "how far each module's front and rear end went in beyond the lead-in's compression (the 0.1 m before), its "
    "largest tilt and normal force, how far its track's speed (0.5 s smoothed) dipped below the lead-in's, and the "
    "slip distance, friction work and the motor's peak torque there.")


def csv_cell(value: Any) -> Any:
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
            writer.writerow([csv_cell(row.get(c)) for c in columns])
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


def _label(row: dict[str, Any]) -> str:
    return f"**{row['section']}**" if row["section"] in ("straights", "bends") else row["section"]


def _track(row: dict[str, Any]) -> str:
    return row["track"].removeprefix("track_").upper()


def _signed(value: Any, digits: int = 2) -> str:
    text = fmt(value, 1, digits)
    return text if text == "-" or text.startswith("-") else "+" + text


def speed_markdown(result: BagResult) -> str:
    """Every section, the worst track first, then the groups the paper quotes (mm/s, %): the mean against Kim's law,
    the rigid-row law and the band between them, and the spread, raw and smoothed, over the steady window."""
    smoothing = f"{result.options.smoothing:g} s"
    header = ["section", "track", "sim (mm/s)", "Kim (mm/s)", "rigid row (mm/s)", "from Kim (%)",
              "from rigid row (%)", "from band (%)", "sd (mm/s)", "5-95 % (mm/s)", f"sd {smoothing} (mm/s)",
              f"5-95 % {smoothing} (mm/s)", "steady min-max (mm/s)", "whole min-max (mm/s)"]
    body = []
    for row in section_rows(result):
        bend = row["kind"] == "bend"
        body.append([
            _label(row), _track(row), fmt(row["sim_mean_mps"], 1000), fmt(row["theory_mps"], 1000),
            fmt(row["rigid_theory_mps"], 1000) if bend else "", _signed(row["kim_error_pct"]),
            _signed(row["rigid_error_pct"]) if bend else "", _signed(row["band_error_pct"]) if bend else "",
            fmt(row["std_mps"], 1000), _range(row["p05_mps"], row["p95_mps"]), fmt(row["smoothed_std_mps"], 1000),
            _range(row["smoothed_p05_mps"], row["smoothed_p95_mps"]), _range(row["min_mps"], row["max_mps"]),
            _range(row["whole_min_mps"], row["whole_max_mps"]) if bend else "",
        ])
    return markdown_table(header, body)


def contact_markdown(result: BagResult) -> str:
    """Per section and track (the same order as speed_markdown): slip, drag, slip distance, friction work and the
    springs' compression."""
    header = ["section", "track", "slip ratio", "slip / drag (% of time)", "slip dist. (mm)", "friction work (J)",
              "compression (mm)"]
    body = [[_label(row), _track(row), fmt(row["slip_mean"], 1, 3),
             f"{fmt(row['slip_fraction'], 100, 0)} / {fmt(row['drag_fraction'], 100, 0)}",
             fmt(row["slip_distance_m"], 1000, 1), fmt(row["friction_work_j"], 1, 3),
             fmt(row["compression_mean_m"], 1000)] for row in section_rows(result)]
    return markdown_table(header, body)


def orientation_markdown(result: BagResult) -> str:
    """Per section and group: the measured orientation's mean over the steady window, how far it is off the
    theory's, and how far the robot rolled about the pipe axis in the window (a group: over its sections)."""
    header = ["section", "measured mu (deg)", "off the theory's (deg)", "roll in the window (deg)"]
    theory_mu = mu_degrees(result)
    body = []
    for st in result.stats:
        o = st.steady.orientation
        mean = math.degrees(o.mean)
        label = f"**{st.label}**" if st.is_group else st.label
        body.append([label, fmt(mean, 1, 1), _signed(angle_difference_deg(mean, theory_mu), 1),
                     _signed(math.degrees(o.roll), 2)])
    return markdown_table(header, body)


SPEED_LEGEND = (
    "Means over each section's steady window (the whole body inside it), the worst track first: in a bend by its "
    "distance from the band between Kim et al.'s law (contact at the track's middle) and the rigid-row law "
    "(contact under the touching rollers), both at the run's orientation and v; a speed inside the band is no "
    "error. sd and 5-95 %: the spread of the 30 Hz samples over the steady window, raw and after a centred moving "
    "average; the bends' whole min-max includes the entry and exit.")


ORIENTATION_LEGEND = (
    "The orientation mu measured from the body's pose (track A's angle from the local frame's n) over each "
    "section's steady window: its mean, how far that is off the orientation the theory takes, and how far the "
    "robot rolled about the pipe axis while in the window.")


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
    text = (f"# {result.name}\n\n{summary_markdown(result)}\n\n## Track speeds\n\n{SPEED_LEGEND}\n\n"
            f"{speed_markdown(result)}\n\n## Orientation\n\n{ORIENTATION_LEGEND}\n\n{orientation_markdown(result)}\n\n"
            f"## Contact\n\n{contact_markdown(result)}\n")
    if result.crossings:
        text += f"\n## Wall features\n\n{FEATURE_LEGEND}\n\n{feature_markdown(result)}\n"
    return text


def write_tables(result: BagResult, out_dir: Path) -> list[Path]:
    """sections.csv, summary.csv, features.csv (with wall features) and table.md in out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_csv(section_rows(result), SECTION_COLUMNS, out_dir / "sections.csv"),
             write_csv([summary_row(result)], SUMMARY_COLUMNS, out_dir / "summary.csv")]
    if result.crossings:
        files.append(write_csv(feature_rows(result), FEATURE_COLUMNS, out_dir / "features.csv"))
    md = out_dir / "table.md"
    md.write_text(bag_markdown(result), encoding="utf-8")
    files.append(md)
    return files
