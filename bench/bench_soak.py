"""Soak: the three nodes in lockstep for many minutes of sim time; memory growth of each node and dropped messages.

    python bench/bench_soak.py [--sim-minutes 10] [--network networks/straight.yaml] [--half-period 15]
                               [--install ros2_ws/install] [--out /tmp/soak]

The nodes are started exactly as the scenario runner starts them (mpc3_monitor.scenario.node_commands: the shipped
params files plus the scenario's `-p` values). This script is the user: it sends /mpc3/motor/command, +120 rpm and
-120 rpm in turns every `--half-period` s of sim time (so the robot climbs up and down the vertical straight pipe
for as long as the soak lasts), and counts every message of the main topics with its own raw subscriptions.
At the end it pauses the sim (~/pause), waits until nothing more arrives, stops the nodes (SIGINT) and reads the bag
back with rosbags. Prints: RSS of each node over sim time (psutil) and its growth in MiB per sim-minute after the
first sim-minute (least-squares slope), and per topic: received by this script vs recorded in the bag.
No assertions; the exit code is 1 only when the run itself fails (a node dies, the sim stops advancing).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("mpc3_sim", "mpc3_differential", "mpc3_monitor"):
    sys.path.insert(0, str(REPO / "src" / _pkg))

COUNTED = ("/clock", "/joint_states", "/mpc3/track_torque_command", "/mpc3/motor/state",
           "/mpc3/differential/gear_speeds", "/mpc3/progress", "/odom", "/mpc3/track_a/contact",
           "/mpc3/track_b/contact_velocity", "/mpc3/monitor/tracks", "/mpc3/motor/command")
W_IN = 12.566370614359172     # rad/s, 120 rpm


def soak_scenario(network: str, minutes: float, half_period: float):
    from mpc3_sim.config.scenario import ScenarioConfig

    total = minutes * 60.0
    points = [{"time": k * half_period, "speed": W_IN if k % 2 == 0 else -W_IN}
              for k in range(int(total / half_period) + 1)]
    return ScenarioConfig.model_validate({
        "name": "soak", "network": network, "drivetrain": "ood3",
        "motor": {"kind": "steps", "points": points}, "sim": {"mode": "lockstep"},
        "stop": {"at_end": False, "max_sim_time": total, "max_wall_time": 1e6}, "storage": "mcap"})


def fit_slope(xs: list[float], ys: list[float]) -> float:
    n = len(xs)
    if n < 2:
        return float("nan")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx if sxx else float("nan")


class Counter:
    """Raw subscriptions (no deserialisation) counting each topic, the motor command publisher, /clock time."""

    def __init__(self, context):
        import rclpy
        from mpc3_monitor.topic_discovery import message_class
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import deserialize_message
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64

        self.node = rclpy.create_node("soak_counter", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.counts = dict.fromkeys(COUNTED, 0)
        self.sim_time = 0.0
        self.Float64 = Float64
        self._clock, self._deserialize = Clock, deserialize_message
        types = {"/clock": "rosgraph_msgs/msg/Clock", "/odom": "nav_msgs/msg/Odometry",
                 "/mpc3/progress": "std_msgs/msg/Float64MultiArray", "/mpc3/monitor/tracks":
                 "std_msgs/msg/Float64MultiArray", "/mpc3/motor/command": "std_msgs/msg/Float64",
                 "/mpc3/track_a/contact": "geometry_msgs/msg/WrenchStamped",
                 "/mpc3/track_b/contact_velocity": "geometry_msgs/msg/TwistStamped"}
        self.subs = [self.node.create_subscription(message_class(types.get(t, "sensor_msgs/msg/JointState")), t,
                                                   self._counter(t), deep, raw=True) for t in COUNTED]
        self.cmd_pub = self.node.create_publisher(Float64, "/mpc3/motor/command", deep)
        self.commands_sent = 0

    def _counter(self, topic: str):
        def on_message(data: bytes) -> None:
            self.counts[topic] += 1
            if topic == "/clock":
                c = self._deserialize(data, self._clock).clock
                self.sim_time = c.sec + c.nanosec * 1e-9
        return on_message

    def command(self, speed: float) -> None:
        self.cmd_pub.publish(self.Float64(data=float(speed)))
        self.commands_sent += 1

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)


def call_pause(counter: Counter, timeout: float = 20.0) -> str:
    from std_srvs.srv import Trigger

    client = counter.node.create_client(Trigger, "/mpc3_sim/pause")
    deadline = time.monotonic() + timeout
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            return "pause service not available"
        counter.spin(0.05)
    future = client.call_async(Trigger.Request())
    while not future.done():
        if time.monotonic() > deadline:
            return "pause timed out"
        counter.spin(0.05)
    return future.result().message


def bag_counts(bag: Path) -> dict[str, int]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-minutes", type=float, default=10.0)
    parser.add_argument("--network", default="networks/straight.yaml")
    parser.add_argument("--half-period", type=float, default=15.0, help="s of sim time per direction")
    parser.add_argument("--install", type=Path, help="colcon install dir (default: the sourced environment)")
    parser.add_argument("--out", type=Path, default=Path("/tmp") / f"mpc3_soak_{os.getpid()}")
    parser.add_argument("--sample-period", type=float, default=10.0, help="wall s between two RSS samples")
    args = parser.parse_args()

    import psutil
    import rclpy
    from mpc3_monitor.ros2run import start, workspace_env
    from mpc3_monitor.scenario import node_commands
    from mpc3_sim.config.scenario import profile_speed

    env = workspace_env(args.install) if args.install else dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    os.environ.update(env)                # config_dir() and rclpy read the process environment
    args.out.mkdir(parents=True, exist_ok=True)
    bag = args.out / "bag"
    scenario = soak_scenario(args.network, args.sim_minutes, args.half_period)
    commands = node_commands(scenario, bag, env)

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]), args=[])
    counter = Counter(context)
    procs = {name: start(commands[name], env, args.out / f"{name}.log") for name in ("monitor", "differential",
                                                                                     "sim")}
    ps = {name: psutil.Process(p.pid) for name, p in procs.items()}
    samples: dict[str, list[tuple[float, float]]] = {name: [] for name in procs}
    total = args.sim_minutes * 60.0
    wall0 = time.monotonic()
    next_sample, next_command, last_advance, last_t = wall0, wall0, wall0, -1.0
    failure = ""
    print(f"soak: {args.sim_minutes:g} sim-minutes on {args.network}, domain {env['ROS_DOMAIN_ID']}, out {args.out}",
          flush=True)
    try:
        while counter.sim_time < total:
            now = time.monotonic()
            if now >= next_command:
                counter.command(profile_speed(scenario.motor, counter.sim_time))
                next_command = now + 0.05
            counter.spin(0.02)
            if counter.sim_time != last_t:
                last_t, last_advance = counter.sim_time, now
            elif now - last_advance > 60.0:
                failure = f"sim time stuck at {counter.sim_time:.3f} s for 60 s"
                break
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                failure = f"{dead} died: see {args.out}"
                break
            if now >= next_sample:
                next_sample = now + args.sample_period
                for name, p in ps.items():
                    samples[name].append((counter.sim_time, p.memory_info().rss / 2**20))
                print(f"  wall {now - wall0:6.0f} s  sim {counter.sim_time:7.1f} s  rss "
                      + "  ".join(f"{n} {samples[n][-1][1]:.1f}" for n in procs) + " MiB", flush=True)
        wall = time.monotonic() - wall0
        for name, p in ps.items():
            samples[name].append((counter.sim_time, p.memory_info().rss / 2**20))
        pause = call_pause(counter)
        # Wait until nothing arrives any more (bounded), then stop every node as the runner does.
        quiet_since, before = time.monotonic(), dict(counter.counts)
        deadline = time.monotonic() + 30.0
        while time.monotonic() - quiet_since < 2.0 and time.monotonic() < deadline:
            counter.spin(0.05)
            if counter.counts != before:
                quiet_since, before = time.monotonic(), dict(counter.counts)
    finally:
        codes = {}
        for name in ("sim", "differential", "monitor"):
            p = procs[name]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(60)
                except Exception:
                    p.kill()
                    p.wait(10)
            codes[name] = p.returncode
        counter.node.destroy_node()
        rclpy.shutdown(context=context)
    if failure:
        print(f"soak FAILED: {failure}")
        return 1
    sim_minutes = counter.sim_time / 60.0
    print(f"\nsoak: {counter.sim_time:.1f} s sim in {wall:.0f} s wall ({counter.sim_time / wall:.2f}x real time); "
          f"pause: {pause!r}; exit codes {codes}")
    print("memory (RSS, MiB): start -> end; growth after the first sim-minute (least-squares slope)")
    for name, rows in samples.items():
        later = [(t / 60.0, r) for t, r in rows if t >= 60.0]
        slope = fit_slope([t for t, _ in later], [r for _, r in later])
        print(f"  {name:12s} {rows[0][1]:7.1f} -> {rows[-1][1]:7.1f}  ({rows[-1][1] - rows[0][1]:+.1f} MiB over "
              f"{sim_minutes:.1f} sim-min), slope {slope:+.3f} MiB per sim-minute")
    recorded = bag_counts(bag)
    print("messages: received here / recorded in the bag (dropped = received - recorded)")
    dropped_total = 0
    for topic in COUNTED:
        got = counter.counts[topic]
        sent = f" (sent {counter.commands_sent})" if topic == "/mpc3/motor/command" else ""
        rec = recorded.get(topic, 0)
        dropped_total += max(got - rec, 0)
        print(f"  {topic:34s} {got:8d} / {rec:8d}  dropped {got - rec:+d}{sent}")
    print(f"bag: {bag} ({sum(recorded.values())} messages, "
          f"{sum(f.stat().st_size for f in bag.iterdir()) / 2**20:.0f} MiB); dropped in all: {dropped_total}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
