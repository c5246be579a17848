"""Recording throughput of the monitor node over DDS: how many sim-like control steps per second it keeps up with.

Starts `python -m mpc3_monitor.monitor_node` (source tree, or the sourced workspace) on its own ROS domain, then
publishes STEPS control steps of the sim's stream topics (/clock, /joint_states, 3 contacts, 3 contact
velocities, /mpc3/progress, the torque reply: 10 messages a step) as fast as one publisher can, waits until the
monitor's recorder (its /diagnostics) has every message, and prints steps/s recorded, the ratio to the sim's
240 Hz control rate (real time), and whether every message reached the bag.

    python bench/bench_monitor_recording.py [--steps 3000] [--storage mcap|sqlite3] [--executor events|...]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for pkg in ("mpc3_common", "mpc3_sim", "mpc3_differential", "mpc3_monitor", "mpc3_bringup"):
    sys.path.insert(0, str(REPO / "src" / pkg))

CONTROL_RATE = 240.0


def main() -> int:
    mon: list[subprocess.Popen] = []
    try:
        return run(mon)
    finally:
        if mon and mon[0].poll() is None:
            mon[0].kill()
            mon[0].wait(10)


def run(started: list[subprocess.Popen]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--storage", default="mcap", choices=("mcap", "sqlite3"))
    ap.add_argument("--executor", default="events", choices=("events", "single_threaded"))
    args = ap.parse_args()

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from mpc3_common.domains import claim_domains

    domain = claim_domains("bench").ids[0]          # locked until this process exits
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=os.pathsep.join([str(REPO / "src" / "mpc3_sim"), str(REPO / "src" / "mpc3_monitor"),
                                           os.environ.get("PYTHONPATH", "")]))
    tmp = Path(tempfile.mkdtemp(prefix="bench_monitor_"))
    bag = tmp / "bag"
    mon = subprocess.Popen([sys.executable, "-m", "mpc3_monitor.monitor_node", "--ros-args", "-p",
                            f"bag_path:={bag}", "-p", f"storage:={args.storage}", "-p", f"executor:={args.executor}",
                            "-p", "diagnostics_period:=0.2",
                            "-p", "use_sim_time:=true"], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, start_new_session=True)
    started.append(mon)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_publisher", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10000)
    topics = {"/clock": Clock, "/joint_states": JointState, "/mpc3/track_torque_command": JointState,
              "/mpc3/progress": Float64MultiArray}
    for n in ("track_a", "track_b", "track_c"):
        topics[f"/mpc3/{n}/contact"] = WrenchStamped
        topics[f"/mpc3/{n}/contact_velocity"] = TwistStamped
    pubs = {t: node.create_publisher(cls, t, qos) for t, cls in topics.items()}
    recorded: dict[str, int] = {}

    def on_diag(msg) -> None:
        for st in msg.status:
            if st.name == "mpc3_monitor: recorder":
                recorded.update({kv.key[6:]: int(kv.value) for kv in st.values if kv.key.startswith("count ")})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    deadline = time.monotonic() + 60
    while not all(p.get_subscription_count() for p in pubs.values()):
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline or mon.poll() is not None:
            print("monitor did not subscribe", file=sys.stderr)
            return 1
    js = JointState(name=["track_a", "track_b", "track_c"], position=[0.0] * 3, velocity=[1.25] * 3,
                    effort=[0.1] * 3)
    msgs = {t: cls() for t, cls in topics.items()}
    msgs["/joint_states"] = js
    msgs["/mpc3/progress"] = Float64MultiArray(data=[0.1, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    for k in range(args.steps):
        sec, nsec = divmod(int(k * 1e9 / CONTROL_RATE), 1_000_000_000)
        msgs["/clock"].clock.sec, msgs["/clock"].clock.nanosec = sec, nsec
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        for t, p in pubs.items():
            p.publish(msgs[t])
    t_pub = time.perf_counter() - t0
    deadline = time.monotonic() + 120
    while not all(recorded.get(t, 0) >= args.steps for t in topics) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
    t_all = time.perf_counter() - t0
    mon.send_signal(signal.SIGINT)
    code = mon.wait(60)
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    complete = all(counts.get(t) == args.steps for t in topics)
    steps_per_s = args.steps / t_all
    print(f"storage {args.storage}, executor {args.executor}: {args.steps} steps x {len(topics)} topics "
          f"published in {t_pub:.2f} s, "
          f"all recorded after {t_all:.2f} s")
    print(f"recorded {steps_per_s:.0f} steps/s = {steps_per_s * len(topics):.0f} messages/s; "
          f"ratio to {CONTROL_RATE:g} Hz real time: {steps_per_s / CONTROL_RATE:.2f}")
    print(f"bag complete: {complete} (monitor exit code {code}); bag at {bag}")
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return 0 if complete and code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
