"""The open-differential law for one gear set (ring gear + two side gears), used either way round.

Forwards (a 2-OD) the ring gear drives and the two side gears are the outputs; backwards (a 2-ID) the two side
gears drive and the ring gear is the output. The law is the same both ways (massless spider and bevel gears):

    omega_ring = (omega_a + omega_b) / 2                      (kinematics)
    tau_a = tau_b,   tau_a + tau_b = tau_ring                 (statics, follows from the kinematics by virtual work)

As a constraint of a gear train the law is the row  2 omega_ring - omega_a - omega_b = 0; its multiplier lambda
acts on the gears as the torques (2 lambda, -lambda, -lambda): equal on both side gears, summing to the ring's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Role = Literal["2-OD", "2-ID"]


def open_differential_ring_speed(omega_a: float, omega_b: float) -> float:
    """Ring gear speed of an open differential: the mean of its side gear speeds (rad/s)."""
    return 0.5 * (omega_a + omega_b)


def open_differential_side_torques(tau_ring: float) -> tuple[float, float]:
    """Side gear torques of an open differential: equal, and summing to the ring gear torque (N m)."""
    half = 0.5 * tau_ring
    return half, half


@dataclass(frozen=True)
class OpenDifferential:
    """One open-differential gear set: a ring gear and two side gears, named after the gears of a gear train.

    `role` says which way the power flows: "2-OD" (ring drives the sides) or "2-ID" (sides drive the ring). It
    does not change the law, only which gears this part drives (for reporting the torque each gear is driven by).
    """

    name: str
    ring: str
    side_a: str
    side_b: str
    role: Role = "2-OD"

    @property
    def gears(self) -> tuple[str, str, str]:
        return (self.ring, self.side_a, self.side_b)

    def constraint(self) -> dict[str, float]:
        """The kinematic law as one linear row over gear speeds: 2 w_ring - w_a - w_b = 0."""
        return {self.ring: 2.0, self.side_a: -1.0, self.side_b: -1.0}

    def driven_gears(self) -> tuple[str, ...]:
        """The gears this part drives: the side gears of a 2-OD, the ring gear of a 2-ID."""
        return (self.side_a, self.side_b) if self.role == "2-OD" else (self.ring,)

    def ring_speed(self, omega_a: float, omega_b: float) -> float:
        return open_differential_ring_speed(omega_a, omega_b)

    def side_torques(self, tau_ring: float) -> tuple[float, float]:
        return open_differential_side_torques(tau_ring)


@dataclass(frozen=True)
class GearPair:
    """Two gears meshed (or one shaft): omega_driven = ratio * omega_driver, no slip, lossless.

    Constraint row: w_driven - ratio * w_driver = 0; its multiplier lambda is the torque on the driven gear, and
    -ratio * lambda the reaction on the driver (power lambda w_driven - ratio lambda w_driver = 0).
    """

    name: str
    driver: str
    driven: str
    ratio: float

    @property
    def gears(self) -> tuple[str, str]:
        return (self.driver, self.driven)

    def constraint(self) -> dict[str, float]:
        return {self.driven: 1.0, self.driver: -self.ratio}

    def driven_gears(self) -> tuple[str, ...]:
        return (self.driven,)


Part = OpenDifferential | GearPair
