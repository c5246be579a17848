"""What each wall feature (weld bead, deposit, ovality) did to the robot: the crossing's window, the modules' front
and rear compression and tilt, the normal forces, the track speeds' dip, the slip and friction work, the motor's
peak torque (pure numpy).

The robot feels a feature while one of its rollers is on it: while the body centre is within `reach` (the row's
half span plus a roller radius) of the feature's extent. What the modules did there is measured against the lead-in
just before that window, with the whole robot still on the round wall.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpc3_common.wall_features import WallFeature, feature_label

from .. import metrics as mt

LEAD_IN = 0.1  # m of body travel before the window: the baseline


@dataclass(frozen=True)
class FeatureCrossing:
    """One feature's effect; per-track arrays (3,), A, B, C; NaN where the run has no sample."""

    label: str
    kind: str
    s_from: float  # m, body-centre arc length where the window opens (a roller reaches the feature)
    s_to: float  # m, where it closes (the last roller leaves it)
    reached: bool  # the body centre got into the window
    passed: bool  # and out of its far end
    front_rise: np.ndarray  # m, the front end's largest compression in the window above the lead-in's
    rear_rise: np.ndarray  # m, the same for the rear end
    tilt_peak: np.ndarray  # rad, the largest |tilt| in the window
    normal_force_peak: np.ndarray  # N
    speed_dip: np.ndarray  # m/s, the lead-in's mean track speed less the smoothed speed's least in the window
    slip_distance: np.ndarray  # m, in the window
    friction_work: np.ndarray  # J, in the window
    motor_torque_peak: float  # N m, the largest |motor torque| in the window (NaN without the motor state)

    @property
    def verdict(self) -> str:
        return "passed" if self.passed else ("stopped" if self.reached else "not reached")


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


def _over(reduce: Any, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """reduce (np.nanmax, np.nanmin, np.nanmedian) of the samples in `mask` along time; NaN without a finite one."""
    return reduce(x[mask], axis=0) if np.any(mask) and np.any(np.isfinite(x[mask])) else _nan3()


def feature_crossings(features: Sequence[WallFeature], t: np.ndarray, s: np.ndarray, front: np.ndarray,
                      rear: np.ndarray, tilt: np.ndarray, normal_force: np.ndarray, smoothed_speed: np.ndarray,
                      rates: Mapping[str, np.ndarray], motor_torque: np.ndarray | None, reach: float,
                      ) -> list[FeatureCrossing]:
    """One FeatureCrossing per feature. t, s: (N,); front, rear (m), tilt (rad), normal_force (N), smoothed_speed
    (m/s): (N, 3); rates: the SectionAccumulator integrands (metrics.contact_rates), (N, 3) each."""
    out = []
    for feature in features:
        lo, hi = feature.span[0] - reach, feature.span[1] + reach
        window = (s >= lo) & (s <= hi)
        lead = (s >= lo - LEAD_IN) & (s < lo)
        totals = mt.integrate_by_section(t, window.astype(int), rates).totals([1]) if len(t) else {}
        torque = math.nan if motor_torque is None else float(np.max(_over(np.nanmax, np.abs(motor_torque), window)))
        out.append(FeatureCrossing(
            label=feature_label(feature), kind=feature.kind, s_from=lo, s_to=hi,
            reached=bool(np.any(s >= lo)), passed=bool(np.any(s > hi)),
            front_rise=_over(np.nanmax, front, window) - _over(np.nanmedian, front, lead),
            rear_rise=_over(np.nanmax, rear, window) - _over(np.nanmedian, rear, lead),
            tilt_peak=_over(np.nanmax, np.abs(tilt), window),
            normal_force_peak=_over(np.nanmax, normal_force, window),
            speed_dip=_over(np.nanmedian, smoothed_speed, lead) - _over(np.nanmin, smoothed_speed, window),
            slip_distance=np.asarray(totals.get(mt.SLIP_DISTANCE, _nan3()), dtype=float),
            friction_work=np.asarray(totals.get(mt.FRICTION_WORK, _nan3()), dtype=float),
            motor_torque_peak=torque))
    return out
