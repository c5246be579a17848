"""Soak: the three nodes in lockstep for many minutes of sim time; memory growth of each node and dropped messages.

    python bench/bench_soak.py [--sim-minutes 10] [--network networks/straight.yaml] [--half-period 15]
                               [--install ros2_ws/install] [--out /tmp/soak]

The nodes are started exactly as the scenario runner starts them (mpc3_bringup.scenario.node_commands: the shipped
params files plus the scenario's `-p` values). This script is the user: it sends /mpc3/motor/command, +120 rpm and
-120 rpm in turns every `--half-period` s of sim time (so the robot climbs up and down the vertical straight pipe
for as long as the soak lasts), and counts every message of the main topics with its own raw subscriptions.
At the end it pauses the sim (~/pause), waits until nothing more arrives, stops the nodes (SIGINT) and reads the bag
back with rosbags. Prints: RSS of each node over sim time (psutil) and its growth in MiB per sim-minute after the
first sim-minute and over the soak's second half (least-squares slopes; a node's RSS steps up in
its first minutes), and per topic: received by this script vs recorded in the bag.
No assertions; the exit code is 1 only when the run itself fails (a node dies, the sim stops advancing).
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("mpc3_common", "mpc3_sim", "mpc3_differential", "mpc3_monitor", "mpc3_bringup"):
    sys.path.insert(0, str(REPO / "src" / _pkg))

STAMPED = ("/clock", "/joint_states", "/mpc3/track_torque_command", "/mpc3/motor/state",
           "/mpc3/differential/gear_speeds", "/odom", "/mpc3/track_a/contact", "/mpc3/track_b/contact_velocity")
UNSTAMPED = ("/mpc3/progress", "/mpc3/monitor/tracks", "/mpc3/motor/command")
COUNTED = STAMPED + UNSTAMPED
W_IN = 12.566370614359172     # rad/s, 120 rpm
GROWTH_TARGET = 0.1           # MiB per sim-minute of RSS growth, each node


def soak_scenario(network: str, minutes: float, half_period: float):
    from mpc3_common.config.scenario import ScenarioConfig

    total = minutes * 60.0
    points = [{"time": k * half_period, "speed": W_IN if k % 2 == 0 else -W_IN}
              for k in range(int(total / half_period) + 1)]
    return ScenarioConfig.model_validate({
        "name": "soak", "network": network, "drivetrain": "ood3",
        "motor": {"kind": "steps", "points": points}, "sim": {"mode": "lockstep"},
        "stop": {"at_end": False, "max_sim_time": total, "max_wall_time": 1e6}, "storage": "mcap"})


def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp (or Clock.clock) of a CDR message: the first field after the 4-byte encapsulation."""
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nanosec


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
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64

        from mpc3_monitor.topic_discovery import message_class

        self.node = rclpy.create_node("soak_counter", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.counts = dict.fromkeys(COUNTED, 0)
        self.sim_time = 0.0
        self.warmup = 0.0
        self.Float64 = Float64
        types = {"/clock": "rosgraph_msgs/msg/Clock", "/odom": "nav_msgs/msg/Odometry",
                 "/mpc3/progress": "std_msgs/msg/Float64MultiArray", "/mpc3/monitor/tracks":
                 "std_msgs/msg/Float64MultiArray", "/mpc3/motor/command": "std_msgs/msg/Float64",
                 "/mpc3/track_a/contact": "geometry_msgs/msg/WrenchStamped",
                 "/mpc3/track_b/contact_velocity": "geometry_msgs/msg/TwistStamped"}
        self.stamps: dict[str, list[int]] = {t: [] for t in STAMPED}
        self.late: dict[str, int] = dict.fromkeys(UNSTAMPED, 0)  # received at sim time >= the warm-up
        self.subs = [self.node.create_subscription(message_class(types.get(t, "sensor_msgs/msg/JointState")), t,
                                                   self._counter(t), deep, raw=True) for t in COUNTED]
        self.cmd_pub = self.node.create_publisher(Float64, "/mpc3/motor/command", deep)
        self.commands_sent = 0

    def _counter(self, topic: str):
        stamps = self.stamps.get(topic)

        def on_message(data: bytes) -> None:
            self.counts[topic] += 1
            if stamps is not None:
                stamp = cdr_stamp_ns(data)
                stamps.append(stamp)
                if topic == "/clock":
                    self.sim_time = stamp * 1e-9
            elif self.sim_time >= self.warmup:
                self.late[topic] += 1
        return on_message

    def command(self, speed: float) -> None:
        self.cmd_pub.publish(self.Float64(data=float(speed)))
        self.commands_sent += 1

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)


