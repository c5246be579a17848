"""A study's runs on a Dask cluster (dask.distributed): one task per run, run on a worker as a subprocess of the
`scenario` installed there, analysed there; the task returns the outcome, the per-section rows and the worker's
address, and the bag stays on the worker's disk under the runs folder (which may be a shared filesystem).

Each worker process holds one ROS domain for its whole life, claimed from its host's lock files
(mpc3_common.domains, the range $MPC3_DOMAIN_PURPOSE names, `sweep` by default), and discovery is localhost only:
runs on one host never see each other. A failed or stalled run is a result with its reason; a worker that dies
has its task run again on another one, once (the scheduler's `distributed.scheduler.allowed-failures`).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PURPOSE_VAR = "MPC3_DOMAIN_PURPOSE"
ALLOWED_FAILURES = 1        # a task whose worker died runs once more elsewhere

_claim: Any = None          # this worker process's domain lock


@dataclass(frozen=True)
class TaskResult:
    """What one run's task sends back."""

    name: str
    ok: bool
    error: str
    wall_time: float                       # s
    worker: str                            # the worker's address ("" when the task itself failed)
    sections: list[dict[str, str]] = field(default_factory=list)   # analysis sections.csv rows
    summary: dict[str, str] = field(default_factory=dict)          # its summary.csv row


def worker_domain() -> int:
    """The ROS domain of this worker process, claimed on its first run and held until it exits."""
    global _claim
    if _claim is None:
        from mpc3_common.domains import claim_domains

        _claim = claim_domains(os.environ.get(PURPOSE_VAR, "sweep"), 1)
    return _claim.ids[0]


def run_task(job: Any, inputs: Mapping[str, str], extra_args: Sequence[str], timeout: float | None,
             figures: bool) -> TaskResult:
    """On a worker: write the run's inputs (absolute path -> text) where the job's scenario expects them, run the
    installed `scenario` on this worker's domain, analyse the bag into <run>/analysis, and return the result."""
    from distributed import get_worker

    from mpc3_monitor.analysis import AnalysisError
    from mpc3_monitor.analysis.study_report import analyse_run

    from .ros2run import ExecutableNotFoundError, find_executable
    from .study import set_aside
    from .sweep import job_env, run_job

    worker = get_worker().address
    set_aside(job.bag)                        # a bag without an analysed outcome: an interrupted run
    for path, text in inputs.items():
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text, encoding="utf-8")
    try:
        executable = find_executable("mpc3_bringup", "scenario")
    except ExecutableNotFoundError as exc:
        return TaskResult(job.name, False, str(exc), 0.0, worker)
    argv = [str(executable), job.scenario, "--bag", str(job.bag), "--no-analysis", "--quiet", *extra_args]
    outcome = run_job(job, argv, job_env(os.environ, worker_domain()), timeout)
    error, sections, summary = outcome.error, [], {}
    if job.bag.exists():                      # a failed run's bag is analysed too: a stall is a result
        try:
            _, sections, summary = analyse_run(job.bag, figures)
        except AnalysisError as exc:
            error = error or f"analysis: {str(exc).splitlines()[0]}"
    return TaskResult(job.name, outcome.ok, error, outcome.wall_time, worker, sections, summary)


def local_cluster(workers: int) -> Any:
    """A LocalCluster of `workers` single-threaded processes on this machine (no dashboard). Its own logs are
    silenced below CRITICAL: a worker's heartbeat that meets the closed scheduler at shutdown logs an ERROR with
    a traceback, and a run's failures come back as results anyway."""
    import dask
    from distributed import LocalCluster

    dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES})
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.CRITICAL)


def run_on_cluster(client: Any, jobs: Sequence[Any], inputs: Mapping[str, Mapping[str, str]],
                   extra_args: Sequence[str], timeout: float | None, figures: bool, progress: bool
                   ) -> Iterator[TaskResult]:
    """Every job as a task on the client's cluster; each result as it arrives, so the caller records it before the
    next (a study interrupted later keeps it). The progress bar counts the runs done, failed and running."""
    from distributed import as_completed
    from tqdm import tqdm

    futures = {client.submit(run_task, job, inputs[job.name], list(extra_args), timeout, figures,
                             key=f"mpc3-run-{job.name}", pure=False): job for job in jobs}
    done = failed = 0
    with tqdm(total=len(jobs), unit="run", desc="study", disable=not progress, file=sys.stderr) as bar:
        for future in as_completed(futures):
            job = futures[future]
            try:
                result = future.result()
            except Exception as exc:          # the task itself failed (its worker died twice): a result too
                result = TaskResult(job.name, False, f"task failed: {type(exc).__name__}: {exc}", 0.0, "")
            done += 1
            failed += not result.ok
            bar.set_postfix_str(f"{failed} failed, {len(jobs) - done} running or queued", refresh=False)
            bar.update(1)
            yield result
