"""The Three-Output Open Differential (3-OOD) of the MPC-III, assembled from its gear sets as the paper describes.

Input U (the motor shaft) drives the ring gears R1..R3 of three 2-ODs through the worm (ring = U / k). Each 2-OD
splits its ring into side gears S1..S6. Each side gear is meshed, with no relative motion, to a side gear S7..S12
of a neighbouring 2-ID; each 2-ID collects one side gear of each of two adjacent 2-ODs and its ring gear R4..R6
drives an output O1..O3 (output = j * ring). The pairing (MESH_PAIRS, 2-ID side gears) is the paper's, read off
its eq. (2): O1 is fed by S7-S1 and S8-S3, O2 by S9-S4 and S10-S6, O3 by S11-S5 and S12-S2. The 2-ODs and 2-IDs
then close a ring OD1 - ID1 - OD2 - ID2 - OD3 - ID3 - OD1.

That ring has one internal mode: side gears alternating +c, -c around it (S1 +, S3 -, S4 +, S6 -, S5 +, S2 -,
each S7..S12 with its partner) turns no ring gear, so it moves neither the input nor an output. No part does work
on it (each differential sees +c and -c); with the six identical meshed pairs it is also inertially decoupled, so
it keeps its initial value (zero) and the drivetrain keeps it as a state (see gear_train.py).
"""

from __future__ import annotations

from .gear_train import Gear, GearTrain
from .open_differential import GearPair, OpenDifferential

INPUT = "input_shaft"
OUTPUTS = ("output_o1", "output_o2", "output_o3")   # drive track_a, track_b, track_c
OD_RINGS = ("ring_r1", "ring_r2", "ring_r3")
ID_RINGS = ("ring_r4", "ring_r5", "ring_r6")
OD_SIDES = (("side_s1", "side_s2"), ("side_s3", "side_s4"), ("side_s5", "side_s6"))
ID_SIDES = (("side_s7", "side_s8"), ("side_s9", "side_s10"), ("side_s11", "side_s12"))
# (2-OD side gear, 2-ID side gear) meshed with no relative motion.
MESH_PAIRS = (
    ("side_s1", "side_s7"), ("side_s3", "side_s8"),     # -> 2-ID1 -> O1 (from 2-OD1 and 2-OD2)
    ("side_s4", "side_s9"), ("side_s6", "side_s10"),    # -> 2-ID2 -> O2 (from 2-OD2 and 2-OD3)
    ("side_s5", "side_s11"), ("side_s2", "side_s12"),   # -> 2-ID3 -> O3 (from 2-OD3 and 2-OD1)
)

PAPER_K = 20.0   # input / ring gear R1..R3 (worm)
PAPER_J = 2.0    # output O / ring gear R4..R6


def build_ood3(k: float = PAPER_K, j: float = PAPER_J, side_gear_inertia: float = 0.0,
               ring_inertia: float = 0.0, output_inertia: float = 0.0, input_inertia: float = 0.0) -> GearTrain:
    """The 3-OOD as a GearTrain. Inertias in kg m^2: each of S1..S12, each of R1..R6, each output, the input."""
    if k <= 0 or j <= 0:
        raise ValueError("gear ratios k and j must be > 0")
    sides = [s for pair in OD_SIDES + ID_SIDES for s in pair]
    gears = ([Gear(INPUT, input_inertia)] + [Gear(r, ring_inertia) for r in OD_RINGS]
             + [Gear(s, side_gear_inertia) for s in sides] + [Gear(r, ring_inertia) for r in ID_RINGS]
             + [Gear(o, output_inertia) for o in OUTPUTS])
    parts = [GearPair(f"worm_{r[-2:]}", INPUT, r, 1.0 / k) for r in OD_RINGS]
    parts += [OpenDifferential(f"2-OD{i + 1}", r, a, b, "2-OD") for i, (r, (a, b)) in
              enumerate(zip(OD_RINGS, OD_SIDES, strict=True))]
    parts += [GearPair(f"mesh_{a[5:]}_{b[5:]}", a, b, 1.0) for a, b in MESH_PAIRS]
    parts += [OpenDifferential(f"2-ID{i + 1}", r, a, b, "2-ID") for i, (r, (a, b)) in
              enumerate(zip(ID_RINGS, ID_SIDES, strict=True))]
    parts += [GearPair(f"out_{o[-2:]}", r, o, j) for r, o in zip(ID_RINGS, OUTPUTS, strict=True)]
    return GearTrain(gears, parts, INPUT, OUTPUTS)
