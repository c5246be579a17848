"""The 3-OOD assembled from its parts: the paper's eq. (1)-(4), the open-differential law at all six gear sets,
the input/output constraint, equal torques, power balance, and the internal mode."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_differential.gear_train import Gear, GearTrain
from mpc3_differential.ood3 import (
    ID_RINGS,
    ID_SIDES,
    INPUT,
    MESH_PAIRS,
    OD_RINGS,
    OD_SIDES,
    OUTPUTS,
    build_ood3,
)
from mpc3_differential.open_differential import OpenDifferential

K, J = 20.0, 2.0
RPM = 2 * math.pi / 60
speeds3 = st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=3, max_size=3).map(np.array)
accels3 = st.lists(st.floats(-200.0, 200.0, allow_nan=False), min_size=3, max_size=3).map(np.array)
torque = st.floats(-0.5, 0.5, allow_nan=False)
small_inertia = st.floats(0.0, 1e-3, allow_nan=False)


def test_structure_is_the_papers():
    train = build_ood3()
    assert len(train.names) == 22           # U, R1..R6, S1..S12, O1..O3
    assert len(train.parts) == 18           # 3 worm meshes, 3 2-ODs, 6 side meshes, 3 2-IDs, 3 output pairs
    diffs = [p for p in train.parts if isinstance(p, OpenDifferential)]
    assert [p.role for p in diffs] == ["2-OD"] * 3 + ["2-ID"] * 3
    # Each 2-ID collects one side gear of each of two adjacent 2-ODs.
    partner = dict(MESH_PAIRS)
    od_of = {s: i for i, pair in enumerate(OD_SIDES) for s in pair}
    back = {v: k for k, v in partner.items()}
    for m, (a, b) in enumerate(ID_SIDES):
        assert {od_of[back[a]], od_of[back[b]]} == {m, (m + 1) % 3}
    assert train.n_internal == 1
    print(train.describe())


@given(speeds3)
def test_input_speed_follows_from_the_outputs_and_outputs_average_to_j_wu_over_k(w_o):
    train = build_ood3(K, J)
    w_u = train.input_speed(w_o)
    assert w_u == pytest.approx(K / J * w_o.mean(), abs=1e-9)
    assert w_o.mean() == pytest.approx(J * w_u / K, abs=1e-9)


@given(speeds3, st.floats(-3, 3))
def test_eq1_ring_speeds_and_every_differential_law(w_o, z):
    train = build_ood3(K, J, side_gear_inertia=1e-4)
    w = train.gear_speeds(w_o, np.array([z]))
    s = dict(zip(train.names, w, strict=True))
    w_u = s[INPUT]
    for ring, (a, b) in zip(OD_RINGS, OD_SIDES, strict=True):    # eq. (1): w_u / k = (w_a + w_b) / 2
        assert s[ring] == pytest.approx(w_u / K, abs=1e-9)
        assert s[ring] == pytest.approx((s[a] + s[b]) / 2, abs=1e-9)
    for a, b in MESH_PAIRS:                                        # no relative motion in a side mesh
        assert s[a] == pytest.approx(s[b], abs=1e-9)
    for ring, (a, b), out in zip(ID_RINGS, ID_SIDES, OUTPUTS, strict=True):
        assert s[ring] == pytest.approx((s[a] + s[b]) / 2, abs=1e-9)
        assert s[out] == pytest.approx(J * s[ring], abs=1e-9)
    assert np.allclose(train.constraint_matrix @ w, 0.0, atol=1e-9)


def test_equal_loads_give_12_rpm_at_120_rpm():
    train = build_ood3(K, J, side_gear_inertia=5e-7)
    w_o = np.full(3, 12 * RPM)
    assert train.input_speed(w_o) == pytest.approx(120 * RPM)       # eq. (3) both ways
    w = train.gear_speeds(w_o)
    assert np.allclose(w[[train.index[g] for g in OUTPUTS]], 12 * RPM)


@given(speeds3, accels3, torque, st.floats(-3, 3))
def test_without_gear_inertia_the_three_output_torques_equal_k_tau_u_over_3j(w_o, acc, tau_u, z):
    train = build_ood3(K, J)
    state = train.solve(w_o, acc, tau_u, np.array([z]))
    assert np.allclose(state.output_torques, K * tau_u / (3 * J), atol=1e-12)
    for ring in OD_RINGS:                                              # each ring carries k tau_u / 3
        assert state.torque(ring) == pytest.approx(K * tau_u / 3, abs=1e-9)


@given(speeds3, accels3, torque, small_inertia, small_inertia, small_inertia, small_inertia, st.floats(-3, 3))
def test_every_2od_and_2id_obeys_the_open_differential_law_under_any_load(w_o, acc, tau_u, i_s, i_r, i_o, i_u, z):
    train = build_ood3(K, J, side_gear_inertia=i_s, ring_inertia=i_r, output_inertia=i_o, input_inertia=i_u)
    st_ = train.solve(w_o, acc, tau_u, np.array([z]))
    inertia = dict(zip(train.names, train.inertia, strict=True))

    def passed_on(g):   # what a gear hands to the next part: its drive torque minus its own I dw/dt
        return st_.torque(g) - inertia[g] * st_.acceleration(g)

    for ring, (a, b) in zip(OD_RINGS, OD_SIDES, strict=True):        # 2-OD: ring drives the sides
        assert st_.torque(a) == pytest.approx(st_.torque(b), abs=1e-9)
        assert st_.torque(a) + st_.torque(b) == pytest.approx(passed_on(ring), abs=1e-9)
    for ring, (a, b) in zip(ID_RINGS, ID_SIDES, strict=True):        # 2-ID: sides drive the ring
        assert passed_on(a) == pytest.approx(passed_on(b), abs=1e-9)
        assert passed_on(a) + passed_on(b) == pytest.approx(st_.torque(ring), abs=1e-9)
    for od_side, id_side in MESH_PAIRS:                                # a mesh passes the torque on
        assert st_.torque(id_side) == pytest.approx(passed_on(od_side), abs=1e-9)
    for ring, out, tau in zip(ID_RINGS, OUTPUTS, st_.output_torques, strict=True):
        assert st_.torque(out) == pytest.approx(passed_on(ring) / J, abs=1e-9)
        assert tau == pytest.approx(passed_on(out), abs=1e-9)
    # The worm shares the motor torque (less the input's own inertia) among the three 2-OD rings.
    assert sum(st_.torque(r) for r in OD_RINGS) == pytest.approx(K * passed_on(INPUT), abs=1e-9)


@given(speeds3, accels3, torque, small_inertia, small_inertia, small_inertia, small_inertia, st.floats(-3, 3))
def test_power_in_equals_power_out_plus_rate_of_kinetic_energy(w_o, acc, tau_u, i_s, i_r, i_o, i_u, z):
    train = build_ood3(K, J, side_gear_inertia=i_s, ring_inertia=i_r, output_inertia=i_o, input_inertia=i_u)
    s = train.solve(w_o, acc, tau_u, np.array([z]))
    p_in = tau_u * s.speed(INPUT)
    p_out = float(s.output_torques @ w_o)
    de_dt = float(np.sum(train.inertia * s.speeds * s.accelerations))
    assert p_in == pytest.approx(p_out + de_dt, abs=1e-9)


def _paper_eq2(tau_u, pair_inertia, side_acc):
    """Eq. (2) as printed: tau_Oi = k tau_u / (3j) - (I_a dw_a/dt + I_b dw_b/dt) / j, pairs (S7, S8) (S9, S10)
    (S11, S12); side_acc maps a 2-ID side gear to its acceleration."""
    return np.array([K * tau_u / (3 * J) - pair_inertia * (side_acc[a] + side_acc[b]) / J for a, b in ID_SIDES])


@given(st.floats(-200, 200), torque, st.floats(1e-7, 1e-3))
def test_eq4_equal_loads_with_side_gear_inertia(acc, tau_u, i_s):
    train = build_ood3(K, J, side_gear_inertia=i_s)
    s = train.solve(np.full(3, 12 * RPM), np.full(3, acc), tau_u)
    pair = 2 * i_s                                                     # I_1 = S1 + S7 (meshed, one speed)
    side_acc = s.acceleration("side_s1")
    assert np.allclose([s.acceleration(g) for p in OD_SIDES + ID_SIDES for g in p], side_acc)
    assert side_acc == pytest.approx(acc / J)                          # w_n = w_u / k = w_O / j
    expected = K * tau_u / (3 * J) - 2 * pair * side_acc / J           # eq. (4)
    assert np.allclose(s.output_torques, expected, rtol=1e-9, atol=1e-12)
    side = {g: s.acceleration(g) for pair_ in ID_SIDES for g in pair_}
    assert np.allclose(s.output_torques, _paper_eq2(tau_u, pair, side), atol=1e-12)


@given(accels3, torque, st.floats(1e-7, 1e-3))
def test_eq2_with_side_gear_inertia_under_unequal_loads(acc, tau_u, i_s):
    """Eq. (2) is each output's torque balance along its two side-gear paths with every 2-OD ring at k tau_u / 3.
    Built from the parts, the worm re-shares the motor torque among the rings when the outputs accelerate
    unequally, which adds -(2 I_pair / (3 j^2)) (dw_Oi/dt - mean dw_O/dt) to output i. Summed over the outputs,
    and for an output accelerating like the mean, eq. (2) is exact."""
    train = build_ood3(K, J, side_gear_inertia=i_s)
    s = train.solve(np.full(3, 1.0), acc, tau_u)
    pair = 2 * i_s
    side = {g: s.acceleration(g) for p in ID_SIDES for g in p}
    eq2 = _paper_eq2(tau_u, pair, side)
    redistribution = -(2 * pair / (3 * J * J)) * (acc - acc.mean())
    assert np.allclose(s.output_torques, eq2 + redistribution, rtol=1e-9, atol=1e-12)
    assert s.output_torques.sum() == pytest.approx(eq2.sum(), rel=1e-9, abs=1e-12)
    # The path balance behind eq. (2), with the model's own ring torques in place of k tau_u / 3:
    for (a, b), ring_a, ring_b, tau in zip(ID_SIDES, OD_RINGS, np.roll(OD_RINGS, -1), s.output_torques,
                                           strict=True):
        balance = (s.torque(ring_a) / 2 + s.torque(ring_b) / 2 - pair * (side[a] + side[b])) / J
        assert tau == pytest.approx(balance, abs=1e-12)


def test_the_internal_mode_alternates_around_the_ring_and_moves_nothing_else():
    train = build_ood3(K, J, side_gear_inertia=5e-7)
    mode = train.internal_modes()[:, 0]
    m = dict(zip(train.names, mode, strict=True))
    # Around the ring: S2 | 2-OD1 | S1 - S7 | 2-ID1 | S8 - S3 | 2-OD2 | S4 - S9 | 2-ID2 | S10 - S6 | 2-OD3 | S5 ...
    ring_order = ["side_s1", "side_s3", "side_s4", "side_s6", "side_s5", "side_s2"]
    c = m["side_s1"]
    assert abs(c) > 0.1
    assert [round(m[g] / c, 9) for g in ring_order] == [1, -1, 1, -1, 1, -1]
    for od, id_ in MESH_PAIRS:
        assert m[id_] == pytest.approx(m[od])
    for g in (INPUT, *OD_RINGS, *ID_RINGS, *OUTPUTS):
        assert m[g] == pytest.approx(0.0, abs=1e-12)
    # Identical side gears: the mode is inertially decoupled, nothing drives it, so it keeps its value.
    assert np.allclose(train.internal_coupling, 0.0, atol=1e-12)


@given(accels3, torque, st.floats(-3, 3))
def test_the_internal_mode_carries_no_torque(acc, tau_u, z):
    train = build_ood3(K, J, side_gear_inertia=1e-4)
    with_mode = train.solve(np.ones(3), acc, tau_u, np.array([z]))
    without = train.solve(np.ones(3), acc, tau_u, np.array([0.0]))
    assert np.allclose(with_mode.output_torques, without.output_torques, atol=1e-12)
    assert np.allclose(with_mode.torques, without.torques, atol=1e-12)


@given(speeds3, accels3, torque, st.floats(-3, 3))
def test_unequal_side_inertias_couple_the_mode_and_power_still_balances(w_o, acc, tau_u, z):
    base = build_ood3(K, J)
    inertias = {"side_s1": 3e-4, "side_s4": 1e-4, "side_s9": 2e-5}
    train = GearTrain([Gear(g.name, inertias.get(g.name, 1e-5)) for g in base.gears], base.parts, INPUT, OUTPUTS)
    assert np.abs(train.internal_coupling).max() > 1e-3
    s = train.solve(w_o, acc, tau_u, np.array([z]))
    de_dt = float(np.sum(train.inertia * s.speeds * s.accelerations))
    assert tau_u * s.speed(INPUT) == pytest.approx(float(s.output_torques @ w_o) + de_dt, abs=1e-9)


def test_table_prints_every_gear_speed_and_torque():
    train = build_ood3(K, J, side_gear_inertia=5e-7)
    s = train.solve(np.array([1.0, 1.3, 1.47]), np.array([0.5, -1.0, 0.0]), 0.09)
    text = train.table(s)
    for name in train.names:
        assert name in text
    assert "2-OD1" in text and "2-ID3" in text and "motor torque 0.09000" in text
    print(text)
