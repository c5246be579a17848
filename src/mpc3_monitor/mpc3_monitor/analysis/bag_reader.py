"""Read a run's rosbag2 bag (MCAP or sqlite3 directory, or a bare .mcap/.db3 file) into numpy time series.

No ROS graph: rosbags deserialises the CDR itself (typestore ROS 2 Jazzy). Every series is resampled onto the
stamps of /joint_states (the sim's control steps). Stamped topics use header.stamp; /mpc3/progress has no
header and carries the sim time as its fifth element (data[4], "stamp"). Bags from before that element map the
progress messages' log times to sim time through the (log time, stamp) pairs of /joint_states.

A bag can hold several runs: the sim's clock goes back to 0 when it is reset (~/reset) or when a sim is started
again while the monitor records on. A run starts at each /joint_states whose stamp is more than RUN_STEP_BACK
earlier than the one before it (in log-time order); `read_bag` reads one run (by default the last), each topic's
messages by their log times within that run's span, and the sim's /mpc3/sim/run_info that run started with.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mpc3_common import interfaces as api
from mpc3_common.interfaces import MODULE_SLIDE_JOINTS, MODULE_TILT_JOINTS, TRACK_NAMES
from mpc3_common.run_info import DifferentialRunInfo, RunInfoError, SimRunInfo

# The topics as a suite in the root namespace records them; a bag recorded under a namespace (custom data
# mpc3.namespace) has them under that namespace, and the reader maps them back.
JOINT_STATES = api.resolve(api.JOINT_STATES)
PROGRESS = api.resolve(api.PROGRESS)
ODOM = api.resolve(api.ODOM)
MOTOR_STATE = api.resolve(api.MOTOR_STATE)
SIM_RUN_INFO = api.resolve(api.SIM_RUN_INFO)
DIFFERENTIAL_RUN_INFO = api.resolve(api.DIFFERENTIAL_RUN_INFO)
CONTACT = tuple(api.resolve(t) for t in api.TRACK_CONTACTS)
CONTACT_VELOCITY = tuple(api.resolve(t) for t in api.TRACK_CONTACT_VELOCITIES)
REQUIRED_TOPICS: tuple[str, ...] = (JOINT_STATES, PROGRESS, *CONTACT, *CONTACT_VELOCITY, ODOM)
OPTIONAL_TOPICS: tuple[str, ...] = (MOTOR_STATE, SIM_RUN_INFO, DIFFERENTIAL_RUN_INFO)


class AnalysisError(Exception):
    """The analysis cannot go on; str() is one line naming what (bag, file, option) and why."""


class BagError(AnalysisError):
    """A bag that cannot be analysed; str() is one line naming the bag and the reason."""


@dataclass
class BagData:
    """A run on the common time base t (N,), sim time in s. Per-track arrays (N, 3) in the order A, B, C."""

    path: Path
    custom: dict[str, str]
    t: np.ndarray
    omega: np.ndarray  # rad/s, drive joint velocities
    drive_effort: np.ndarray  # N m
    compression: np.ndarray  # m, module_X_slide positions (NaN if the joint is absent)
    tilt: np.ndarray  # rad, module_X_tilt positions (NaN if the joint is absent)
    s: np.ndarray  # m, arc length of the body centre
    section: np.ndarray  # section index the sim reported (int)
    mu: np.ndarray  # rad, orientation measured by the sim
    centre_distance: np.ndarray  # m
    force: np.ndarray  # (N, 3, 3) N: friction along, across, normal
    sliding: np.ndarray  # (N, 3, 2) m/s: sliding velocity along, across
    ground_speed: np.ndarray  # (N, 3) m/s
    position: np.ndarray  # (N, 3) m, body in world
    velocity: np.ndarray  # (N, 3) m/s, body twist linear
    motor_speed: np.ndarray | None = None  # rad/s, input shaft
    motor_torque: np.ndarray | None = None  # N m
    message_counts: dict[str, int] = field(default_factory=dict)
    run_count: int = 1                       # runs in the bag (the sim's clock went back run_count - 1 times)
    run_number: int = 1                      # which of them this is, 1-based
    sim_run_info: SimRunInfo | None = None   # what the sim said it ran (network, robot, orientation)
    drivetrain: str | None = None            # what the differential said it ran

    def __len__(self) -> int:
        return int(self.t.shape[0])


def truncated(data: BagData, keep: np.ndarray) -> BagData:
    """The samples where `keep` (a (N,) bool mask) holds; the bag's custom data and message counts stay."""
    n = len(data)
    sliced = {f.name: getattr(data, f.name)[keep] for f in fields(data)
              if isinstance(getattr(data, f.name), np.ndarray) and getattr(data, f.name).shape[:1] == (n,)}
    return replace(data, **sliced)


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _custom_data(reader: Any, path: Path) -> dict[str, str]:
    """The bag's custom metadata: rosbags 0.11 keeps it on the storage (DirectoryReader.metadata.custom)."""
    meta = getattr(getattr(reader, "storage", None), "metadata", None)
    custom = getattr(meta, "custom", None)
    if custom is None and path.is_dir() and (path / "metadata.yaml").is_file():
        try:
            info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            custom = info.get("custom_data")
        except (OSError, yaml.YAMLError, KeyError, TypeError):
            custom = None
    return {str(k): str(v) for k, v in (custom or {}).items()}


