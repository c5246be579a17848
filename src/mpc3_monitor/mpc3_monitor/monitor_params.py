"""The monitor node's parameters: one table (type, default, description, range, changeable at run time), their
ParameterDescriptors, and the validation used both at start-up and by the on-set-parameters callback.

Pure apart from the rcl_interfaces message types (no rclpy).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from mpc3_common.executors import EXECUTORS
from mpc3_common.param_table import ParamSpec, by_name, check_all

STORAGES = ("mcap", "sqlite3")


SPECS: tuple[ParamSpec, ...] = (
    # what the metrics need
    ParamSpec("metrics_rate_hz", 20.0, "Rate of /mpc3/monitor/tracks in sim time (Hz).", 0.1, 1000.0,
              dynamic=True, unit="Hz"),
    ParamSpec("slip_warn_threshold", 0.05,
              "|slip ratio| above this is slip (> 0) or drag (< 0) and a WARN; below it the track rolls.",
              0.0, 2.0, dynamic=True),
    ParamSpec("contact_min_force", 1.0, "Normal force below this (N) means the track is out of contact.",
              0.0, 10000.0, dynamic=True, unit="N"),
    ParamSpec("contact_loss_debounce", 0.2,
              "A track out of contact for longer than this (s of sim time) is an ERROR.", 0.0, 3600.0,
              dynamic=True, unit="s"),
    ParamSpec("stall_distance", 0.005,
              "The robot stalls when s advances less than this (m) in stall_time while the motor is commanded.",
              0.0, 100.0, dynamic=True, unit="m"),
    ParamSpec("stall_time", 2.0, "Window of the stall check (s of sim time).", 0.01, 3600.0, dynamic=True,
              unit="s"),
    ParamSpec("peer_timeout", 2.0,
              "Wall seconds without /clock advancing (sim) or without a torque command while it advances "
              "(differential) before that peer is an ERROR.", 0.05, 3600.0, dynamic=True, unit="s"),
    ParamSpec("diagnostics_period", 1.0, "Wall seconds between two /diagnostics messages.", 0.01, 60.0,
              unit="s"),
    # what the recorder needs
    ParamSpec("record", True, "Record every topic into a rosbag2."),
    ParamSpec("storage", "mcap", "rosbag2 storage plugin.", choices=STORAGES),
    ParamSpec("bag_path", "", "Bag directory to create; empty: <runs_dir>/<YYYYmmdd-HHMMSS>_<scenario>. "
              "An existing path is refused.", may_be_empty=True),
    ParamSpec("runs_dir", "runs", "Parent folder of default bag paths (relative to the cwd)."),
    ParamSpec("flush_interval", 1.0,
              "Wall seconds between two flushes of the bag (the most a SIGKILL can lose).", 0.01, 3600.0,
              unit="s"),
    ParamSpec("discovery_period", 0.5, "Wall seconds between two looks for new topics to record.", 0.05, 60.0,
              unit="s"),
    ParamSpec("history_depth", 0,
              "Subscription queue of each recorded topic: 0 = KEEP_ALL (nothing dropped), else KEEP_LAST depth.",
              0, 100000),
    ParamSpec("executor", "events",
              "rclpy executor: events (the C++ EventsExecutor, fast) or single_threaded.", choices=EXECUTORS),
    ParamSpec("drain_timeout", 10.0,
              "On SIGINT/SIGTERM: wall seconds at most to record what is still queued before closing the bag.",
              0.0, 60.0, unit="s"),
    # run description, written to the bag's custom data
    ParamSpec("scenario", "manual",
              "Name of the run: in the default bag name and the bag's custom data mpc3.scenario."),
)
SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)


@dataclass(frozen=True)
class MonitorParams:
    """The parameter values the node runs with (validated)."""

    metrics_rate_hz: float
    slip_warn_threshold: float
    contact_min_force: float
    contact_loss_debounce: float
    stall_distance: float
    stall_time: float
    peer_timeout: float
    diagnostics_period: float
    record: bool
    storage: str
    bag_path: str
    runs_dir: str
    flush_interval: float
    discovery_period: float
    history_depth: int
    executor: str
    drain_timeout: float
    scenario: str


def validate(values: Mapping[str, object]) -> tuple[MonitorParams | None, list[tuple[str, str]]]:
    """MonitorParams from a complete name -> value mapping, or the (parameter, reason) problems."""
    problems = check_all(SPEC_BY_NAME, values)
    if problems:
        return None, problems
    kwargs = {spec.name: spec.typed(values[spec.name]) for spec in SPECS}
    return MonitorParams(**kwargs), []  # type: ignore[arg-type]
