"""Bag analysis as a library: `analyze_bags(paths, out_dir) -> AnalysisReport`, the CLI (analyze.py) is a shell.

    from mpc3_monitor.analysis import analyze_bags, print_report
    report = analyze_bags([bag], out_dir)        # reads, computes, writes tables (and figures)
    report.bags[0].stats, report.bags[0].traversal, report.comparison_rows ...
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from .bag_reader import AnalysisError, BagData, BagError, read_bag
from .pipeline import AnalysisOptions, BagResult, analyze_bag, analyze_data

__all__ = ["AnalysisError", "AnalysisOptions", "AnalysisReport", "BagData", "BagError", "BagResult",
           "analyze_bag", "analyze_bags", "analyze_data", "default_out_dir", "print_report", "read_bag"]


@dataclass
class AnalysisReport:
    bags: list[BagResult]
    comparison_rows: list[dict[str, Any]] = field(default_factory=list)
    comparison_dir: Path | None = None
    files: list[Path] = field(default_factory=list)  # every file written


def default_out_dir(bag: Path) -> Path:
    """`<bag>/analysis/` for a bag directory, `<file stem>_analysis/` beside a bare storage file."""
    return bag / "analysis" if bag.is_dir() else bag.with_name(bag.stem + "_analysis")


def _out_dirs(paths: Sequence[Path], out_dir: Path | None) -> tuple[list[Path], Path | None]:
    if len(paths) == 1:
        return [out_dir if out_dir is not None else default_out_dir(paths[0])], None
    if out_dir is None:
        common = Path(os.path.commonpath([str(p.resolve().parent) for p in paths]))
        return [default_out_dir(p) for p in paths], common / "comparison"
    dirs, seen = [], set()
    for p in paths:
        name, n = p.name, 1
        while name in seen:
            n += 1
            name = f"{p.name}_{n}"
        seen.add(name)
        dirs.append(out_dir / name)
    return dirs, out_dir


def analyze_bags(paths: Sequence[str | os.PathLike[str]], out_dir: str | os.PathLike[str] | None = None,
                 options: AnalysisOptions | None = None) -> AnalysisReport:
    """Analyse every bag, write its tables (and figures unless options.figures is false) and, for several
    bags, the comparison. Raises AnalysisError (one line) on the first bag that cannot be analysed."""
    from . import compare, figures, tables

    options = options or AnalysisOptions()
    bag_paths = [Path(p) for p in paths]
    if not bag_paths:
        raise AnalysisError("no bag given")
    results = [analyze_bag(p, options) for p in bag_paths]
    dirs, comparison_dir = _out_dirs(bag_paths, Path(out_dir) if out_dir is not None else None)
    report = AnalysisReport(bags=results, comparison_dir=comparison_dir)
    try:
        for result, directory in zip(results, dirs, strict=True):
            result.out_dir = directory
            result.files = tables.write_tables(result, directory)
            if options.figures:
                result.files += figures.bag_figures(result, directory)
            report.files += result.files
        if len(results) > 1:
            assert comparison_dir is not None
            report.comparison_rows = compare.comparison_rows(results)
            report.files += compare.write_comparison(results, comparison_dir)
            if options.figures:
                report.files += figures.comparison_figures(results, report.comparison_rows, comparison_dir)
    except OSError as exc:
        raise AnalysisError(f"cannot write the results: {exc.filename or ''}: {exc.strerror or exc}") from None
    return report


def print_report(report: AnalysisReport, file: TextIO | None = None) -> None:
    """The tables of every bag (Markdown) and, for several, the comparison, on `file` (stdout)."""
    from . import compare, tables

    out = file or sys.stdout
    for result in report.bags:
        print(tables.bag_markdown(result), file=out)
        if result.out_dir is not None:
            print(f"written to {result.out_dir}\n", file=out)
    if report.comparison_rows:
        print(compare.comparison_markdown(report.comparison_rows), file=out)
        print(f"written to {report.comparison_dir}", file=out)
