"""The validation matrix's judgement (bench/validation_matrix.py) on numbers written here: the band between two
the orientation's wrap-around, the ensemble's spread, and the report's pass/fail and worst case."""

from __future__ import annotations

import numpy as np
import pytest
from validation_matrix import (
    BY_HAND,
    CASES,
    RUNNER,
    Member,
    MemberResult,
    SectionVerdict,
    all_members,
    members_of,
    render,
)


def test_the_ensemble_is_spread_symmetrically_about_the_nominal_insertion():
    members = members_of("paper", 30.0, 5)
    assert [m.d_mu for m in members] == pytest.approx([-0.1, -0.05, 0.0, 0.05, 0.1])
    assert [m.d_s for m in members] == pytest.approx([-1e-4, -5e-5, 0.0, 5e-5, 1e-4])
    assert len(all_members(5, quick=False)) == 5 * sum(len(mus) for _, mus, _ in CASES)
    paper = next(mus for name, mus, start in CASES if name == "paper" and start == RUNNER)
    assert paper == tuple(15.0 * k for k in range(24))
    by_hand = members_of("paper", 30.0, 5, BY_HAND)
    assert [m.command_time for m in by_hand] == pytest.approx([1.0, 2.0, 3.0, 4.0, 5.0])
    assert all(m.command_time == 0.0 for m in members)
    assert by_hand[0].case == "paper mu=30 by hand"


def _section(kind: str, measured, kim, rigid=None, mu=30.0) -> SectionVerdict:
    kim = np.array(kim)
    return SectionVerdict(1, kind, np.array(measured), kim, kim if rigid is None else np.array(rigid), mu)


def test_a_member_misses_on_a_bend_off_the_band_or_a_drifting_orientation():
    commanded = 30.0
    good = _section("bend", [0.0402, 0.06, 0.05], [0.04, 0.06, 0.05], [0.041, 0.06, 0.05])
    assert good.passes(commanded)
    off = _section("bend", [0.0418, 0.06, 0.05], [0.04, 0.06, 0.05], [0.041, 0.06, 0.05])   # 1.95 % above
    assert not off.passes(commanded) and off.worst_track == 0
    drifted = _section("bend", [0.04, 0.06, 0.05], [0.04, 0.06, 0.05], mu=32.5)
    assert not drifted.passes(commanded)
    straight = _section("straight", [0.0507, 0.05, 0.05], [0.05027] * 3, mu=40.0)   # mu is not judged there
    assert straight.passes(commanded)


def test_the_report_counts_cases_and_names_the_worst_bend():
    ok = MemberResult(Member("paper", 30.0, 0, -0.1, 0.0), [],
                      [_section("bend", [0.0402, 0.06, 0.05], [0.04, 0.06, 0.05], [0.041, 0.06, 0.05])])
    miss = MemberResult(Member("paper", 30.0, 1, 0.1, 0.0), [],
                        [_section("bend", [0.04, 0.0612, 0.05], [0.04, 0.06, 0.05])])
    faulted = MemberResult(Member("chain_3d", 0.0, 0, 0.0, 0.0), ["stuck at s = 1.000 m after 80.0 s"], [])
    text = render([ok, miss, faulted], 60.0, "python bench/validation_matrix.py")
    assert "**0 of 2 cases pass** (every member); 1 of 3 members pass." in text
    assert "worst bend: paper mu=30 member 1, section 1, track B: +2.00 % from the band" in text
    assert "chain_3d mu=0 member 0: stuck at s = 1.000 m" in text
    assert "| paper mu=30 | 1 / 2 | +2.00 |" in text
