"""Comparison of several runs: one row per bag x section group (straights, bends) x track."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .pipeline import BagResult
from .tables import fmt, markdown_table, section_rows, summary_row, write_csv

COMPARISON_COLUMNS: tuple[str, ...] = (
    "bag", "scenario", "drivetrain", "mu_deg", "group", "track", "sim_mean_mps", "theory_mps", "ape_pct",
    "band_error_pct", "slip_mean", "slip_fraction", "drag_fraction", "slip_distance_m", "friction_work_j",
    "max_normal_force_n", "traversal_time_s", "expected_time_s", "completed",
)


def comparison_rows(results: Sequence[BagResult]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for result in results:
        summary = summary_row(result)
        for row in section_rows(result):
            if row["section"] not in ("straights", "bends"):
                continue
            rows.append({
                "bag": result.name, "scenario": result.params.scenario, "drivetrain": row["drivetrain"],
                "mu_deg": row["mu_deg"], "group": row["section"], "track": row["track"],
                "sim_mean_mps": row["sim_mean_mps"], "theory_mps": row["theory_mps"], "ape_pct": row["ape_pct"],
                "band_error_pct": row["band_error_pct"], "slip_mean": row["slip_mean"],
                "slip_fraction": row["slip_fraction"],
                "drag_fraction": row["drag_fraction"], "slip_distance_m": row["slip_distance_m"],
                "friction_work_j": row["friction_work_j"], "max_normal_force_n": row["normal_force_max_n"],
                "traversal_time_s": summary["measured_time_s"], "expected_time_s": summary["expected_time_s"],
                "completed": summary["completed"],
            })
    return rows


def comparison_markdown(rows: Sequence[dict[str, Any]]) -> str:
    header = ["bag", "drivetrain", "mu (deg)", "group", "track", "sim (mm/s)", "theory (mm/s)", "APE (%)",
              "from band (%)", "slip ratio", "slip / drag (% of time)", "friction work (J)", "max normal force (N)",
              "traversal (s)", "D_R / v (s)"]
    body = [[r["bag"], r["drivetrain"], fmt(r["mu_deg"], 1, 1), r["group"], r["track"].removeprefix("track_").upper(),
             fmt(r["sim_mean_mps"], 1000), fmt(r["theory_mps"], 1000), fmt(r["ape_pct"]),
             fmt(r["band_error_pct"]) if r["group"] == "bends" else "", fmt(r["slip_mean"], 1, 3),
             f"{fmt(r['slip_fraction'], 100, 0)} / {fmt(r['drag_fraction'], 100, 0)}",
             fmt(r["friction_work_j"], 1, 3), fmt(r["max_normal_force_n"], 1, 1), fmt(r["traversal_time_s"]),
             fmt(r["expected_time_s"])] for r in rows]
    return "# Comparison\n\n" + markdown_table(header, body) + "\n"


def write_comparison(results: Sequence[BagResult], out_dir: Path) -> list[Path]:
    """comparison.csv and comparison.md in out_dir."""
    rows = comparison_rows(results)
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "comparison.md"
    md.write_text(comparison_markdown(rows), encoding="utf-8")
    return [write_csv(rows, COMPARISON_COLUMNS, out_dir / "comparison.csv"), md]
