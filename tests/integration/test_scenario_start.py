"""The runner resumes the sim only once the differential will get the motor command (command_delivered) and has
reported the first one taken (command_taken), sending it again until it is (resending): a constant-command run
then repeats bit for bit."""

from __future__ import annotations

import re
from types import SimpleNamespace

import pytest

from mpc3_bringup.scenario import (
    COMMAND_TOPIC,
    command_delivered,
    command_taken,
    recording_settled,
    resending,
    run_scenario,
)
from mpc3_common.config import config_dir
from mpc3_common.config.scenario import load_scenario


class FakeGraph:
    def __init__(self, *subscribers: str):
        self.subscribers = subscribers

    def get_subscriptions_info_by_topic(self, topic: str):
        assert topic == COMMAND_TOPIC
        return [SimpleNamespace(node_name=n) for n in self.subscribers]


class FakePublisher:
    def __init__(self, matched: int):
        self.matched = matched

    def get_subscription_count(self) -> int:
        return self.matched


def test_waits_for_the_differential_in_the_graph():
    assert not command_delivered(FakeGraph(), FakePublisher(0))
    assert not command_delivered(FakeGraph("mpc3_monitor"), FakePublisher(1))


def test_waits_until_the_publisher_matched_every_subscriber_it_sees():
    graph = FakeGraph("mpc3_monitor", "mpc3_differential")
    assert not command_delivered(graph, FakePublisher(1))   # discovered, not yet matched: a command could be lost
    assert command_delivered(graph, FakePublisher(2))


def test_the_first_command_counts_once_the_differential_reports_it():
    assert not command_taken({})                                   # no diagnostics from the differential yet
    assert not command_taken({"command (rad/s)": "0", "command age (s)": "never"})
    assert command_taken({"command (rad/s)": "12.5664", "command age (s)": "0.002"})


def test_the_first_command_is_sent_again_each_period_until_it_is_taken():
    now = [0.0]
    sent: list[float] = []
    taken = [False]
    condition = resending(lambda: sent.append(now[0]), lambda: taken[0], 1.0, clock=lambda: now[0])
    while now[0] < 2.5:                     # lost twice: sent at 0, 1 and 2 s, polled every 50 ms
        assert not condition()
        now[0] += 0.05
    assert sent == pytest.approx([0.0, 1.0, 2.0], abs=0.051)
    taken[0] = True                         # the differential reports it: no more sends
    assert condition() and condition()
    assert len(sent) == 3


def test_a_command_taken_at_once_is_sent_once():
    sent: list[int] = []
    condition = resending(lambda: sent.append(1), lambda: bool(sent), 1.0, clock=lambda: 0.0)
    assert not condition() and condition()
    assert sent == [1]


def joint_states(bag, until: float) -> list[bytes]:
    """The raw CDR of every /joint_states message stamped up to `until` s of sim time."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        return [bytes(raw) for _, t, raw in reader.messages(connections=conns) if t <= until * 1e9]


@pytest.mark.ros
def test_a_constant_command_run_repeats_bit_for_bit(tmp_path, node_env):
    paper = load_scenario(config_dir() / "scenarios" / "paper_mu0.yaml")
    until = 1.5
    short = paper.model_copy(update={"stop": paper.stop.model_copy(update={"max_sim_time": until})})
    runs = []
    for k in range(2):
        result = run_scenario(short, tmp_path / f"run{k}", tmp_path / f"logs{k}", env=node_env, progress=False)
        assert result.sim_time >= until
        runs.append(joint_states(result.bag, until))
    # both bags hold the run from its first step; where the runner stopped each one differs by a message or two
    common = min(len(runs[0]), len(runs[1]))
    assert common >= 40                  # 30 Hz over 1.5 s of sim time
    assert runs[0][:common] == runs[1][:common]


@pytest.mark.ros
def test_a_stall_is_told_from_the_progress_samples_themselves(tmp_path, node_env):
    # ood3 on the low-friction strip: the free track spins at the elbow entry and the robot stops there
    from mpc3_bringup.scenario import ScenarioFailedError

    scenario = load_scenario(config_dir() / "scenarios" / "low_friction_mu0.yaml")
    scenario = scenario.model_copy(update={"drivetrain": "ood3"})
    with pytest.raises(ScenarioFailedError, match=r"robot stalled: s = 0\.55\d m \(section 1\)") as failed:
        run_scenario(scenario, tmp_path / "bag", tmp_path / "logs", env=node_env, progress=False)
    # the verdict and its t come from the sim's own progress samples (stall_time, 5 s, after the last 5 mm of
    # progress), not from the runner's own timing
    t = float(re.search(r"\(t = ([0-9.]+) s\)", str(failed.value)).group(1))
    assert t > 10.0, failed.value          # the climb to the strip (0.45 m at 50 mm/s), then the 5 s without progress
    # the runner paused the sim and let the recorder settle before stopping it: the bag holds every step up to the
    # verdict, and the analysis ends there: both at the first stalled sample
    from mpc3_monitor.analysis import AnalysisOptions, analyze_bag
    from mpc3_monitor.analysis.pipeline import stall_verdict

    result = analyze_bag(tmp_path / "bag", AnalysisOptions(figures=False))
    assert any("the robot stalled" in w for w in result.warnings)
    assert abs(result.data.t[-1] - t) <= 0.005            # the message rounds t to 10 ms
    # the same rule over the recorded samples calls the stall at the same sample
    t_recorded, _ = stall_verdict(result.data.t, result.data.s, scenario)
    assert abs(t_recorded - t) <= 0.005


def test_the_recording_has_settled_once_two_reports_agree():
    reports = [(10, 5), (20, 10)]
    assert not recording_settled(reports, since=2)            # no report since the pause yet
    reports.append((25, 12))
    assert not recording_settled(reports, since=2)            # one: still draining, maybe
    reports.append((26, 13))
    assert not recording_settled(reports, since=2)
    reports.append((26, 13))
    assert recording_settled(reports, since=2)
