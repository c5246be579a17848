"""The paper's numbers as data (Kumar et al., MPC-III; restated in /work/shared/reference/paper.md), in SI units.

Speeds in the paper are mm/s; they are written here as printed and converted with MM (m per mm), so every value
can be checked against the paper by eye. Values marked "derived" follow from the printed ones (see paper.md).
"""

from __future__ import annotations

from dataclasses import dataclass

MM = 1e-3  # m per mm

PIPE_LENGTH = 3023.49 * MM  # D_pipe, m: 550 + 657.83 + 350 + 1315.66 + 150 mm
ROBOT_LENGTH = 200.0 * MM  # L_R, m
ROBOT_PATH = 2823.49 * MM  # D_R = D_pipe - L_R, m
MEAN_SPEED = 50.24 * MM  # m/s, derived: the mean of the paper's theoretical bend speeds (Kim's v)
TRACK_SPEED = 50.27 * MM  # m/s, derived: 12 rpm at the outputs on an 80 mm sprocket
REPORTED_TRAVERSAL_TIME = 60.0  # s, "the whole network in about 60 s"
PRELOAD_COMPRESSION = 1.25 * MM  # m, every module in the vertical pipe
BEND_EXTRA_COMPRESSION = 1.5 * MM  # m, extra compression of the inner and outer modules in the bends
STRAIGHT_APE_BOUND = 2.2  # %, "APE below 2.2%" for all straight cases

# The reproduction target of this project: APE of the mean speeds (mean over the three tracks) at most this (%).
TARGET_APE = {"straights": 1.0, "bends": 1.5}

ORIENTATIONS_DEG = (0.0, 30.0, 60.0)
GROUPS = ("straights", "bends")


def expected_traversal_time(path_length: float = ROBOT_PATH, speed: float = TRACK_SPEED) -> float:
    """D_R / v (s): 2823.49 mm / 50.27 mm/s = 56.17 s for the paper."""
    return path_length / speed


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's results (one orientation, one section group); speeds (3,) for tracks A, B, C, m/s."""

    orientation_deg: float
    group: str
    theory: tuple[float, float, float]
    simulated: tuple[float, float, float]
    ape: float | None  # %, as printed (one number per row); None where the paper only gives a bound
    ape_bound: float | None  # %, "below X%"
    ranges: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None  # (min, max) per track


def _mm3(a: float, b: float, c: float) -> tuple[float, float, float]:
    return (a * MM, b * MM, c * MM)


def _ranges(*pairs: tuple[float, float]) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    a, b, c = ((lo * MM, hi * MM) for lo, hi in pairs)
    return (a, b, c)


_STRAIGHT_THEORY = _mm3(50.24, 50.24, 50.24)  # in a straight every track runs at v

PAPER_ROWS: tuple[PaperRow, ...] = (
    PaperRow(0.0, "straights", _STRAIGHT_THEORY, _mm3(50.03, 50.03, 50.03), None, STRAIGHT_APE_BOUND, None),
    PaperRow(30.0, "straights", _STRAIGHT_THEORY, _mm3(50.22, 50.22, 50.22), None, STRAIGHT_APE_BOUND, None),
    PaperRow(60.0, "straights", _STRAIGHT_THEORY, _mm3(51.36, 51.36, 51.36), None, STRAIGHT_APE_BOUND, None),
    # theory at mu = 0 as printed; at 30 and 60 derived with Kim's law (r / R = 0.3294, v = 50.24 mm/s)
    PaperRow(0.0, "bends", _mm3(33.69, 58.51, 58.51), _mm3(33.62, 58.7, 57.8), 1.2, None,
             _ranges((30.0, 37.25), (52.0, 60.0), (52.0, 60.0))),
    PaperRow(30.0, "bends", _mm3(35.91, 64.57, 50.24), _mm3(37.3, 63.8, 50.3), 3.8, None,
             _ranges((32.5, 40.0), (60.0, 75.0), (49.0, 52.0))),
    PaperRow(60.0, "bends", _mm3(41.96, 66.78, 41.96), _mm3(40.2, 68.5, 41.3), 2.5, None,
             _ranges((32.5, 48.0), (62.0, 75.0), (32.5, 48.0))),
)

# The paper's timeline at the inserted orientation: (section, from s, to s), sim time of MSC Adams.
TIMELINE = (("vertical", 0.0, 9.0), ("elbow", 9.0, 24.0), ("first horizontal", 24.0, 31.0),
            ("U-bend", 31.0, 59.0), ("last horizontal", 59.0, 60.0))


def paper_row(orientation_deg: float, group: str) -> PaperRow | None:
    """The paper's row for this orientation (deg) and group ("straights" / "bends"); None if the paper has none."""
    for row in PAPER_ROWS:
        if abs(row.orientation_deg - orientation_deg) < 1e-6 and row.group == group:
            return row
    return None
