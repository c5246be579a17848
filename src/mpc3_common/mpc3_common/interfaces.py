"""The contract between the mpc3 nodes, defined once: node names, topic names (relative, so a namespace or a remap
moves them), message layouts, QoS profiles, joint names, drivetrain names and the diagnostics keys other
packages read. Every package imports these names; none writes them as literals.

Pure Python: the QoS profiles are plain data here and become rclpy QoSProfiles through `QosSpec.profile()`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

# ---- nodes ------------------------------------------------------------------------------------------------------
SIM_NODE = "mpc3_sim"
DIFFERENTIAL_NODE = "mpc3_differential"
MONITOR_NODE = "mpc3_monitor"
RUNNER_NODE = "mpc3_scenario_runner"

# ---- joints and tracks ------------------------------------------------------------------------------------------
TRACK_NAMES: tuple[str, str, str] = ("track_a", "track_b", "track_c")   # also the names of the drive joints
MODULE_NAMES: tuple[str, str, str] = ("module_a", "module_b", "module_c")
MODULE_SLIDE_JOINTS: tuple[str, str, str] = tuple(f"{m}_slide" for m in MODULE_NAMES)  # type: ignore[assignment]
MODULE_TILT_JOINTS: tuple[str, str, str] = tuple(f"{m}_tilt" for m in MODULE_NAMES)    # type: ignore[assignment]
INPUT_SHAFT_JOINT = "input_shaft"
CONTACT_FRAMES: tuple[str, str, str] = tuple(f"{t}_contact" for t in TRACK_NAMES)     # type: ignore[assignment]
WORLD_FRAME = "world"
BODY_FRAME = "base_link"

# ---- drivetrains ------------------------------------------------------------------------------------------------
DRIVETRAINS: tuple[str, ...] = ("ood3", "rigid", "mrinspect", "predefined")

# ---- topics (relative names; with no namespace they resolve to /<name>) ------------------------------------------
CLOCK = "/clock"   # absolute in every ROS 2 node (rclpy's time source); under a namespace see clock_remap_args()
JOINT_STATES = "joint_states"
ODOM = "odom"
PROGRESS = "mpc3/progress"
FINISHED = "mpc3/finished"
ROBOT_DESCRIPTION = "robot_description"
PIPE_MARKERS = "mpc3/pipe_markers"
ROBOT_MARKERS = "mpc3/robot_markers"
DIAGNOSTICS = "diagnostics"
TRACK_TORQUE_COMMAND = "mpc3/track_torque_command"
MOTOR_COMMAND = "mpc3/motor/command"
MOTOR_STATE = "mpc3/motor/state"
GEAR_SPEEDS = "mpc3/differential/gear_speeds"
MONITOR_TRACKS = "mpc3/monitor/tracks"
SIM_RUN_INFO = "mpc3/sim/run_info"
DIFFERENTIAL_RUN_INFO = "mpc3/differential/run_info"


def track_contact(track: str) -> str:
    return f"mpc3/{track}/contact"


def track_contact_velocity(track: str) -> str:
    return f"mpc3/{track}/contact_velocity"


TRACK_CONTACTS: tuple[str, str, str] = tuple(track_contact(t) for t in TRACK_NAMES)  # type: ignore[assignment]
TRACK_CONTACT_VELOCITIES: tuple[str, str, str] = tuple(  # type: ignore[assignment]
    track_contact_velocity(t) for t in TRACK_NAMES)

# ---- services (private to the sim node: /mpc3_sim/<name> with no namespace) --------------------------------------
RESET_SERVICE = "~/reset"
PAUSE_SERVICE = "~/pause"
RESUME_SERVICE = "~/resume"


def resolve(name: str, namespace: str = "/") -> str:
    """The fully qualified name of topic `name` for a node in `namespace` (no remapping): absolute names stay,
    relative ones go under the namespace."""
    if name.startswith("/"):
        return name
    ns = namespace.rstrip("/")
    return f"{ns}/{name}"


def node_service(service: str, node: str, namespace: str = "/") -> str:
    """The fully qualified name of a private service (`~/pause`) of `node` in `namespace`."""
    return resolve(f"{node}/{service.removeprefix('~/')}", namespace)


def clock_remap_args(namespace: str) -> list[str]:
    """The `--ros-args` remap that makes a node in `namespace` take its sim time from `<namespace>/clock`, the
    clock of the sim in that namespace ([] in the root namespace)."""
    ns = namespace.rstrip("/")
    return [] if not ns else ["-r", f"{CLOCK}:={ns}{CLOCK}"]


# ---- message layouts --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArrayLayout:
    """The field order of a Float64MultiArray (its layout's dimension labels say the same in the message)."""

    fields: tuple[str, ...]

    def index(self, name: str) -> int:
        return self.fields.index(name)

    @property
    def size(self) -> int:
        return len(self.fields)

    def read(self, data: Any) -> dict[str, float]:
        """name -> value of a message's data (missing trailing fields are NaN)."""
        values = list(data)
        return {f: float(values[i]) if i < len(values) else math.nan for i, f in enumerate(self.fields)}


# /mpc3/progress: arc length s (m) of the body centre, section index, measured orientation mu (rad), distance of
# the body centre from the centreline (m), and the step's sim time (s): Float64MultiArray has no header.
PROGRESS_LAYOUT = ArrayLayout(("s", "section_index", "mu", "offset", "stamp"))
# /mpc3/monitor/tracks: one row per track (TRACK_NAMES), these columns.
MONITOR_TRACK_FIELDS = ArrayLayout(("track_speed", "ground_speed", "slip_ratio", "state", "lateral_skid",
                                    "theory_speed", "ape", "normal_force"))

# ---- run facts (latched std_msgs/String, JSON): each published by the node that owns the fact -----------------
# SIM_RUN_INFO keys: the sim owns the network, the robot and the orientation.
RUN_INFO_NETWORK_CONFIG = "network_config"   # the resolved path of the network file
RUN_INFO_NETWORK = "network"                 # the network file's mapping (the bag is self-contained)
RUN_INFO_ROBOT_CONFIG = "robot_config"
RUN_INFO_ORIENTATION_DEG = "orientation_deg"
# DIFFERENTIAL_RUN_INFO keys: the differential owns the drivetrain and its gear ratios.
RUN_INFO_DRIVETRAIN = "drivetrain"
RUN_INFO_K = "k"                              # input shaft / 2-OD ring gears (the worm)
RUN_INFO_J = "j"                              # output / 2-ID ring gear

# ---- the bag's custom metadata that the monitor writes at the end of a run -------------------------------------
BAG_FINISHED_SIM_TIME = "mpc3.finished_at_sim_time"   # s, when the body left the pipe (FINISHED true)
BAG_FINISHED_S = "mpc3.finished_at_s"                 # m, the body's arc length then
BAG_WALL_FEATURES = "mpc3.wall_features"              # the network's wall features, "; "-separated labels, or "none"
BAG_DRIVETRAIN = "mpc3.drivetrain"                    # the differential's run facts: drivetrain, gear ratios k and j
BAG_GEAR_K = "mpc3.k"
BAG_GEAR_J = "mpc3.j"

# ---- diagnostics (status names and the keys other packages read) -----------------------------------------------
SIM_STATUS = "mpc3_sim: simulator"
DIFFERENTIAL_STATUS = "mpc3_differential: drivetrain"
MONITOR_STATUS_PREFIX = "mpc3_monitor: "
RECORDER_STATUS = MONITOR_STATUS_PREFIX + "recorder"
KEY_COMMAND_AGE = "command age (s)"          # differential: "never" until the first motor command arrives
COMMAND_AGE_NEVER = "never"
KEY_LIMP_STEPS = "limp_steps"              # sim: control steps run with zero torque (no live reply)
KEY_RECORDER_BAG = "bag"                   # recorder: the bag (part) it writes
KEY_RECORDER_MESSAGES = "messages"         # recorder: messages written so far
KEY_RECORDER_FLUSHED = "flushed"           # recorder: of those, on disk (written before the last flush)


def recorder_count_key(topic: str) -> str:
    """The recorder status key with the number of messages recorded on `topic` (fully qualified)."""
    return f"count {topic}"


# ---- QoS --------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as data: reliable or best effort, keep last `depth` (0: keep all), latched or volatile."""

    name: str
    depth: int
    reliable: bool = True
    latched: bool = False
    why: str = ""

    def profile(self) -> Any:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL if self.depth == 0 else HistoryPolicy.KEEP_LAST,
            depth=max(self.depth, 1),
            reliability=ReliabilityPolicy.RELIABLE if self.reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if self.latched else DurabilityPolicy.VOLATILE)

    def words(self) -> str:
        history = "keep all" if self.depth == 0 else f"keep last {self.depth}"
        return (f"{'reliable' if self.reliable else 'best effort'}, "
                f"{'transient local' if self.latched else 'volatile'}, {history}")


