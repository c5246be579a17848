"""`ros2 run mpc3_monitor analyze BAG [BAG ...]`: the paper-style tables and figures of recorded runs.

A thin shell over mpc3_monitor.analysis; exit code 0 on success, 2 (one line on stderr, no traceback) for a
missing path, an empty, foreign or incomplete bag, a bad option or an unreadable config.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from mpc3_common.cli import EXIT_OK, ArgumentParser, UsageError, cli_main
from mpc3_common.cli_types import finite_float, non_negative_float, positive_float, positive_int

from .analysis.bag_reader import AnalysisError
from .analysis.pipeline import AnalysisOptions


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="analyze", description="Slip, drag and track-speed analysis of recorded MPC-III runs "
                "(rosbag2, MCAP or sqlite3): paper-style tables (CSV, Markdown) and PNG figures.")
    p.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 bag directory (or a bare .mcap / .db3 file)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <bag>/analysis/; with several bags "
                   "<common parent>/comparison/ for the comparison)")
    p.add_argument("--no-figures", action="store_true", help="tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table on stdout")
    p.add_argument("--network", metavar="FILE", help="network config (default: the bag's mpc3.network_config)")
    p.add_argument("--orientation-deg", type=finite_float, metavar="DEG",
                   help="orientation mu of the theory (default: the bag's mpc3.orientation_deg)")
    p.add_argument("--measured-mu", action="store_true",
                   help="theory at the mu measured in /mpc3/progress at every sample")
    p.add_argument("--robot", metavar="FILE", help="robot config, for L_R and D_s (default: the bag's)")
    p.add_argument("--speed", type=positive_float, metavar="M_PER_S",
                   help="robot speed v of the theory (default: mean of the three track speeds)")
    p.add_argument("--settle-margin", type=non_negative_float, default=AnalysisOptions.settle_margin, metavar="M",
                   help=f"trim this much (m) from both ends of every steady window "
                        f"(default {AnalysisOptions.settle_margin:g})")
    p.add_argument("--slip-threshold", type=non_negative_float, default=0.05, metavar="RATIO",
                   help="|slip ratio| above which a track slips or drags (default 0.05)")
    p.add_argument("--min-normal-force", type=non_negative_float, default=1.0, metavar="N",
                   help="normal force below which a track has no contact (default 1 N)")
    p.add_argument("--study", metavar="FILE", help="rebuild a design study's report from its bags alone: BAG is then "
                   "the study's runs folder (<runs>/<id>/bag), the report goes to --out (default <runs>/report)")
    p.add_argument("--run", type=positive_int, metavar="N",
                   help="a bag holding several runs (the sim reset, or started again while the monitor recorded): "
                        "analyse run N, counted from 1 (default: the last)")
    p.add_argument("--whole-bag", action="store_true",
                   help="analyse every sample; by default the analysis ends where the scenario runner stops a "
                        "run: at the first sample out of the pipe (either end), or at its stall verdict (the bag's "
                        "scenario)")
    return p


@cli_main("analyze", input_errors=(AnalysisError,))
def main(args: Sequence[str] | None = None) -> int:
    parsed = build_parser().parse_args(list(sys.argv[1:] if args is None else args))
    if parsed.measured_mu and parsed.orientation_deg is not None:
        raise UsageError("--measured-mu and --orientation-deg exclude each other")
    if parsed.study is not None:
        return rebuild_study(parsed, list(sys.argv[1:] if args is None else args))
    from .analysis import analyze_bags, print_report

    options = AnalysisOptions(
        network=parsed.network, orientation_deg=parsed.orientation_deg, measured_mu=parsed.measured_mu,
        robot=parsed.robot, speed=parsed.speed, settle_margin=parsed.settle_margin,
        slip_threshold=parsed.slip_threshold, min_normal_force=parsed.min_normal_force,
        figures=not parsed.no_figures, progress=not parsed.quiet and sys.stderr.isatty(),
        end_at_stop=not parsed.whole_bag, run=parsed.run)
    report = analyze_bags(parsed.bags, parsed.out, options)
    if not parsed.quiet:
        print_report(report)
    return EXIT_OK


def rebuild_study(parsed: argparse.Namespace, argv: list[str]) -> int:
    """`analyze --study FILE RUNS`: every run's bag analysed again, its outcome rewritten, the report written."""
    import datetime as dt
    import shlex
    from pathlib import Path

    from mpc3_common.config.study import load_study, study_file
    from mpc3_common.study_grid import expand

    from .analysis.study_report import read_record, rebuild_outcomes, write_study_report

    if len(parsed.bags) != 1:
        raise UsageError("--study takes one folder: the study's runs (<runs>/<id>/bag)")
    study = load_study(study_file(parsed.study))
    runs_dir = Path(parsed.bags[0])
    if not runs_dir.is_dir():
        raise AnalysisError(f"{runs_dir}: not a folder")
    analysed = rebuild_outcomes(study, runs_dir, figures=not parsed.no_figures)
    records = [read_record(runs_dir, run) for run in expand(study)]
    facts = {"command": f"`{shlex.join(['analyze', *argv])}`", "bags": f"`{runs_dir}` ({analysed} analysed again)",
             "date": dt.datetime.now().astimezone().isoformat(timespec="seconds")}
    md, *_ = write_study_report(study, records, facts, Path(parsed.out) if parsed.out else runs_dir / "report",
                                figures=not parsed.no_figures)
    if not parsed.quiet:
        print(f"study {study.name}: {analysed} of {len(records)} bags analysed; wrote {md}")
        if study.report == "results":     # results.md is the sweep's report (mpc3_bringup), written from the bags
            print(f"study {study.name}: its report is results.md: `sweep {parsed.study} --runs-dir {runs_dir}` "
                  "writes it from these bags (every analysed run has its outcome now, so nothing runs again)")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
