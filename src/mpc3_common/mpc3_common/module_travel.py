"""How far each end of a track module is pressed in (pure numpy): the asymmetric compression by which the robot
gets over an obstacle, with its front end in and its rear end out (the paper's asymmetrical compression).

A module's slide joint is its spring's compression c (m, toward the body) at the tilt pivot, the middle of its
roller row; its tilt joint turns the row by a (rad) about the track's cross axis, a positive angle swinging the
front end outward. The row's ends, `half_span` m ahead of and behind the pivot, are pressed in by
c - half_span sin(a) (front) and c + half_span sin(a) (rear).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def end_compressions(compression: ArrayLike, tilt: ArrayLike, half_span: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(front, rear) compression in m of modules with slide `compression` (m) and `tilt` (rad)."""
    c, a = np.broadcast_arrays(np.asarray(compression, dtype=float), np.asarray(tilt, dtype=float))
    swing = half_span * np.sin(a)
    return c - swing, c + swing
