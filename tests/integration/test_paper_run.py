"""One whole paper run through the real nodes over DDS, at an orientation the model was not tuned on, judged
against Kim et al.'s law as kim_by_hand writes it out.

The bag is read here with rosbags, not with the project's analysis: the track surface speeds come from the
drive joints' velocities on /joint_states times the sprocket radius of config/robot.yaml, the body's arc length
from /mpc3/progress (matched by its stamp), and each track's mean is taken over the steady part of each section,
while the whole body is inside it, 20 mm in from its ends. The straights must be within 1 % of the commanded
speed, the bends within 1.5 % of Kim's speeds at the tracks' own mean. Then `analyze` on the same bag must find
the same means and the same theory, so the analysis is checked on a bag recorded by the real nodes.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from kim_by_hand import ROBOT_FILE, kim, pipe_radius, sections_by_hand

from conftest import next_domain_id, node_environment
from mpc3_bringup.scenario import load_scenario, run_scenario
from mpc3_common import interfaces as api
from mpc3_common.config import config_dir
from mpc3_monitor import analyze

pytestmark = pytest.mark.ros

# Neither 0, 30 nor 60, the orientations of the shipped scenarios; 135 deg puts the tracks where 15 deg would,
# turned by one track, so it also checks that each track's theory follows its own place round the pipe.
MU_DEG = 135.0
INPUT_SPEED = 4.0 * math.pi                     # rad/s, the paper's 120 rpm on the input shaft
ROBOT = yaml.safe_load(ROBOT_FILE.read_text())["robot"]
SPROCKET_RADIUS = ROBOT["module"]["track"]["sprocket_radius"]
HALF_LENGTH = ROBOT["body"]["length"] / 2.0
V_COMMANDED = INPUT_SPEED / 10.0 * SPROCKET_RADIUS   # the 3-OOD's 10:1 from the input shaft to the tracks
STRAIGHT_TOL, BEND_TOL = 0.01, 0.015
# m: a steady window keeps this far in from both ends of its section (as analyze's default settle margin): the
# robot starts from rest at the entry (its acceleration takes about 10 mm) and settles into each section it enters
MARGIN = 0.02


def track_speeds_and_arc_length(bag) -> tuple[np.ndarray, np.ndarray]:
    """(s (N,) m, track surface speeds (N, 3) m/s) of every /joint_states whose stamp /mpc3/progress also has."""
    from rosbags.highlevel import AnyReader

    progress: dict[int, float] = {}
    joints: dict[int, list[float]] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in ("/" + api.PROGRESS, "/" + api.JOINT_STATES)]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/" + api.PROGRESS:
                fields = api.PROGRESS_LAYOUT.read(msg.data)
                progress[round(fields["stamp"] * 1e9)] = fields["s"]
            else:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                by_name = dict(zip(msg.name, msg.velocity, strict=True))
                joints[stamp] = [by_name[t] * SPROCKET_RADIUS for t in api.TRACK_NAMES]
    stamps = sorted(set(progress) & set(joints))
    assert len(stamps) > 0.9 * len(joints), "progress and joint states share their stamps"
    return np.array([progress[k] for k in stamps]), np.array([joints[k] for k in stamps])


@dataclass(frozen=True)
class PaperRun:
    bag: Path
    means: list[tuple[int, dict, np.ndarray]]    # steady_means of the bag, read once


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory, workspace) -> PaperRun:
    """The one run both tests judge (about 20 s of wall time), on a domain of this test session's own."""
    tmp = tmp_path_factory.mktemp("paper_run")
    env = node_environment(workspace, next_domain_id())
    paper = load_scenario(config_dir() / "scenarios" / "paper_mu0.yaml")
    scenario = paper.model_copy(update={"name": f"paper_mu{MU_DEG:g}", "orientation_deg": MU_DEG})
    bag = run_scenario(scenario, tmp / "bag", tmp / "logs", env=env, progress=False).bag
    return PaperRun(bag, steady_means(*track_speeds_and_arc_length(bag)))


def limp_steps(bag) -> str:
    """The sim's last count of steps run with no torque reply: a loaded machine's limp steps perturb the run."""
    from rosbags.highlevel import AnyReader

    count = "unknown"
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/" + api.DIAGNOSTICS]
        for conn, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.name == api.SIM_STATUS:
                    count = next((kv.value for kv in status.values if kv.key == api.KEY_LIMP_STEPS), count)
    return count


def steady_means(s: np.ndarray, speeds: np.ndarray) -> list[tuple[int, dict, np.ndarray]]:
    """(index, section, each track's mean speed) of every section long enough to hold the whole body."""
    out = []
    for k, (start, end, sec) in enumerate(sections_by_hand()):
        if end - start <= 2.0 * (HALF_LENGTH + MARGIN):
            continue                 # the last straight, 150 mm: the 200 mm body is never wholly inside it
        inside = (s >= start + HALF_LENGTH + MARGIN) & (s <= end - HALF_LENGTH - MARGIN)
        assert inside.sum() >= 30, f"section {k}: {inside.sum()} samples in its steady window"
        out.append((k, sec, speeds[inside].mean(axis=0)))
    return out


def test_every_track_follows_kim_in_every_section(paper_run):
    r = pipe_radius()
    limp = limp_steps(paper_run.bag)
    for k, sec, mean in paper_run.means:
        if sec["type"] == "straight":
            np.testing.assert_allclose(mean, V_COMMANDED, rtol=STRAIGHT_TOL, err_msg=f"straight {k}, limp steps {limp}")
        else:
            theory = kim(mean.mean(), sec["radius"], r, MU_DEG, sec.get("plane_deg", 0.0))
            np.testing.assert_allclose(mean, theory, rtol=BEND_TOL, err_msg=f"bend {k}, limp steps {limp}")


def test_the_analysis_of_the_real_bag_agrees_with_the_hand_computation(paper_run, tmp_path):
    out = tmp_path / "analysis"
    assert analyze.main([str(paper_run.bag), "--no-figures", "--quiet", "--out", str(out)]) == 0
    with (out / "sections.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    r = pipe_radius()
    for k, sec, mean in paper_run.means:
        for i, track in enumerate(api.TRACK_NAMES):
            row = next(x for x in rows if x["section"].split()[0] == str(k) and x["track"] == track)
            assert float(row["sim_mean_mps"]) == pytest.approx(mean[i], abs=2e-4), (k, track)
            theory = (kim(mean.mean(), sec["radius"], r, MU_DEG, sec.get("plane_deg", 0.0))[i]
                      if sec["type"] == "bend" else mean.mean())
            assert float(row["theory_mps"]) == pytest.approx(theory, abs=2e-4), (k, track)
