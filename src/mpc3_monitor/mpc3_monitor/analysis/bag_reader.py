"""Read a run's rosbag2 bag (MCAP or sqlite3 directory, or a bare .mcap/.db3 file) into numpy time series.

No ROS graph: rosbags deserialises the CDR itself (typestore ROS 2 Jazzy). Every series is resampled onto the
stamps of /joint_states (the sim's control steps). Stamped topics use header.stamp; /mpc3/progress has no
header and carries the sim time as its fifth element (data[4], "stamp"). Bags from before that element map the
progress messages' log times to sim time through the (log time, stamp) pairs of /joint_states.
"""

from __future__ import annotations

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
    """Rows of one topic as they are read: a time and a tuple of floats per message."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.rows: list[list[float]] = []

    def add(self, t: float, row: list[float]) -> None:
        self.times.append(t)
        self.rows.append(row)

    def arrays(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.times, dtype=float), np.asarray(self.rows, dtype=float).reshape(-1, width)


def _joint_row(msg: Any, names: tuple[str, ...], attr: str) -> list[float]:
    index = {name: i for i, name in enumerate(msg.name)}
    values = getattr(msg, attr)
    return [float(values[index[n]]) if n in index and index[n] < len(values) else float("nan") for n in names]


def read_bag(path: str | Path, progress: bool = False) -> BagData:
    """Read the topics of REQUIRED_TOPICS (and OPTIONAL_TOPICS if present) into a BagData; BagError if unusable."""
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
        return _read_open(reader, path, progress, get_typestore(Stores.ROS2_JAZZY))
    finally:
        reader.close()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _read_open(reader: Any, path: Path, progress: bool, typestore: Any) -> BagData:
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
    js_log: list[float] = []
    progress_log: list[float] = []
    track_index = {topic: i for i, topic in enumerate(CONTACT)} | {t: i for i, t in enumerate(CONTACT_VELOCITY)}
    handlers: dict[str, Callable[[Any, float], None]] = {}

    def joint_states(msg: Any, log: float) -> None:
        js_log.append(log)
        series[JOINT_STATES].add(_stamp(msg), _joint_row(msg, TRACK_NAMES, "velocity")
                                 + _joint_row(msg, TRACK_NAMES, "effort")
                                 + _joint_row(msg, MODULE_SLIDE_JOINTS, "position")
                                 + _joint_row(msg, MODULE_TILT_JOINTS, "position"))

    def progress_msg(msg: Any, log: float) -> None:
        data = [float(x) for x in msg.data[:5]] + [float("nan")] * max(0, 5 - len(msg.data))
        progress_log.append(log)
        series[PROGRESS].add(log, data)

    def contact(topic: str) -> Callable[[Any, float], None]:
        def handle(msg: Any, log: float) -> None:
            f = msg.wrench.force
            series[topic].add(_stamp(msg), [f.x, f.y, f.z])
        return handle

    def contact_velocity(topic: str) -> Callable[[Any, float], None]:
        def handle(msg: Any, log: float) -> None:
            lin, ang = msg.twist.linear, msg.twist.angular
            series[topic].add(_stamp(msg), [lin.x, lin.y, ang.x])
        return handle

    def odom(msg: Any, log: float) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        series[ODOM].add(_stamp(msg), [p.x, p.y, p.z, v.x, v.y, v.z])

    def motor(msg: Any, log: float) -> None:
        series[MOTOR_STATE].add(_stamp(msg), [float(msg.velocity[0]) if len(msg.velocity) else float("nan"),
                                              float(msg.effort[0]) if len(msg.effort) else float("nan")])

    run_info: dict[str, Any] = {}

    def sim_info(msg: Any, log: float) -> None:
        try:
            run_info["sim"] = SimRunInfo.from_json(msg.data)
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
    return replace(_assemble(path, custom, series, np.asarray(js_log), counts, track_index),
                   sim_run_info=run_info.get("sim"), drivetrain=run_info.get("drivetrain"))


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
