"""The MRINSPECT-VI-style cascaded differential (Kim et al.), assembled from the same parts as the 3-OOD.

One 2-OD (A) takes the input through the worm (ring_a = U / k) and splits it between output Z (side_a1) and the
ring of a second 2-OD (B, on the same shaft as side_a2), whose side gears drive outputs X and Y. Every output turns
j times its side gear. Then

    omega_u = (k / j) (omega_Z / 2 + omega_X / 4 + omega_Y / 4),
    tau_Z = (k / j) tau_u / 2,  tau_X = tau_Y = (k / j) tau_u / 4         (gear inertia neglected)

With k = 20 and j = 2 (the 3-OOD's ratios) equal output speeds are again j omega_u / k = 12 rpm at 120 rpm, but Z
carries half the torque and X, Y a quarter each: Z needs twice the traction and slips first. No internal mode.
Outputs (Z, X, Y) drive (track_a, track_b, track_c).
"""

from __future__ import annotations

from .gear_train import Gear, GearTrain
from .open_differential import GearPair, OpenDifferential

INPUT = "input_shaft"
OUTPUTS = ("output_z", "output_x", "output_y")


def build_mrinspect(k: float = 20.0, j: float = 2.0, side_gear_inertia: float = 0.0, ring_inertia: float = 0.0,
                    output_inertia: float = 0.0, input_inertia: float = 0.0) -> GearTrain:
    if k <= 0 or j <= 0:
        raise ValueError("gear ratios k and j must be > 0")
    gears = [Gear(INPUT, input_inertia), Gear("ring_a", ring_inertia), Gear("side_a1", side_gear_inertia),
             Gear("side_a2", side_gear_inertia), Gear("ring_b", ring_inertia), Gear("side_b1", side_gear_inertia),
             Gear("side_b2", side_gear_inertia)] + [Gear(o, output_inertia) for o in OUTPUTS]
    parts = [
        GearPair("worm_a", INPUT, "ring_a", 1.0 / k),
        OpenDifferential("2-OD_A", "ring_a", "side_a1", "side_a2", "2-OD"),
        GearPair("shaft_a2_b", "side_a2", "ring_b", 1.0),
        OpenDifferential("2-OD_B", "ring_b", "side_b1", "side_b2", "2-OD"),
        GearPair("out_z", "side_a1", "output_z", j),
        GearPair("out_x", "side_b1", "output_x", j),
        GearPair("out_y", "side_b2", "output_y", j),
    ]
    return GearTrain(gears, parts, INPUT, OUTPUTS)
