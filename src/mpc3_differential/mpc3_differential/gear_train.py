"""A lossless gear train assembled from its parts (open differentials, gear pairs), solved as rigid-body mechanics.

Every part contributes one linear velocity constraint row; together they form A (parts x gears), A omega = 0.
The train has one input gear (the motor shaft) and a few output gears (the tracks). The drivetrain is a torque
source for the simulator: it is given the measured output speeds and accelerations and the motor torque, and it
returns the torques the outputs apply to the tracks. With gear inertias I (diagonal), the dynamics are

    I domega/dt = b_u tau_u - B_O tau_O + A^T lambda,     A omega = 0,

where lambda are the internal (mesh) torques of the parts. Every admissible velocity is omega = N q for a basis N
of null(A); it splits into the part fixed by the output speeds and the internal modes Z that move no output:

    omega = V_O omega_O + V_z z,   V_O = N pinv(N_O),  V_z = N null(N_O)   (N_O: the output rows of N).

The input speed follows from the outputs, omega_u = g . omega_O with g = V_O[u] (an internal mode never moves the
input: checked). Projecting the dynamics on V_O and V_z (lambda drops out, A V = 0) gives, with
M_xy = V_x^T I V_y,

    tau_O = g tau_u - M_OO domega_O/dt - M_Oz d2z/dt2        (virtual work: tau_u moves the outputs through g)
    0     = M_zO domega_O/dt + M_zz d2z/dt2                  (nothing drives an internal mode)

Assumption for the internal modes: they carry no torque (no part exerts work on them), so they only move through
inertial coupling (d2z/dt2 = -M_zz^-1 M_zO domega_O/dt); a mode without inertia (M_zz = 0) keeps its value.
Then tau_O = g tau_u - M_eff domega_O/dt with the Schur complement M_eff = M_OO - M_Oz M_zz^-1 M_zO.
Power balance follows exactly: tau_u omega_u - tau_O . omega_O = omega^T I domega/dt = dE_kin/dt (A omega = 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .open_differential import GearPair, OpenDifferential, Part

_RANK_TOL = 1e-9
_MASSLESS = 1e-15  # kg m^2: an internal mode lighter than this has no equation of motion


@dataclass(frozen=True)
class Gear:
    name: str
    inertia: float = 0.0  # kg m^2 about its own axis


@dataclass(frozen=True)
class GearTrainState:
    """Every gear's speed, acceleration and torque for one instant, plus the input/output summary."""

    names: tuple[str, ...]
    speeds: np.ndarray          # rad/s, per gear
    accelerations: np.ndarray   # rad/s^2, per gear
    torques: np.ndarray         # N m: the torque each gear is driven with by the part (or motor) that drives it
    input_torque: float         # N m, motor torque on the input gear
    output_torques: np.ndarray  # N m, torques the outputs apply to the tracks
    internal: np.ndarray        # internal mode coordinates z

    def speed(self, gear: str) -> float:
        return float(self.speeds[self.names.index(gear)])

    def acceleration(self, gear: str) -> float:
        return float(self.accelerations[self.names.index(gear)])

    def torque(self, gear: str) -> float:
        return float(self.torques[self.names.index(gear)])