def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="msg", file=sys.stderr, leave=False,
                mininterval=0.5)


def _resample(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of values (M, ...) at t_src onto t; held constant beyond the ends."""
    if t_src.shape[0] == 0:
        return np.full((t.shape[0], *values.shape[1:]), np.nan)
    order = np.argsort(t_src, kind="stable")
    t_src, values = t_src[order], values[order]
    flat = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.interp(t, t_src, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((t.shape[0], *values.shape[1:]))


def _previous(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of values at t_src onto t (the last sample at or before each t)."""
    order = np.argsort(t_src, kind="stable")
    t_src, values = t_src[order], values[order]
    idx = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, t_src.shape[0] - 1)
    return values[idx]


class _Series:
    """Rows of one topic as they are read: a time, a tuple of floats and the log time per message."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.rows: list[list[float]] = []
        self.logs: list[float] = []

    def add(self, t: float, row: list[float], log: float) -> None:
        self.times.append(t)
        self.rows.append(row)
        self.logs.append(log)

    def within(self, start: float, end: float) -> _Series:
        """The messages logged at start <= log < end."""
        out = _Series()
        for t, row, log in zip(self.times, self.rows, self.logs, strict=True):
            if start <= log < end:
                out.add(t, row, log)
        return out

    def arrays(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.times, dtype=float), np.asarray(self.rows, dtype=float).reshape(-1, width)


# s: a /joint_states stamp this much earlier than the one before it starts a new run. The monitor logs every message
# after the one before it (recorder.LogClock), but a bag recorded before it did may hold messages of one step
# logged at the same time, in any order; a reset within the first RUN_STEP_BACK s of a run is not told apart.
RUN_STEP_BACK = 0.25


@dataclass(frozen=True)
class RunSpan:
    """One run of a bag in log time (s): its topics' messages are logged in [start, end); the sim's run_info of it
    is the last one logged in (info_after, info_until]."""

    start: float
    end: float
    info_after: float
    info_until: float


def run_spans(stamps: list[float], logs: list[float]) -> list[RunSpan]:
    """The runs of a bag from its /joint_states stamps and log times, in log-time order: a new run begins where a
    stamp is more than RUN_STEP_BACK earlier than the one before it. A run's run_info comes after the previous run's
    last state (a sim started again announces itself before it steps)."""
    starts = [0] + [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1] - RUN_STEP_BACK]
    spans = []
    for k, first in enumerate(starts):
        last = (starts[k + 1] if k + 1 < len(starts) else len(stamps)) - 1
        spans.append(RunSpan(start=-math.inf if k == 0 else logs[first],
                             end=logs[starts[k + 1]] if k + 1 < len(starts) else math.inf,
                             info_after=-math.inf if k == 0 else logs[first - 1],
                             info_until=logs[last] if k + 1 < len(starts) else math.inf))
    return spans


def _joint_row(msg: Any, names: tuple[str, ...], attr: str) -> list[float]:
    index = {name: i for i, name in enumerate(msg.name)}
    values = getattr(msg, attr)
    return [float(values[index[n]]) if n in index and index[n] < len(values) else float("nan") for n in names]


def read_bag(path: str | Path, progress: bool = False, run: int | None = None) -> BagData:
    """Read the topics of REQUIRED_TOPICS (and OPTIONAL_TOPICS if present) of one run (`run`, 1-based; default
    the last) into a BagData; BagError if unusable or if there is no such run."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    try:
        reader = Reader(path)
        reader.open()
    except FileNotFoundError:
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)") from None
    except (ReaderError, KeyError, ValueError, TypeError, AttributeError, OSError) as exc:
        raise BagError(f"{path}: not a readable rosbag2 bag ({_one_line(exc)})") from None
    except Exception as exc:  # the storage plugins raise their own errors (sqlite3, mcap) on foreign files
        raise BagError(f"{path}: not a readable rosbag2 bag ({type(exc).__name__}: {_one_line(exc)})") from None
    try:
        return _read_open(reader, path, progress, get_typestore(Stores.ROS2_JAZZY), run)
    finally:
        reader.close()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _read_open(reader: Any, path: Path, progress: bool, typestore: Any, run: int | None) -> BagData:
    custom = _custom_data(reader, path)
    if reader.message_count == 0:
        raise BagError(f"{path}: empty bag (no messages)")
    prefix = custom.get("mpc3.namespace", "/").rstrip("/")

    def canonical(topic: str) -> str:
        """The bag's topic as the root namespace names it."""
        return topic[len(prefix):] if prefix and topic.startswith(prefix + "/") else topic

    counts = {canonical(topic): info.msgcount for topic, info in reader.topics.items()}
    missing = [topic for topic in REQUIRED_TOPICS if counts.get(topic, 0) == 0]
    if missing:
        raise BagError(f"{path}: bag lacks the topics {', '.join(missing)}")
    wanted = set(REQUIRED_TOPICS) | {t for t in OPTIONAL_TOPICS if counts.get(t, 0) > 0}
    connections = [c for c in reader.connections if canonical(c.topic) in wanted]
    series = {topic: _Series() for topic in wanted}
    track_index = {topic: i for i, topic in enumerate(CONTACT)} | {t: i for i, t in enumerate(CONTACT_VELOCITY)}
    handlers: dict[str, Callable[[Any, float], None]] = {}

    def joint_states(msg: Any, log: float) -> None:
        series[JOINT_STATES].add(_stamp(msg), _joint_row(msg, TRACK_NAMES, "velocity")
                                 + _joint_row(msg, TRACK_NAMES, "effort")
                                 + _joint_row(msg, MODULE_SLIDE_JOINTS, "position")
                                 + _joint_row(msg, MODULE_TILT_JOINTS, "position"), log)

    def progress_msg(msg: Any, log: float) -> None:
        data = [float(x) for x in msg.data[:5]] + [float("nan")] * max(0, 5 - len(msg.data))
        series[PROGRESS].add(log, data, log)

    def contact(topic: str) -> Callable[[Any, float], None]:
        def handle(msg: Any, log: float) -> None:
            f = msg.wrench.force
            series[topic].add(_stamp(msg), [f.x, f.y, f.z], log)
        return handle

    def contact_velocity(topic: str) -> Callable[[Any, float], None]:
        def handle(msg: Any, log: float) -> None:
            lin, ang = msg.twist.linear, msg.twist.angular
            series[topic].add(_stamp(msg), [lin.x, lin.y, ang.x], log)
        return handle

    def odom(msg: Any, log: float) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        series[ODOM].add(_stamp(msg), [p.x, p.y, p.z, v.x, v.y, v.z], log)

    def motor(msg: Any, log: float) -> None:
        series[MOTOR_STATE].add(_stamp(msg), [float(msg.velocity[0]) if len(msg.velocity) else float("nan"),
                                              float(msg.effort[0]) if len(msg.effort) else float("nan")], log)

    run_info: dict[str, Any] = {}
    sim_infos: list[tuple[float, SimRunInfo]] = []   # (log time, info): a sim started again announces itself anew

    def sim_info(msg: Any, log: float) -> None:
        try:
            sim_infos.append((log, SimRunInfo.from_json(msg.data)))
        except RunInfoError as exc:
            raise BagError(f"{path}: {exc}") from None

    def differential_info(msg: Any, log: float) -> None:
        try:
            run_info["drivetrain"] = DifferentialRunInfo.from_json(msg.data).drivetrain
        except RunInfoError as exc:
            raise BagError(f"{path}: {exc}") from None

    handlers[JOINT_STATES], handlers[PROGRESS], handlers[ODOM], handlers[MOTOR_STATE] = (
        joint_states, progress_msg, odom, motor)
    handlers[SIM_RUN_INFO], handlers[DIFFERENTIAL_RUN_INFO] = sim_info, differential_info
    for topic in CONTACT:
        handlers[topic] = contact(topic)
    for topic in CONTACT_VELOCITY:
        handlers[topic] = contact_velocity(topic)

    total = sum(counts.get(t, 0) for t in wanted)
    bar = _progress_bar(total, progress, path.name)
    try:
        for conn, log_ns, raw in reader.messages(connections=connections):
            try:
                msg = typestore.deserialize_cdr(raw, conn.msgtype)
                handlers[canonical(conn.topic)](msg, log_ns * 1e-9)
            except Exception as exc:
                raise BagError(f"{path}: cannot decode a {conn.msgtype} message on {conn.topic} "
                               f"({_one_line(exc)})") from None
            bar.update(1)
    except BagError:
        raise
    except Exception as exc:  # truncated or corrupt storage file
        raise BagError(f"{path}: cannot read the messages ({type(exc).__name__}: {_one_line(exc)})") from None
    finally:
        bar.close()
    js = series[JOINT_STATES]
    spans = run_spans(js.times, js.logs)
    number = len(spans) if run is None else run
    if not 1 <= number <= len(spans):
        raise BagError(f"{path}: there is no run {number}: the bag holds {len(spans)} "
                       f"run{'s' if len(spans) > 1 else ''} (the sim's clock went back {len(spans) - 1} times)")
    span = spans[number - 1]
    picked = series if len(spans) == 1 else {topic: s.within(span.start, span.end) for topic, s in series.items()}
    infos = [info for log, info in sim_infos if span.info_after < log <= span.info_until]
    earlier = [info for log, info in sim_infos if log <= span.info_after]
    sim = infos[-1] if infos else (earlier[-1] if earlier else None)   # a reset sim does not announce itself again
    data = _assemble(path, custom, picked, np.asarray(picked[JOINT_STATES].logs), counts, track_index)
    return replace(data, sim_run_info=sim, drivetrain=run_info.get("drivetrain"), run_count=len(spans),
                   run_number=number)


