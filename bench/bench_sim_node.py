"""Per-step overhead of the sim node in lockstep: (wall time per control step in the node, answered by a
constant-torque replier in another process) minus (wall time per step of the bare world doing the same).

    python bench/bench_sim_node.py [--steps 2400] [--network networks/straight.yaml] [--torque 0.3]

Prints both rates, the ratio and the overhead in microseconds per control step. No assertions.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("mpc3_common", "mpc3_sim"):
    sys.path.insert(0, str(REPO / "src" / _pkg))


def replier(steps: int, torque: float) -> None:
    """Answer every /joint_states with constant torques; print sim seconds per wall second over `steps`."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from mpc3_sim.sim_node import STREAM_QOS

    rclpy.init()
    node = rclpy.create_node("bench_replier")
    pub = node.create_publisher(JointState, "/mpc3/track_torque_command", STREAM_QOS)
    reply = JointState(name=["track_a", "track_b", "track_c"], effort=[torque] * 3)
    seen = {"n": 0, "t0": None, "s0": 0.0, "t1": None, "s1": 0.0}

    def on_state(msg: JointState) -> None:
        reply.header.stamp = msg.header.stamp
        pub.publish(reply)
        seen["n"] += 1
        t_sim = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if seen["n"] == 100:
            print("start", flush=True)
            seen["t0"], seen["s0"] = time.perf_counter(), t_sim
        elif seen["n"] == 100 + steps:
            seen["t1"], seen["s1"] = time.perf_counter(), t_sim
            print("end", flush=True)

    node.create_subscription(JointState, "/joint_states", on_state, STREAM_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    last, deadline = -1, time.monotonic() + 30.0
    while seen["t1"] is None:
        ex.spin_once(timeout_sec=1.0)
        if seen["n"] != last:
            last, deadline = seen["n"], time.monotonic() + 30.0
        elif time.monotonic() > deadline:
            raise SystemExit("no /joint_states for 30 s: the sim node is not running")
    wall = seen["t1"] - seen["t0"]
    print(f"{steps / wall:.1f} {(seen['s1'] - seen['s0']) / wall:.3f}", flush=True)
    node.destroy_node()
    rclpy.shutdown()


def bare_world(network: str, steps: int, torque: float, control_rate: float) -> tuple[float, float]:
    """Control steps per wall second, and CPU us per step, of world.step + joint_state alone."""
    from mpc3_sim.sim_node import build_world
    from mpc3_sim.sim_params import SPECS, validate

    values = {s.name: s.default for s in SPECS}
    values.update(network_config=network, control_rate_hz=control_rate)
    params, problems = validate(values)
    assert params is not None, problems
    world, _, _ = build_world(params)
    for _ in range(100):
        world.step([torque] * 3, params.substeps)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        world.step([torque] * 3, params.substeps)
        world.joint_state()
    rate = steps / (time.perf_counter() - t0)
    cpu_us = (time.process_time() - c0) / steps * 1e6
    world.close()
    return rate, cpu_us


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2400)
    ap.add_argument("--network", default="networks/straight.yaml")
    ap.add_argument("--torque", type=float, default=0.3)
    ap.add_argument("--control-rate", type=float, default=240.0)
    ap.add_argument("--state-rate", type=float, default=60.0, help="state_publish_rate_hz (0: off)")
    ap.add_argument("--marker-rate", type=float, default=10.0, help="marker_rate_hz (0: off)")
    ap.add_argument("--replier", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.replier:
        replier(args.steps, args.torque)
        return
    from mpc3_common.domains import claim_domains

    env = dict(os.environ, ROS_DOMAIN_ID=str(claim_domains("bench").ids[0]), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=os.pathsep.join([str(REPO / "src" / "mpc3_sim"), os.environ.get("PYTHONPATH", "")]))
    sim = subprocess.Popen([sys.executable, "-m", "mpc3_sim.sim_node", "--ros-args", "-p",
                            f"network_config:={args.network}", "-p", f"control_rate_hz:={args.control_rate}",
                            "-p", f"state_publish_rate_hz:={args.state_rate}",
                            "-p", f"marker_rate_hz:={args.marker_rate}"],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sim_proc = psutil.Process(sim.pid)
    try:
        rep = subprocess.Popen([sys.executable, __file__, "--replier", "--steps", str(args.steps), "--torque",
                                str(args.torque)], env=env, stdout=subprocess.PIPE, text=True)
        assert rep.stdout is not None
        cpu = []
        for line in rep.stdout:
            if line.strip() in ("start", "end"):
                t = sim_proc.cpu_times()
                cpu.append(t.user + t.system)
            else:
                steps_per_s, factor = (float(x) for x in line.split())
        rep.wait(60)
    finally:
        sim.terminate()
        sim.wait(20)
    node_cpu_us = (cpu[1] - cpu[0]) / args.steps * 1e6
    bare, bare_cpu_us = bare_world(args.network, args.steps, args.torque, args.control_rate)
    print(f"node+replier: {steps_per_s:.0f} control steps/s ({factor:.2f}x real time); "
          f"sim process CPU {node_cpu_us:.0f} us per control step")
    print(f"bare world:   {bare:.0f} control steps/s; CPU {bare_cpu_us:.0f} us per control step")
    print(f"ratio bare/node (wall) = {bare / steps_per_s:.2f}; sim node CPU overhead "
          f"{node_cpu_us - bare_cpu_us:.0f} us per control step (messages, executor, decimated topics)")


if __name__ == "__main__":
    main()