STREAM_QOS = QosSpec("stream", 1000, why="a deep writer history: the recorder and the lockstep peers miss nothing "
                                         "while one of them is busy")
LATCHED_QOS = QosSpec("latched", 1, latched=True, why="published once; a late subscriber still gets it")
# What `ros2 topic pub` offers by default, and what a subscription to a command should ask for.
COMMAND_QOS = QosSpec("command", 10, why="the ROS 2 default (`ros2 topic pub`'s)")
DIAGNOSTICS_QOS = QosSpec("diagnostics", 10, why="the ROS 2 default")


def namespace_in_args(args: list[str]) -> str | None:
    """The namespace a `--ros-args -r __ns:=/ns` (or `--remap`, or node-specific `node:__ns:=`) in `args` sets."""
    ns = None
    in_ros_args = False
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg in ("-r", "--remap") and i + 1 < len(args):
            rule = args[i + 1]
            match, _, replacement = rule.partition(":=")
            if match.split(":")[-1] == "__ns":
                ns = replacement
    return ns


def with_clock_remap(args: list[str]) -> list[str]:
    """`args` plus, for a node started in a namespace, the remap of /clock to that namespace's clock (unless the
    arguments remap /clock already): two suites in two namespaces then run on their own sim clocks."""
    ns = namespace_in_args(args)
    if not ns or any(a.startswith(f"{CLOCK}:=") for a in args):
        return list(args)
    return [*args, "--ros-args", *clock_remap_args(ns)]


