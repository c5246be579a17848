"""The paper sweep's wall time: the 16 runs of `sweep --no-obstacles` (4 drivetrains x mu = 0, 30, 60 on the paper
network, and the low-friction scenario per drivetrain) with `--jobs 2`, analysis and report included, beside the
pure-physics paper run (bench/paper_run.py) measured in the same invocation as this machine's yardstick.

    source ros2_ws/install/setup.bash && python bench/bench_sweep.py [--jobs 2] [--keep DIR]

Prints the sweep's wall time against the target (2 minutes), the mean wall time per run, and the pure-physics
run's real-time factor. The report goes to a temporary folder, not docs/.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_run import paper_run

TARGET = 120.0       # s, the whole 16-run sweep with --jobs 2


def main() -> int:
    from mpc3_bringup import sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--keep", type=Path, help="write the runs and the report here (default: a temporary folder)")
    args = ap.parse_args()
    pure = paper_run(0.0, control_rate_hz=30.0)
    print(f"pure physics, paper run at mu = 0: {pure.sim_time:.2f} s of sim in {pure.wall_time:.2f} s "
          f"({pure.sim_time / pure.wall_time:.2f}x real time)", flush=True)
    with tempfile.TemporaryDirectory(prefix="mpc3-bench-sweep-") as tmp:
        root = args.keep or Path(tmp)
        t0 = time.perf_counter()
        code = sweep.main(["--no-obstacles", "--jobs", str(args.jobs), "--runs-dir", str(root / "runs"),
                           "--out", str(root / "report"), "--quiet"])
        wall = time.perf_counter() - t0
        runs = sum(1 for p in (root / "runs").iterdir() if (p / "metadata.yaml").is_file())   # the bags
    if code not in (sweep.EXIT_OK, sweep.EXIT_FAILED):
        print(f"the sweep did not run (exit code {code})")
        return 1
    print(f"sweep --no-obstacles --jobs {args.jobs}: {runs} runs in {wall:.1f} s of wall time with analysis and "
          f"report ({wall / max(runs, 1):.1f} s per run); target {TARGET:.0f} s: "
          f"{'met' if wall <= TARGET else 'MISSED'} ({wall / TARGET:.2f}x the target)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