def _assemble(path: Path, custom: dict[str, str], series: dict[str, _Series], js_log: np.ndarray,
              counts: dict[str, int], track_index: dict[str, int]) -> BagData:
    js_t, js = series[JOINT_STATES].arrays(12)
    t, first = np.unique(js_t, return_index=True)  # one sample per control step, sorted
    js = js[first]
    js_log_u = js_log[first]
    n = t.shape[0]

    # /mpc3/progress: its own stamp (data[4]); older bags: log time -> sim time through the /joint_states
    # (log, stamp) pairs, which can be off by a step where the recorder received it late.
    prog_log, prog = series[PROGRESS].arrays(5)
    if prog.shape[0] and np.all(np.isfinite(prog[:, 4])):
        prog_t = prog[:, 4].copy()
    elif n >= 2 and np.ptp(js_log_u) > 0.0:
        order = np.argsort(js_log_u, kind="stable")
        log_sorted = np.maximum.accumulate(js_log_u[order])
        prog_t = np.interp(prog_log, log_sorted, t[order])
    else:
        prog_t = np.full(prog_log.shape, t[0])
    order = np.argsort(prog_t, kind="stable")
    prog_t, prog = prog_t[order], prog[order]
    prog[:, 2] = np.unwrap(prog[:, 2])  # mu is an angle: interpolate it without jumps at +-pi
    s = _resample(prog_t, prog[:, 0:1], t)[:, 0]
    mu = _resample(prog_t, prog[:, 2:3], t)[:, 0]
    section = _previous(prog_t, prog[:, 1], t).astype(int)
    centre_distance = _resample(prog_t, prog[:, 3:4], t)[:, 0]

    force = np.zeros((n, 3, 3))
    sliding = np.zeros((n, 3, 2))
    ground = np.zeros((n, 3))
    for topic in CONTACT:
        ct, cv = series[topic].arrays(3)
        force[:, track_index[topic], :] = _resample(ct, cv, t)
    for topic in CONTACT_VELOCITY:
        vt, vv = series[topic].arrays(3)
        rs = _resample(vt, vv, t)
        sliding[:, track_index[topic], :] = rs[:, 0:2]
        ground[:, track_index[topic]] = rs[:, 2]
    ot, ov = series[ODOM].arrays(6)
    od = _resample(ot, ov, t)
    motor_speed = motor_torque = None
    if MOTOR_STATE in series:
        mt, mv = series[MOTOR_STATE].arrays(2)
        md = _resample(mt, mv, t)
        motor_speed, motor_torque = md[:, 0], md[:, 1]
    return BagData(
        path=path, custom=custom, t=t, omega=js[:, 0:3], drive_effort=js[:, 3:6], compression=js[:, 6:9],
        tilt=js[:, 9:12], s=s, section=section, mu=mu, centre_distance=centre_distance, force=force, sliding=sliding,
        ground_speed=ground, position=od[:, 0:3], velocity=od[:, 3:6], motor_speed=motor_speed,
        motor_torque=motor_torque, message_counts=dict(counts),
    )
