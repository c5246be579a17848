"""Run node executables in tests the way `ros2 run` would, and stop them with a signal, bounded."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from mpc3_bringup.ros2run import ros2_run_command, start


class NodeProcess:
    """One node process started from the installed workspace; use as a context manager."""

    def __init__(self, package: str, executable: str, env: dict[str, str], log_dir: Path,
                 cwd: Path | None = None, **command_kwargs):
        self.argv = ros2_run_command(package, executable, env=env, **command_kwargs)
        self.log_path = Path(log_dir) / f"{executable}.{os.getpid()}.{id(self)}.log"
        self.proc = start(self.argv, env, self.log_path, cwd=cwd)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        """Send `sig` and wait for the exit code; SIGKILL (and fail loudly) if it does not exit in time."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
                raise AssertionError(f"{self.argv[0]} ignored signal {sig} for {timeout} s:\n{self.log()}") from None
        return self.proc.returncode

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
