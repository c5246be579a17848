"""ROS_DOMAIN_ID ranges: each kind of user of this machine's DDS draws from its own, and a process locks the ids it
uses, so a test session, a sweep and a benchmark running side by side never share a domain.

Localhost-only discovery does not separate two processes on one domain: only a different domain id does. The
locks are advisory `flock`s on one file per id in a shared folder; the kernel drops them when their process exits,
so a killed session never leaves an id taken.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

MAX_DOMAIN_ID = 101          # the largest ROS_DOMAIN_ID whose DDS ports are valid on Linux
# 0 stays the users' (the ROS 2 default); the rest is split by purpose
RANGES: dict[str, range] = {
    "tests": range(1, 40),          # make test / make test-slow: each session locks a block of its own
    "sweep": range(40, 72),         # make sweep and the studies: one id per run at once
    "validation": range(72, 90),    # the validation matrix
    "bench": range(90, MAX_DOMAIN_ID + 1),
}
LOCK_DIR_VAR = "MPC3_DOMAIN_LOCK_DIR"


class DomainsBusyError(RuntimeError):
    """Every block of the requested size in a range is held by other processes."""


def lock_dir() -> Path:
    """The folder of the lock files: $MPC3_DOMAIN_LOCK_DIR, else <tmp>/mpc3_ros_domains (shared by all users)."""
    path = Path(os.environ.get(LOCK_DIR_VAR) or Path(tempfile.gettempdir()) / "mpc3_ros_domains")
    path.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(OSError):   # another user's folder is shared already
        path.chmod(0o1777)                # like /tmp: every user may lock, nobody removes another's files
    return path


@dataclass
class DomainClaim:
    """Domain ids held by this process until release() (or its exit)."""

    purpose: str
    ids: tuple[int, ...]
    _files: list[IO[bytes]] = field(default_factory=list, repr=False)

    def release(self) -> None:
        for f in self._files:
            f.close()               # closing the file drops its flock
        self._files.clear()

    def __enter__(self) -> DomainClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _try_lock(folder: Path, domain: int) -> IO[bytes] | None:
    f = open(folder / f"domain_{domain}.lock", "ab")  # noqa: SIM115 - held open for the claim's lifetime
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        return None
    return f


def claim_domains(purpose: str, count: int = 1) -> DomainClaim:
    """Lock `count` consecutive free ids of the purpose's range (the first free block); DomainsBusyError if none."""
    if purpose not in RANGES:
        raise ValueError(f"unknown purpose {purpose!r}: one of {', '.join(RANGES)}")
    ids = RANGES[purpose]
    if not 1 <= count <= len(ids):
        raise ValueError(f"{purpose}: {count} domains asked for, the range {ids.start}..{ids.stop - 1} has {len(ids)}")
    folder = lock_dir()
    for first in range(ids.start, ids.stop - count + 1, count):
        held: list[IO[bytes]] = []
        for domain in range(first, first + count):
            f = _try_lock(folder, domain)
            if f is None:
                break
            held.append(f)
        if len(held) == count:
            return DomainClaim(purpose, tuple(range(first, first + count)), held)
        for f in held:
            f.close()
    raise DomainsBusyError(f"{purpose}: no {count} free ROS_DOMAIN_IDs in {ids.start}..{ids.stop - 1}: other "
                           f"sessions hold them (lock files in {folder})")
