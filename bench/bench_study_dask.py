"""A 16-run design study three ways, measured in one benchmark run: `--jobs 1` (a LocalCluster of one worker), a
LocalCluster of two workers (the default engine), and a real `dask scheduler` with two `dask worker` processes on
this machine reached through `--scheduler`. Prints the wall times and their ratios, the per-run overhead that Dask
adds (target: under 1 s), and which workers ran runs. Run with the workspace sourced (`make bench` does):

    source ros2_ws/install/setup.bash && python bench/bench_study_dask.py [--max-sim-time 8]

The per-run overhead: over a configuration's whole wall time, the time its workers held no `scenario` subprocess,
per run: (wall x workers - the runs' own wall times) / runs. It includes the start of the cluster.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

STUDY = {"name": "bench_dask", "description": "4 drivetrains x 4 orientations on the paper network",
         "base": "paper_mu0", "axes": {"drivetrain": ["ood3", "rigid", "mrinspect", "predefined"],
                                       "orientation_deg": [0.0, 30.0, 60.0, 90.0]}}
TARGET_OVERHEAD = 1.0      # s per run


def run_study(args: list[str]) -> float:
    from mpc3_bringup import sweep

    t0 = time.perf_counter()
    code = sweep.main(args)
    if code not in (sweep.EXIT_OK, sweep.EXIT_FAILED):
        raise SystemExit(f"the study did not run (exit code {code})")
    return time.perf_counter() - t0


def outcomes(runs_dir: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(runs_dir.glob("*/outcome.json"))]


def overhead(wall: float, workers: int, results: list[dict]) -> float:
    return (wall * workers - sum(r["wall_time_s"] for r in results)) / max(len(results), 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-sim-time", type=float, default=8.0, help="sim seconds of every run (default 8)")
    a = ap.parse_args()
    from distributed import Client

    from mpc3_bringup.dask_engine import PURPOSE_VAR

    env = {**os.environ, PURPOSE_VAR: "bench"}
    os.environ[PURPOSE_VAR] = "bench"
    with tempfile.TemporaryDirectory(prefix="bench_study_dask_") as tmp_text:
        tmp = Path(tmp_text)
        study = tmp / "study.yaml"
        study.write_text(yaml.safe_dump({"study": STUDY}))
        common = ["--max-sim-time", f"{a.max_sim_time:g}", "--quiet", "--no-figures", "--out", str(tmp / "docs")]
        walls, results = {}, {}
        for name, jobs, folder in (("--jobs 1", 1, "jobs_1"), ("local cluster, 2 workers", 2, "local_2")):
            runs = tmp / folder
            walls[name] = run_study([str(study), "--jobs", str(jobs), "--runs-dir", str(runs), *common])
            results[name] = (jobs, outcomes(runs))
        dask_cli = Path(sys.executable).with_name("dask")
        scheduler_file = tmp / "scheduler.json"
        procs = [subprocess.Popen([str(dask_cli), "scheduler", "--scheduler-file", str(scheduler_file), "--host",
                                   "127.0.0.1", "--port", "0", "--no-dashboard"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        try:
            while not scheduler_file.is_file():
                time.sleep(0.1)
            procs += [subprocess.Popen([str(dask_cli), "worker", "--scheduler-file", str(scheduler_file),
                                        "--nthreads", "1", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL) for _ in range(2)]
            with Client(scheduler_file=str(scheduler_file), timeout=60) as client:
                client.wait_for_workers(2, timeout=120)
                address = client.scheduler.address
            name = "dask scheduler + 2 dask workers"
            runs = tmp / "scheduler"
            walls[name] = run_study([str(study), "--scheduler", address, "--runs-dir", str(runs), *common])
            results[name] = (2, outcomes(runs))
        finally:
            for proc in reversed(procs):
                proc.terminate()
                proc.wait(30)
    one = walls["--jobs 1"]
    print(f"study: {len(STUDY['axes']['drivetrain']) * len(STUDY['axes']['orientation_deg'])} runs of "
          f"{a.max_sim_time:g} s of sim each, {os.cpu_count()} CPU cores")
    worst = 0.0
    for name, wall in walls.items():
        workers, rs = results[name]
        per_run = overhead(wall, workers, rs)
        worst = max(worst, per_run)
        ran_on = sorted({r["worker"] for r in rs})
        print(f"  {name}: {wall:.1f} s wall ({one / wall:.2f}x --jobs 1), {sum(r['ok'] for r in rs)} of {len(rs)} "
              f"ran to a stop, Dask overhead {per_run:.2f} s per run, on {len(ran_on)} worker(s)")
    print(f"Dask overhead per run at most {worst:.2f} s (target < {TARGET_OVERHEAD:g} s): "
          f"{'met' if worst < TARGET_OVERHEAD else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
