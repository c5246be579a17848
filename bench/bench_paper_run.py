"""The paper's run over ROS 2 against the same run without ROS, measured in one benchmark run.

1. Pure physics: SimWorld driven in-process by the ood3 drivetrain, stepped like the nodes (bench/paper_run.py),
   with the sim node's physics settings (config/params/sim.yaml) and the scenario's rates.
2. The three nodes over DDS in lockstep: `scenario` (mpc3_bringup.scenario.run_scenario) starts sim_node,
   differential_node and monitor_node as `ros2 run` would, records the bag, stops when the robot leaves the pipe.

Prints both real-time factors, their ratio, the lockstep round-trip latency the sim measured (median, p99) and the
peak RSS of each node. Run with the workspace sourced (`make bench` does):

    source ros2_ws/install/setup.bash && python bench/bench_paper_run.py [--scenario paper_mu0]
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_run import paper_run

from mpc3_bringup.scenario import run_scenario, scenario_path
from mpc3_common.config import load_scenario
from mpc3_common.domains import claim_domains
from mpc3_sim.sim_params import world_settings_values
from mpc3_sim.world import WorldSettings

REPO = Path(__file__).resolve().parents[1]
LATENCY = re.compile(r"lockstep round trip: median (?P<median>[0-9.]+) us, p99 (?P<p99>[0-9.]+) us")
RATIO_TARGET = 1.3     # the DDS run's wall time over the pure physics', per sim second
RTF_TARGET = 6.0       # the DDS run's real-time factor on the 2-core machine
STEPPED = re.compile(r"stepped (?P<sim>[0-9.]+) s of sim time in (?P<wall>[0-9.]+) s of wall time")


def sim_parameters(scenario) -> dict:
    """The sim node's parameters in the scenario's run: its params file, then what the scenario sets."""
    doc = yaml.safe_load((REPO / "config" / "params" / "sim.yaml").read_text())
    return {**doc["mpc3_sim"]["ros__parameters"], **scenario.sim.node_parameters()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_mu0")
    args = parser.parse_args()
    scenario = load_scenario(scenario_path(args.scenario))

    params = sim_parameters(scenario)
    pure = paper_run(scenario.orientation_deg, settings=WorldSettings(**world_settings_values(params)),
                     control_rate_hz=params["control_rate_hz"])
    print(f"pure physics : {pure.sim_time:7.2f} s sim in {pure.wall_time:6.2f} s wall = "
          f"{pure.real_time_factor:5.2f}x real time (finished: {pure.finished})")

    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(claim_domains("bench").ids[0])   # locked until this process exits
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with tempfile.TemporaryDirectory(prefix="mpc3_bench_") as tmp:
        bag = Path(tmp) / "bag"
        runner_cpu0 = time.process_time()
        ros = run_scenario(scenario, bag, Path(tmp) / "logs", env=env, progress=False)
        runner_cpu = time.process_time() - runner_cpu0
        sim_log = ros.logs["sim"].read_text(errors="replace")
    stepped = STEPPED.search(sim_log)
    if stepped is None:
        print("the sim log has no 'stepped ... s of sim time' line:\n" + sim_log[-2000:])
        return 1
    sim_s, wall_s = float(stepped["sim"]), float(stepped["wall"])
    stepping_rtf = sim_s / wall_s
    print(f"ROS lockstep : {sim_s:7.2f} s sim in {wall_s:6.2f} s wall (sim stepping) = {stepping_rtf:5.2f}x real time "
          f"({ros.wall_time:.2f} s wall with node start-up: {ros.real_time_factor:.2f}x; stop: {ros.stop_reason})")
    # Compare wall time per second of sim time of the two runs.
    slowdown = (wall_s / sim_s) / (pure.wall_time / pure.sim_time)
    print(f"ratio        : ROS run is {slowdown:.2f}x slower than pure physics (target <= {RATIO_TARGET:g}); "
          f"ROS real-time factor {stepping_rtf:.2f} (target >= {RTF_TARGET:g})")
    match = LATENCY.search(sim_log)
    if match:
        print(f"lockstep round trip (sim publishes /joint_states -> torque reply): median {match['median']} us, "
              f"p99 {match['p99']} us")
    else:
        print("lockstep round trip: the sim log has no latency line")
    for name, mib in ros.peak_rss_mib.items():
        print(f"node {name:12s}: peak RSS {mib:7.1f} MiB, CPU {ros.cpu_seconds[name]:6.2f} s")
    print(f"scenario runner (this process: motor command, progress): CPU {runner_cpu:6.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
