"""A quicker Fast DDS discovery for the scenario runner's own participant (config/dds/quick_discovery.xml).

Measured on these machines: of the three nodes the runner starts, one or more was often seen by the runner only
3-4 s after its start, at the runner's next periodic participant announcement (Fast DDS announces every 3 s),
with every node process already up; announcing every 0.5 s brought the runner's wait for the recorder from
3.7-4.0 s to 1.2-1.6 s. Fast DDS 2.14 (Jazzy's) reads the profile named by FASTRTPS_DEFAULT_PROFILES_FILE once, at
its first participant in a process, so this must run before the process makes any rclpy context. A profile the
user set is left alone, and the node processes get the user's environment, not this profile.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager
from pathlib import Path

from mpc3_common.config import config_dir

PROFILES_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"    # the one name Fast DDS 2.14 reads (not FASTDDS_...)


def quick_discovery_profile() -> Path:
    return config_dir() / "dds" / "quick_discovery.xml"


@contextmanager
def quick_discovery(environ: MutableMapping[str, str] = os.environ) -> Iterator[bool]:
    """While open, `environ` (this process's) names the quick-discovery profile, unless a profile is set
    already; make the process's first rclpy context and node inside it. Yields whether it set the profile."""
    if environ.get(PROFILES_VAR):
        yield False
        return
    environ[PROFILES_VAR] = str(quick_discovery_profile())
    try:
        yield True
    finally:
        environ.pop(PROFILES_VAR, None)
