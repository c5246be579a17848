"""The pure-physics paper run (bench_physics.py --mu 0) of this tree against the same run of a baseline commit,
interleaved in one shell (A, B, A, B ...) so that both meet the same load.

    python bench/bench_physics_baseline.py [--baseline f01837e] [--rounds 2] [--mu 0]

The baseline's tree is exported with `git archive` into a temporary folder and run with its own sources on
PYTHONPATH and this venv's Python. Prints each run's wall time of the stepping loop (bench/paper_run.py's
`wall_time`) and the ratio of the medians: how many times faster this tree's physics step is.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASELINE = "f01837e"         # the commit the speed target of the physics step is measured against
RESULT = re.compile(r"mu = +(?P<mu>[0-9.]+) deg: (?P<verdict>[^;]*); sim (?P<sim>[0-9.]+) s, wall (?P<wall>[0-9.]+) s")


def export(commit: str, into: Path) -> Path:
    """The tree of `commit` (its tracked files) under `into`."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", commit], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def source_path(tree: Path) -> str:
    """PYTHONPATH of a tree: each package folder under src/."""
    return os.pathsep.join(str(p) for p in sorted((tree / "src").iterdir()) if p.is_dir())


def run(tree: Path, mu: float) -> tuple[float, float, str]:
    """(sim s, wall s, verdict) of the tree's bench_physics.py at orientation mu."""
    env = {**os.environ, "PYTHONPATH": source_path(tree)}
    out = subprocess.run([sys.executable, str(tree / "bench" / "bench_physics.py"), "--mu", f"{mu:g}"], env=env,
                         capture_output=True, text=True, cwd=tree / "bench", check=False)
    found = RESULT.search(out.stdout)
    if found is None:
        raise RuntimeError(f"{tree}: bench_physics.py printed no result (exit {out.returncode}):\n"
                           f"{out.stdout[-2000:]}{out.stderr[-2000:]}")
    return float(found["sim"]), float(found["wall"]), found["verdict"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=BASELINE, help="commit to compare against (default %(default)s)")
    ap.add_argument("--rounds", type=int, default=2, help="A, B pairs (default %(default)s)")
    ap.add_argument("--mu", type=float, default=0.0, help="orientation in deg (default %(default)g)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mpc3-baseline-") as tmp:
        trees = {"this tree": REPO, f"baseline {args.baseline}": export(args.baseline, Path(tmp))}
        walls: dict[str, list[float]] = {name: [] for name in trees}
        for k in range(args.rounds):
            for name, tree in trees.items():
                sim, wall, verdict = run(tree, args.mu)
                walls[name].append(wall)
                print(f"round {k + 1}: {name:18s} sim {sim:.2f} s in {wall:.2f} s of wall time "
                      f"({sim / wall:.2f}x real time; {verdict})", flush=True)
    this, base = (statistics.median(w) for w in walls.values())
    print(f"physics step, paper run at mu = {args.mu:g}: this tree {this:.2f} s, baseline {args.baseline} "
          f"{base:.2f} s (medians of {args.rounds}): {base / this:.2f}x faster (target 2x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