def call_pause(counter: Counter, timeout: float = 20.0) -> str:
    from std_srvs.srv import Trigger

    from mpc3_bringup.service_call import ServiceCallError, call_service

    client = counter.node.create_client(Trigger, "/mpc3_sim/pause")
    try:
        return call_service(client, Trigger.Request(), counter.spin, timeout).message
    except ServiceCallError as error:
        return str(error)
    finally:
        counter.node.destroy_client(client)


def bag_contents(bag: Path, warmup_ns: int) -> tuple[dict[str, int], dict[str, set[int]], dict[str, int]]:
    """Per topic: message count, the stamps of the stamped topics, and the count received after the warm-up."""
    from rosbags.rosbag2 import Reader

    counts: dict[str, int] = {}
    stamps: dict[str, set[int]] = {t: set() for t in STAMPED}
    late = dict.fromkeys(UNSTAMPED, 0)
    with Reader(bag) as reader:
        for conn, timestamp, data in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic in stamps:
                stamps[conn.topic].add(cdr_stamp_ns(data))
            elif conn.topic in late and timestamp >= warmup_ns:
                late[conn.topic] += 1
    return counts, stamps, late


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-minutes", type=float, default=10.0)
    parser.add_argument("--network", default="networks/straight.yaml")
    parser.add_argument("--half-period", type=float, default=15.0, help="s of sim time per direction")
    parser.add_argument("--install", type=Path, help="colcon install dir (default: the sourced environment)")
    parser.add_argument("--out", type=Path, default=Path("/tmp") / f"mpc3_soak_{os.getpid()}")
    parser.add_argument("--warmup", type=float, default=5.0, help="sim s before drops are counted")
    parser.add_argument("--sample-period", type=float, default=10.0, help="wall s between two RSS samples")
    args = parser.parse_args()

    import psutil
    import rclpy

    from mpc3_bringup.ros2run import start, workspace_env
    from mpc3_bringup.scenario import node_commands, wait_until_recorded
    from mpc3_common.config.scenario import profile_speed

    env = workspace_env(args.install) if args.install else dict(os.environ)
    if "ROS_DOMAIN_ID" not in env:
        from mpc3_common.domains import claim_domains

        env["ROS_DOMAIN_ID"] = str(claim_domains("bench").ids[0])   # locked until this process exits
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
    counter.warmup = args.warmup
    procs = {name: start(commands[name], env, args.out / f"{name}.log") for name in ("monitor", "differential",
                                                                                     "sim")}
    wait_until_recorded(counter.node, counter.spin, procs,
                        {name: args.out / f"{name}.log" for name in procs}, timeout=120.0)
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
    print("memory (RSS, MiB): start -> end, peak; growth per sim-minute (least-squares slope) after the first "
          f"sim-minute and over the second half (target: at most {GROWTH_TARGET:g})")
    half = counter.sim_time / 2.0
    for name, rows in samples.items():
        slopes = []
        for since in (60.0, half):
            later = [(t / 60.0, r) for t, r in rows if t >= since]
            slopes.append(fit_slope([t for t, _ in later], [r for _, r in later]))
        print(f"  {name:12s} {rows[0][1]:7.1f} -> {rows[-1][1]:7.1f}, peak {max(r for _, r in rows):7.1f}  "
              f"({rows[-1][1] - rows[0][1]:+.1f} MiB over {sim_minutes:.1f} sim-min); slope {slopes[0]:+.3f} "
              f"after the first minute, {slopes[1]:+.3f} over the second half")
    warmup_ns = round(args.warmup * 1e9)
    recorded, bag_stamps, bag_late = bag_contents(bag, warmup_ns)
    print(f"messages: received by this script / recorded in the bag; then, from sim time {args.warmup:g} s on "
          "(both subscribed), stamps received here but missing from the bag (dropped)")
    dropped_total = 0
    for topic in COUNTED:
        got, rec = counter.counts[topic], recorded.get(topic, 0)
        if topic in STAMPED:
            mine = {t for t in counter.stamps[topic] if t >= warmup_ns}
            missing = len(mine - bag_stamps[topic])
            extra = len({t for t in bag_stamps[topic] if t >= warmup_ns} - mine)
            detail = f"after warm-up: {len(mine)} here, dropped {missing}, missed here {extra}"
            dropped_total += missing
        else:
            detail = f"after warm-up: {counter.late[topic]} here / {bag_late[topic]} in the bag (unstamped)"
        sent = f" (sent {counter.commands_sent})" if topic == "/mpc3/motor/command" else ""
        print(f"  {topic:32s} {got:8d} / {rec:8d}{sent}; {detail}")
    first_clock = min(bag_stamps["/clock"]) * 1e-9 if bag_stamps["/clock"] else float("nan")
    print(f"first /clock in the bag: t = {first_clock:.4f} s (the sim's first step is t = 0)")
    print(f"bag: {bag} ({sum(recorded.values())} messages, "
          f"{sum(f.stat().st_size for f in bag.iterdir()) / 2**20:.0f} MiB); dropped after warm-up: {dropped_total}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