# ---- the topic table (docs/ros_api.md is generated from it) -------------------------------------------------
@dataclass(frozen=True)
class TopicSpec:
    name: str
    type: str
    qos: QosSpec
    publisher: str
    subscribers: tuple[str, ...]
    description: str


_ALL = (SIM_NODE, DIFFERENTIAL_NODE, MONITOR_NODE)
TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", STREAM_QOS, SIM_NODE, (DIFFERENTIAL_NODE, MONITOR_NODE),
              "Sim time: step count / physics rate, once per control step."),
    TopicSpec(JOINT_STATES, "sensor_msgs/msg/JointState", STREAM_QOS, SIM_NODE, (DIFFERENTIAL_NODE, MONITOR_NODE),
              "Every joint (rad, rad/s, N m; slides in m, m/s, N), once per control step: in lockstep each one is "
              "answered by a torque command with its stamp."),
    TopicSpec(TRACK_TORQUE_COMMAND, "sensor_msgs/msg/JointState", STREAM_QOS, DIFFERENTIAL_NODE,
              (SIM_NODE, MONITOR_NODE),
              "Torques of the drive joints track_a..c (N m, effort), stamped with the joint state they answer."),
    TopicSpec(MOTOR_COMMAND, "std_msgs/msg/Float64", COMMAND_QOS, "the user (`ros2 topic pub`), the scenario runner",
              (DIFFERENTIAL_NODE, MONITOR_NODE), "Input shaft speed setpoint (rad/s); 12.566 rad/s = 120 rpm."),
    TopicSpec(MOTOR_STATE, "sensor_msgs/msg/JointState", STREAM_QOS, DIFFERENTIAL_NODE, (MONITOR_NODE,),
              "The input shaft `input_shaft`: angle (rad), speed (rad/s), motor torque (N m)."),
    TopicSpec(GEAR_SPEEDS, "sensor_msgs/msg/JointState", STREAM_QOS, DIFFERENTIAL_NODE, (MONITOR_NODE,),
              "Every gear of the drivetrain: speed (rad/s) and torque (N m)."),
    TopicSpec(ODOM, "nav_msgs/msg/Odometry", STREAM_QOS, SIM_NODE, (MONITOR_NODE,),
              f"Body pose in `{WORLD_FRAME}` (m), twist in `{BODY_FRAME}` (m/s, rad/s)."),
    TopicSpec("mpc3/track_X/contact", "geometry_msgs/msg/WrenchStamped", STREAM_QOS, SIM_NODE, (MONITOR_NODE,),
              "Per track X = a, b, c, in frame track_X_contact: friction along (x), across (y), normal (z) force (N)."),
    TopicSpec("mpc3/track_X/contact_velocity", "geometry_msgs/msg/TwistStamped", STREAM_QOS, SIM_NODE,
              (MONITOR_NODE,), "Per track: sliding velocity along (linear.x) and across (linear.y) (m/s); the "
              "wall's ground speed under the track (angular.x, m/s)."),
    TopicSpec(PROGRESS, "std_msgs/msg/Float64MultiArray", STREAM_QOS, SIM_NODE,
              (DIFFERENTIAL_NODE, MONITOR_NODE),
              f"data = [{', '.join(PROGRESS_LAYOUT.fields)}]: arc length (m), section index, measured orientation mu "
              "(rad), centre offset (m), sim time (s)."),
    TopicSpec(FINISHED, "std_msgs/msg/Bool", LATCHED_QOS, SIM_NODE, (),
              "False from the start (and after a reset), true once the body has left the pipe: past the far end, "
              "or past the near end backing out."),
    TopicSpec(SIM_RUN_INFO, "std_msgs/msg/String", LATCHED_QOS, SIM_NODE, (DIFFERENTIAL_NODE, MONITOR_NODE),
              f"JSON: {RUN_INFO_NETWORK_CONFIG}, {RUN_INFO_NETWORK} (the file's contents), {RUN_INFO_ROBOT_CONFIG}, "
              f"{RUN_INFO_ORIENTATION_DEG}: the sim owns these facts of the run."),
    TopicSpec(DIFFERENTIAL_RUN_INFO, "std_msgs/msg/String", LATCHED_QOS, DIFFERENTIAL_NODE, (MONITOR_NODE,),
              f"JSON: {RUN_INFO_DRIVETRAIN}, {RUN_INFO_K}, {RUN_INFO_J}: the differential owns the drivetrain and its "
              "gear ratios."),
    TopicSpec(ROBOT_DESCRIPTION, "std_msgs/msg/String", LATCHED_QOS, SIM_NODE, (), "URDF of the robot."),
    TopicSpec(PIPE_MARKERS, "visualization_msgs/msg/MarkerArray", LATCHED_QOS, SIM_NODE, (),
              "The pipe wall (triangle list) and its centreline."),
    TopicSpec(ROBOT_MARKERS, "visualization_msgs/msg/MarkerArray", STREAM_QOS, SIM_NODE, (),
              "Body and modules (marker_rate_hz)."),
    TopicSpec(MONITOR_TRACKS, "std_msgs/msg/Float64MultiArray", DIAGNOSTICS_QOS, MONITOR_NODE, (),
              f"3 rows (track_a..c) x [{', '.join(MONITOR_TRACK_FIELDS.fields)}] (m/s, m/s, 1, state, m/s, m/s, %, "
              "N)."),
    TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS_QOS, ", ".join(_ALL), (),
              f"Health: `{SIM_STATUS}`, `{DIFFERENTIAL_STATUS}`, `{MONITOR_STATUS_PREFIX}track_a..c / differential / "
              "sim / recorder`."),
)


def published_by(node: str) -> dict[str, TopicSpec]:
    """Every topic `node` publishes, by name (a per-track name, track_X, once per track), with its spec."""
    out = {}
    for spec in TOPICS:
        if spec.publisher == node:
            names = [spec.name.replace("track_X", t) for t in TRACK_NAMES] if "track_X" in spec.name else [spec.name]
            out.update({name: spec for name in names})
    return out


SERVICES: tuple[tuple[str, str, str], ...] = (
    (RESET_SERVICE, "std_srvs/srv/Trigger", "Put the robot back at the start, sim time on."),
    (PAUSE_SERVICE, "std_srvs/srv/Trigger", "Stop stepping (the clock stops)."),
    (RESUME_SERVICE, "std_srvs/srv/Trigger", "Step again."),
)