def _null_space(matrix: np.ndarray) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of `matrix`."""
    if matrix.shape[0] == 0:
        return np.eye(matrix.shape[1])
    _, sv, vt = np.linalg.svd(matrix)
    rank = int(np.sum(sv > _RANK_TOL * max(1.0, sv.max(initial=0.0))))
    return vt[rank:].T.copy()


class GearTrain:
    """Constraint matrix, reduced dynamics and reporting of a gear train built from parts."""

    def __init__(self, gears: Sequence[Gear], parts: Sequence[Part], input_gear: str,
                 output_gears: Sequence[str]):
        self.gears = tuple(gears)
        self.parts = tuple(parts)
        self.names = tuple(g.name for g in self.gears)
        if len(set(self.names)) != len(self.names):
            raise ValueError("gear names must be unique")
        self.index = {name: i for i, name in enumerate(self.names)}
        self.input_gear = input_gear
        self.output_gears = tuple(output_gears)
        n = len(self.names)
        self.inertia = np.array([g.inertia for g in self.gears], dtype=float)
        if np.any(self.inertia < 0) or not np.all(np.isfinite(self.inertia)):
            raise ValueError("gear inertias must be finite and >= 0")

        self.constraint_matrix = np.zeros((len(self.parts), n))
        for row, part in enumerate(self.parts):
            for gear, coeff in part.constraint().items():
                self.constraint_matrix[row, self.index[gear]] = coeff
        a = self.constraint_matrix
        if np.linalg.matrix_rank(a) != len(self.parts):
            raise ValueError("the parts' constraints are not independent (a part is redundant)")

        self.input_index = self.index[input_gear]
        self.output_index = np.array([self.index[o] for o in self.output_gears])
        basis = _null_space(a)                      # n x d
        basis_out = basis[self.output_index]        # outputs x d
        if np.linalg.matrix_rank(basis_out) != len(self.output_gears):
            raise ValueError("the output speeds are not independent degrees of freedom")
        self.v_out = basis @ np.linalg.pinv(basis_out)          # n x outputs
        self.v_int = basis @ _null_space(basis_out)             # n x internal modes
        if self.v_int.size and np.max(np.abs(self.v_int[self.input_index])) > 1e-9:
            raise ValueError("an internal mode moves the input: the input is not fixed by the outputs")
        self.input_gain = self.v_out[self.input_index].copy()   # g: omega_u = g . omega_O

        inertia = self.inertia
        m_oo = self.v_out.T @ (inertia[:, None] * self.v_out)
        m_oz = self.v_out.T @ (inertia[:, None] * self.v_int)
        m_zz = self.v_int.T @ (inertia[:, None] * self.v_int)
        self.internal_coupling = np.zeros((self.v_int.shape[1], len(self.output_gears)))
        for mode in range(self.v_int.shape[1]):
            # A mode without inertia has no equation of motion: it keeps its value (assumption, see module doc).
            if m_zz[mode, mode] <= _MASSLESS:
                m_zz[mode, :] = 0.0
                m_zz[:, mode] = 0.0
                m_oz[:, mode] = 0.0
                m_zz[mode, mode] = 1.0
        if self.v_int.shape[1]:
            self.internal_coupling = -np.linalg.solve(m_zz, m_oz.T)
        self.effective_inertia = m_oo + m_oz @ self.internal_coupling  # M_eff (Schur complement)
        self._at_pinv = np.linalg.pinv(a.T)

        self._driver: list[tuple[int, float]] = [(-1, 0.0)] * n   # (part row, coefficient); -1: the motor
        driven_by: dict[str, str] = {}
        for row, part in enumerate(self.parts):
            coeffs = part.constraint()
            for gear in part.driven_gears():
                if gear in driven_by:
                    raise ValueError(f"gear {gear} is driven by both {driven_by[gear]} and {part.name}")
                driven_by[gear] = part.name
                self._driver[self.index[gear]] = (row, coeffs[gear])
        undriven = [g for g in self.names if g not in driven_by and g != input_gear]
        if undriven:
            raise ValueError(f"gears driven by no part: {undriven}")

    # --- kinematics -------------------------------------------------------------------------------------------
    @property
    def n_internal(self) -> int:
        return self.v_int.shape[1]

    def input_speed(self, output_speeds: np.ndarray) -> float:
        """omega_u = g . omega_O: the input shaft speed the outputs' speeds imply."""
        return float(self.input_gain @ output_speeds)

    def gear_speeds(self, output_speeds: np.ndarray, internal: np.ndarray | None = None) -> np.ndarray:
        w = self.v_out @ np.asarray(output_speeds, dtype=float)
        if internal is not None and self.n_internal:
            w = w + self.v_int @ np.asarray(internal, dtype=float)
        return w

    def internal_modes(self) -> np.ndarray:
        """Gear-speed vectors (columns) of the internal modes: they move neither the input nor any output."""
        return self.v_int.copy()

    # --- dynamics ---------------------------------------------------------------------------------------------
    def output_torques(self, input_torque: float, output_accelerations: np.ndarray) -> np.ndarray:
        """tau_O = g tau_u - M_eff domega_O/dt (N m, the torques the outputs apply to the tracks)."""
        return self.input_gain * input_torque - self.effective_inertia @ output_accelerations

    def internal_accelerations(self, output_accelerations: np.ndarray) -> np.ndarray:
        return self.internal_coupling @ output_accelerations

    def kinetic_energy(self, speeds: np.ndarray) -> float:
        return 0.5 * float(self.inertia @ (speeds * speeds))

    def solve(self, output_speeds: np.ndarray, output_accelerations: np.ndarray, input_torque: float,
              internal: np.ndarray | None = None) -> GearTrainState:
        """Every gear's speed, acceleration and driving torque for the given outputs and motor torque."""
        w_o = np.asarray(output_speeds, dtype=float)
        dw_o = np.asarray(output_accelerations, dtype=float)
        z = np.zeros(self.n_internal) if internal is None else np.asarray(internal, dtype=float)
        speeds = self.gear_speeds(w_o, z)
        z_acc = self.internal_accelerations(dw_o)
        acc = self.v_out @ dw_o + (self.v_int @ z_acc if self.n_internal else 0.0)
        tau_o = self.output_torques(input_torque, dw_o)
        external = np.zeros(len(self.names))
        external[self.input_index] += input_torque
        external[self.output_index] -= tau_o
        multipliers = self._at_pinv @ (self.inertia * acc - external)
        torques = np.empty(len(self.names))
        for i, (row, coeff) in enumerate(self._driver):
            torques[i] = input_torque if row < 0 else coeff * multipliers[row]
        return GearTrainState(self.names, speeds, acc, torques, float(input_torque), tau_o, z.copy())

    # --- reporting --------------------------------------------------------------------------------------------
    def table(self, state: GearTrainState) -> str:
        """Text table of every gear: speed, acceleration, driving torque, and the part that drives it."""
        lines = [f"{'gear':<10} {'driven by':<16} {'speed rad/s':>12} {'accel rad/s2':>13} {'torque N m':>11}"]
        for i, name in enumerate(self.names):
            row, _ = self._driver[i]
            driver = "motor" if row < 0 else self.parts[row].name
            lines.append(f"{name:<10} {driver:<16} {state.speeds[i]:>12.5f} {state.accelerations[i]:>13.5f} "
                         f"{state.torques[i]:>11.5f}")
        outs = ", ".join(f"{o} {t:.5f}" for o, t in zip(self.output_gears, state.output_torques, strict=True))
        lines.append(f"motor torque {state.input_torque:.5f} N m; torques on the tracks: {outs} N m")
        if self.n_internal:
            lines.append(f"internal mode(s) z = {np.array2string(state.internal, precision=5)} rad/s")
        return "\n".join(lines)

    def describe(self) -> str:
        """The parts and their laws, as text."""
        lines = []
        for part in self.parts:
            if isinstance(part, OpenDifferential):
                lines.append(f"{part.name} ({part.role}): {part.ring} = ({part.side_a} + {part.side_b}) / 2")
            elif isinstance(part, GearPair):
                lines.append(f"{part.name}: {part.driven} = {part.ratio:g} * {part.driver}")
        gain = " + ".join(f"{g:.5g} {o}" for g, o in zip(self.input_gain, self.output_gears, strict=True))
        lines.append(f"input {self.input_gear} = {gain}; internal modes: {self.n_internal}")
        return "\n".join(lines)
