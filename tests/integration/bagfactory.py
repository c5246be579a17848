"""Synthetic rosbag2 bags of a robot run, written with rosbags (no ROS graph), for the analysis tests.

    run = constant_speed_run(network, mu=0.0, v=0.05, rate_hz=20.0)   # robot moving at v, tracks at Kim's speeds
    write_bag(tmp_path / "bag", run, custom_data=run_custom_data(network_path, 0.0))

A SyntheticRun holds every signal the sim publishes as numpy arrays; tests may edit them (add slip, drop a
topic) before writing. Others may reuse this module for their own bag tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TRACKS = ("a", "b", "c")
SPROCKET_RADIUS = 0.040  # m
ROBOT_LENGTH = 0.200  # m
PRELOAD = 1.25e-3  # m
BEND_EXTRA = 1.5e-3  # m

TOPIC_TYPES: dict[str, str] = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/mpc3/progress": "std_msgs/msg/Float64MultiArray",
    **{f"/mpc3/track_{x}/contact": "geometry_msgs/msg/WrenchStamped" for x in TRACKS},
    **{f"/mpc3/track_{x}/contact_velocity": "geometry_msgs/msg/TwistStamped" for x in TRACKS},
    "/odom": "nav_msgs/msg/Odometry",
    "/mpc3/motor/state": "sensor_msgs/msg/JointState",
}


@dataclass
class SyntheticRun:
    """Every signal of a run, sampled at the times t (sim time, s). Per-track arrays are (N, 3) for A, B, C."""

    t: np.ndarray
    s: np.ndarray
    mu: np.ndarray
    section: np.ndarray
    centre_distance: np.ndarray
    omega: np.ndarray  # rad/s, drive joints
    ground_speed: np.ndarray  # m/s, contact_velocity.angular.x
    sliding: np.ndarray  # (N, 3, 2) m/s, contact_velocity.linear.{x,y}
    force: np.ndarray  # (N, 3, 3) N, contact force x (friction along), y (across), z (normal)
    compression: np.ndarray  # m, module_X_slide
    position: np.ndarray  # (N, 3) m, /odom
    velocity: np.ndarray  # (N, 3) m/s, /odom twist (world frame here)
    motor_speed: np.ndarray | None = None  # rad/s, /mpc3/motor/state
    extra: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def subset(self, mask: np.ndarray) -> SyntheticRun:
        fields = {k: (v[mask] if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}
        return replace(self, **fields)


def constant_speed_run(network: Any, mu: float, v: float, rate_hz: float = 20.0, robot_length: float = ROBOT_LENGTH,
                       track_factor: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                       normal_force: float = 40.0, friction_force: tuple[float, float] = (0.0, 0.0),
                       sliding: tuple[float, float] = (0.0, 0.0), t_before: float = 0.0,
                       ground_speeds: Callable[[float], Any] | None = None) -> SyntheticRun:
    """The body centre moves at v from s = L_R/2 to length - L_R/2 at orientation mu; every track rolls.

    Ground speeds are `ground_speeds(s) -> 3 speeds` (default: the project's own theory, Kim's law); track speeds
    equal them times `track_factor(t, s) -> (N, 3)`
    (default 1: pure rolling). Modules are compressed PRELOAD in straights and PRELOAD + BEND_EXTRA in bends.
    `t_before` s of standing still at the start (speed 0) are prepended.
    """
    from mpc3_common.kinematics import theoretical_track_speeds

    s0, s1 = robot_length / 2.0, network.length - robot_length / 2.0
    duration = (s1 - s0) / v
    n = math.ceil(duration * rate_hz - 1e-9) + 1  # the last sample at or past s1, as the sim runs on
    t = np.arange(n) / rate_hz
    s = s0 + v * t
    if t_before > 0.0:
        k = round(t_before * rate_hz)
        t = np.concatenate([np.arange(k) / rate_hz, t + k / rate_hz])
        s = np.concatenate([np.full(k, s0), s])
    n = t.shape[0]
    moving = np.ones(n) if t_before <= 0.0 else (t >= round(t_before * rate_hz) / rate_hz).astype(float)
    section = np.array([network.section_index(float(x)) for x in s])
    law = ground_speeds or (lambda x: theoretical_track_speeds(network, x, mu, v))
    theory = np.array([law(float(x)) for x in s], dtype=float) * moving[:, None]
    factor = np.ones((n, 3)) if track_factor is None else np.asarray(track_factor(t, s), dtype=float)
    kinds = np.array([network.sections[i].kind for i in section])
    compression = np.full((n, 3), PRELOAD)
    compression[kinds == "bend"] += BEND_EXTRA
    frames = [network.frame_at(float(x)) for x in s]
    position = np.array([f.position for f in frames])
    velocity = np.array([f.tangent for f in frames]) * v * moving[:, None]
    force = np.zeros((n, 3, 3))
    force[..., 0], force[..., 1], force[..., 2] = friction_force[0], friction_force[1], normal_force
    slide = np.zeros((n, 3, 2))
    slide[..., 0], slide[..., 1] = sliding
    return SyntheticRun(
        t=t, s=s, mu=np.full(n, mu), section=section.astype(float), centre_distance=np.zeros(n),
        omega=theory * factor / SPROCKET_RADIUS, ground_speed=theory, sliding=slide, force=force,
        compression=compression, position=position, velocity=velocity, motor_speed=np.full(n, 12.566) * moving,
    )


def run_custom_data(network_config: str | Path, orientation_deg: float, drivetrain: str = "ood3",
                    scenario: str = "synthetic", robot_config: str | Path | None = None) -> dict[str, str]:
    """The custom metadata the recorder stores for a run."""
    data = {"mpc3.network_config": str(network_config), "mpc3.orientation_deg": repr(float(orientation_deg)),
            "mpc3.drivetrain": drivetrain, "mpc3.scenario": scenario}
    if robot_config is not None:
        data["mpc3.robot_config"] = str(robot_config)
    return data


def _stamp(ts: Any, t: float) -> Any:
    sec = math.floor(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=round((t - sec) * 1e9) % 1_000_000_000)


def _header(ts: Any, t: float, frame: str) -> Any:
    return ts.types["std_msgs/msg/Header"](stamp=_stamp(ts, t), frame_id=frame)


def _messages(ts: Any, run: SyntheticRun, k: int, progress_stamp: bool = True) -> dict[str, Any]:
    """The messages the sim publishes for sample k, by topic (`progress_stamp`: /mpc3/progress carries the sim
    time as its fifth element, as the sim publishes it; False: the four elements of older bags)."""
    T = ts.types  # noqa: N806 - the type namespace, read like a module
    t = float(run.t[k])
    vec = T["geometry_msgs/msg/Vector3"]
    names = ["track_a", "track_b", "track_c", "module_a_slide", "module_b_slide", "module_c_slide",
             "module_a_tilt", "module_b_tilt", "module_c_tilt"]
    position = np.concatenate([np.zeros(3), run.compression[k], np.zeros(3)])
    velocity = np.concatenate([run.omega[k], np.zeros(6)])
    out: dict[str, Any] = {
        "/joint_states": T["sensor_msgs/msg/JointState"](
            header=_header(ts, t, ""), name=names, position=position, velocity=velocity,
            effort=np.concatenate([np.full(3, 0.5), np.zeros(6)])),
        "/mpc3/progress": T["std_msgs/msg/Float64MultiArray"](
            layout=T["std_msgs/msg/MultiArrayLayout"](dim=[
                T["std_msgs/msg/MultiArrayDimension"](label=label, size=1, stride=1)
                for label in ("s", "section", "mu", "centre_distance", "stamp")[:5 if progress_stamp else 4]],
                data_offset=0),
            data=np.array([run.s[k], run.section[k], run.mu[k], run.centre_distance[k], t][:5 if progress_stamp
                                                                                          else 4])),
    }
    for i, x in enumerate(TRACKS):
        f = run.force[k, i]
        out[f"/mpc3/track_{x}/contact"] = T["geometry_msgs/msg/WrenchStamped"](
            header=_header(ts, t, f"track_{x}_contact"),
            wrench=T["geometry_msgs/msg/Wrench"](force=vec(x=f[0], y=f[1], z=f[2]), torque=vec(x=0.0, y=0.0, z=0.0)))
        out[f"/mpc3/track_{x}/contact_velocity"] = T["geometry_msgs/msg/TwistStamped"](
            header=_header(ts, t, f"track_{x}_contact"),
            twist=T["geometry_msgs/msg/Twist"](
                linear=vec(x=run.sliding[k, i, 0], y=run.sliding[k, i, 1], z=0.0),
                angular=vec(x=run.ground_speed[k, i], y=0.0, z=0.0)))
    p, v = run.position[k], run.velocity[k]
    out["/odom"] = T["nav_msgs/msg/Odometry"](
        header=_header(ts, t, "world"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                             orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                          w=1.0)),
            covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=vec(x=v[0], y=v[1], z=v[2]), angular=vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    if run.motor_speed is not None:
        out["/mpc3/motor/state"] = T["sensor_msgs/msg/JointState"](
            header=_header(ts, t, ""), name=["input_shaft"], position=np.zeros(1),
            velocity=np.array([run.motor_speed[k]]), effort=np.array([0.1]))
    return out


def write_bag(path: str | Path, run: SyntheticRun, custom_data: Mapping[str, str] | None = None,
              storage: str = "mcap", omit_topics: Iterable[str] = (), log_time_offset: float = 0.0,
              progress_stamp: bool = True, progress_log_delay: float = 0.0,
              log_times: np.ndarray | None = None) -> Path:
    """Write `run` as a rosbag2 bag at `path` (a new directory). Log times = `log_times` (s, one per sample) or
    the stamps, + `log_time_offset` s, and `progress_log_delay` s more for /mpc3/progress (a recorder that received
    it late)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    path = Path(path)
    omit = set(omit_topics)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        for key, value in (custom_data or {}).items():
            writer.set_custom_data(key, value)
        conns: dict[str, Any] = {}
        for k in range(len(run)):
            log_ns = round((float(run.t[k] if log_times is None else log_times[k]) + log_time_offset) * 1e9)
            for topic, msg in _messages(ts, run, k, progress_stamp).items():
                if topic in omit:
                    continue
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, TOPIC_TYPES[topic], typestore=ts)
                delay = round(progress_log_delay * 1e9) if topic == "/mpc3/progress" else 0
                writer.write(conns[topic], log_ns + delay, ts.serialize_cdr(msg, TOPIC_TYPES[topic]))
    return path


def write_empty_bag(path: str | Path, storage: str = "mcap") -> Path:
    """A valid rosbag2 bag with the topics declared and no message."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        for topic, msgtype in TOPIC_TYPES.items():
            writer.add_connection(topic, msgtype, typestore=ts)
    return Path(path)
