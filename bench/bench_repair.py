"""`repair` of bags whose recorder was killed: MB/s, and whether the time scales linearly with the bag's size.

For each size, a child process records sim-like control steps with the monitor's own BagRecorder (/clock,
/joint_states with every joint, 3 contact wrenches, 3 contact velocities, /mpc3/progress, the torque reply;
flushed every 240 steps, as the monitor flushes about once a second of sim) and is then SIGKILLed: no summary,
no footer, no metadata.yaml. The last flushed chunk is then torn by a few bytes, as a kill inside a write leaves
it. `repair_bag` is timed in this process (imports done beforehand) and the bag is read back with rosbags.

    python bench/bench_repair.py [--sizes-mb 15 150]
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
for pkg in ("mpc3_common", "mpc3_monitor"):
    sys.path.insert(0, str(REPO / "src" / pkg))

FLUSH_EVERY = 240          # control steps between flushes
TORN_BYTES = 100           # cut off the end of the file
RATE_TARGET = 10.0         # MB/s of repair (disk speed rather than decoding)


def record_then_die(bag: Path, megabytes: float) -> None:
    """Child: record until the storage file holds `megabytes`, flush, and die by SIGKILL."""
    import numpy as np
    from rosbags.typesys.stores import ros2_jazzy as m

    from mpc3_common import interfaces as api
    from mpc3_monitor.recorder import BagRecorder, jazzy_typestore

    ts = jazzy_typestore()
    joints = [*api.TRACK_NAMES, api.INPUT_SHAFT_JOINT] + [f"module_{x}_{j}" for x in "abc"
                                                          for j in ("slide", "tilt", "roller_0", "roller_2",
                                                                    "roller_0_yaw", "roller_2_yaw")]
    topics = {"/clock": "rosgraph_msgs/msg/Clock", "/joint_states": "sensor_msgs/msg/JointState",
              "/mpc3/progress": "std_msgs/msg/Float64MultiArray",
              "/mpc3/track_torque_command": "sensor_msgs/msg/JointState"}
    topics.update({"/" + t: "geometry_msgs/msg/WrenchStamped" for t in api.TRACK_CONTACTS})
    topics.update({"/" + t: "geometry_msgs/msg/TwistStamped" for t in api.TRACK_CONTACT_VELOCITIES})
    rec = BagRecorder(bag, storage="mcap")
    rec.open()
    for topic, msgtype in topics.items():
        rec.add_topic(topic, msgtype)
    rng = np.random.default_rng(0)

    def cdr(msg) -> bytes:
        return ts.serialize_cdr(msg, msg.__msgtype__)

    step = 0
    while True:
        t_ns = step * 1_000_000_000 // 240
        stamp = m.builtin_interfaces__msg__Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        header = m.std_msgs__msg__Header(stamp=stamp, frame_id="")
        v = rng.normal(size=len(joints))
        joint_state = m.sensor_msgs__msg__JointState
        rec.write("/clock", t_ns, cdr(m.rosgraph_msgs__msg__Clock(clock=stamp)))
        rec.write("/joint_states", t_ns, cdr(joint_state(header=header, name=joints, position=v, velocity=v,
                                                         effort=v)))
        rec.write("/mpc3/track_torque_command", t_ns, cdr(joint_state(
            header=header, name=list(api.TRACK_NAMES), position=np.zeros(0), velocity=v[:3], effort=v[:3])))
        layout = m.std_msgs__msg__MultiArrayLayout(dim=[], data_offset=0)
        rec.write("/mpc3/progress", t_ns, cdr(m.std_msgs__msg__Float64MultiArray(layout=layout, data=v[:5])))
        for i, (contact, velocity) in enumerate(zip(api.TRACK_CONTACTS, api.TRACK_CONTACT_VELOCITIES, strict=True)):
            vec = m.geometry_msgs__msg__Vector3(x=v[i], y=v[i + 1], z=v[i + 2])
            frame = m.std_msgs__msg__Header(stamp=stamp, frame_id=api.CONTACT_FRAMES[i])
            rec.write("/" + contact, t_ns, cdr(m.geometry_msgs__msg__WrenchStamped(
                header=frame, wrench=m.geometry_msgs__msg__Wrench(force=vec, torque=vec))))
            rec.write("/" + velocity, t_ns, cdr(m.geometry_msgs__msg__TwistStamped(
                header=frame, twist=m.geometry_msgs__msg__Twist(linear=vec, angular=vec))))
        step += 1
        if step % FLUSH_EVERY == 0:
            rec.flush()
            if rec.storage_file.stat().st_size >= megabytes * 1e6:
                os.kill(os.getpid(), signal.SIGKILL)


def killed_bag(folder: Path, megabytes: float) -> Path:
    bag = folder / f"killed_{megabytes:g}mb"
    child = subprocess.run([sys.executable, __file__, "--record-then-die", str(bag), str(megabytes)],
                           capture_output=True, text=True, timeout=900)
    if child.returncode != -signal.SIGKILL:
        raise SystemExit(f"the recording child ended with {child.returncode}, not SIGKILL: {child.stderr[-2000:]}")
    storage = next(bag.glob("*.mcap"))
    os.truncate(storage, storage.stat().st_size - TORN_BYTES)
    return bag


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes-mb", type=float, nargs="+", default=[15.0, 150.0])
    ap.add_argument("--record-then-die", nargs=2, metavar=("BAG", "MB"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.record_then_die:
        record_then_die(Path(args.record_then_die[0]), float(args.record_then_die[1]))
        return 1                                      # not reached: the child dies by SIGKILL

    from rosbags.rosbag2 import Reader

    from mpc3_monitor.repair import repair_bag

    rates = []
    with tempfile.TemporaryDirectory(prefix="mpc3_bench_repair_") as tmp:
        for mb in args.sizes_mb:
            bag = killed_bag(Path(tmp), mb)
            size = next(bag.glob("*.mcap")).stat().st_size
            t0 = time.perf_counter()
            report = repair_bag(bag)
            wall = time.perf_counter() - t0
            with Reader(bag) as reader:
                readable = reader.message_count
            rates.append(size / 1e6 / wall)
            print(f"repair of a killed {size / 1e6:.1f} MB bag ({report.message_count} messages): {wall:.2f} s, "
                  f"{rates[-1]:.1f} MB/s (target >= {RATE_TARGET:g}); {readable} messages readable afterwards")
    if len(rates) > 1:
        print(f"scaling: {rates[-1] / rates[0]:.2f} x the MB/s of the smallest bag at "
              f"{args.sizes_mb[-1] / args.sizes_mb[0]:g} x its size (target: 1.00 = linear)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
