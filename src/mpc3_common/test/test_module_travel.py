"""The ends of a tilted module: the asymmetric compression."""

from __future__ import annotations

import math

import numpy as np

from mpc3_common.module_travel import end_compressions


def test_a_tilted_module_presses_one_end_in_and_the_other_out():
    front, rear = end_compressions([0.005, 0.005], [0.0, -math.asin(0.003 / 0.08)], 0.08)
    np.testing.assert_allclose(front, [0.005, 0.008])
    np.testing.assert_allclose(rear, [0.005, 0.002])
