"""Pure-physics benchmark of the paper's run (no ROS): speed and track-speed accuracy of mpc3_sim.world.

Drives the three tracks with EQUAL torques whose common value a PD servo on the mean track angle sets (what an
ideal 3-OOD does: equal output torques, mean output speed 12 rpm). Prints sim seconds, wall seconds, the real-time
factor and, per section, the mean track speeds over its steady part (robot fully inside) against Kim et al.

    python bench/bench_physics.py            # mu = 0, 30, 60 deg, the whole paper network
    python bench/bench_physics.py --quick    # mu = 0 only, stops after the elbow
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src" / "mpc3_sim"))

from mpc3_sim.config import load_network, load_robot  # noqa: E402
from mpc3_sim.geometry import PipeNetwork  # noqa: E402
from mpc3_sim.kinematics import theoretical_track_speeds  # noqa: E402
from mpc3_sim.world import SimWorld, WorldSettings  # noqa: E402

TRACK_RATE = 12.0 * 2.0 * math.pi / 60.0   # rad/s, 12 rpm
V_MEAN = TRACK_RATE * 0.04                  # m/s, 50.27 mm/s


class MeanAngleServo:
    """Equal torque on the three tracks: a spring-damper pulls the mean track angle to 12 rpm x t."""

    def __init__(self, rate: float = TRACK_RATE, stiffness: float = 2.0, damping: float = 0.1,
                 limit: float = 1.5) -> None:
        self.rate, self.k, self.d, self.limit = rate, stiffness, damping, limit

    def torque(self, t: float, angles: np.ndarray, speeds: np.ndarray) -> float:
        tau = self.k * (self.rate * t - float(angles.mean())) + self.d * (self.rate - float(speeds.mean()))
        return float(np.clip(tau, -self.limit, self.limit))


def paper_network() -> PipeNetwork:
    return PipeNetwork.from_config(load_network(REPO / "config" / "networks" / "paper.yaml"))


def run(mu_deg: float, network: PipeNetwork, settings: WorldSettings, stop_s: float | None = None,
        max_time: float = 90.0) -> dict:
    robot = load_robot(REPO / "config" / "robot.yaml")
    world = SimWorld(robot, network, mu_deg, settings)
    servo = MeanAngleServo()
    rows = []
    wall0 = time.perf_counter()
    passed = False
    while world.time < max_time:
        js = world.joint_state()
        world.step([servo.torque(world.time, js.position[:3], js.velocity[:3])] * 3)
        pr = world.progress()
        rows.append((pr.s, *(js.velocity[:3] * robot.module.track.sprocket_radius)))
        if pr.finished or (stop_s is not None and pr.s > stop_s):
            passed = pr.finished or stop_s is not None
            break
    wall = time.perf_counter() - wall0
    sim = world.time
    world.close()
    return {"mu": mu_deg, "sim": sim, "wall": wall, "rows": np.array(rows), "passed": passed}


def section_table(result: dict, network: PipeNetwork, half_length: float) -> list[tuple]:
    """Per section: (index, kind, measured (3,), theory (3,), error % (3,)) over the steady part."""
    rows = result["rows"]
    out = []
    mu = math.radians(result["mu"])
    for sec in network.sections:
        lo, hi = sec.s_start + half_length, sec.s_end - half_length
        if sec.index == 0:
            lo = sec.s_start + half_length + 0.05  # skip the start-up transient
        sel = (rows[:, 0] > lo) & (rows[:, 0] < hi)
        if sel.sum() < 10:
            continue
        measured = rows[sel, 1:].mean(axis=0)
        theory = theoretical_track_speeds(network, 0.5 * (lo + hi), mu, V_MEAN)
        out.append((sec.index, sec.kind, measured, theory, 100.0 * (measured - theory) / theory))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="mu = 0 only, up to the end of the elbow")
    ap.add_argument("--mu", type=float, nargs="*", help="orientations in deg (default 0 30 60)")
    args = ap.parse_args(argv)
    network = paper_network()
    settings = WorldSettings()
    mus = args.mu if args.mu else ([0.0] if args.quick else [0.0, 30.0, 60.0])
    stop = network.sections[1].s_end if args.quick else None
    robot = load_robot(REPO / "config" / "robot.yaml")
    for mu in mus:
        res = run(mu, network, settings, stop_s=stop)
        print(f"mu = {mu:5.1f} deg: {'passed' if res['passed'] else 'DID NOT PASS'}; sim {res['sim']:.2f} s, "
              f"wall {res['wall']:.2f} s, real-time factor {res['sim'] / res['wall']:.1f}x "
              f"({settings.physics_rate_hz:g} Hz, {settings.solver_iterations} iterations)")
        for idx, kind, meas, theo, err in section_table(res, network, robot.body.length / 2):
            print(f"  section {idx} {kind:8s} measured A/B/C {meas[0] * 1e3:6.2f} {meas[1] * 1e3:6.2f} "
                  f"{meas[2] * 1e3:6.2f} mm/s  theory {theo[0] * 1e3:6.2f} {theo[1] * 1e3:6.2f} "
                  f"{theo[2] * 1e3:6.2f}  error % {err[0]:+5.2f} {err[1]:+5.2f} {err[2]:+5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
