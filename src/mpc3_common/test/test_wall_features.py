"""Wall features against their formulas: the radius of the wall at (s, theta) near a weld bead, a deposit and an
oval stretch, and the network file's checks of them."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from mpc3_common.config import ConfigError, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_common.wall_features import Deposit, Ovality, WeldBead, feature_label, min_wall_radius, wall_radius

R = 0.1379


def test_a_weld_bead_is_its_height_at_the_crest_half_of_it_halfway_down_and_nothing_past_its_feet():
    bead = WeldBead(s=0.4, height=0.003, width=0.012)
    s = np.array([0.4, 0.4 + 0.003, 0.4 - 0.003, 0.4 + 0.006, 0.38, 0.5])
    np.testing.assert_allclose(wall_radius([bead], s, 1.0, R), R - 0.003 * np.array([1, 0.5, 0.5, 0, 0, 0]),
                               atol=1e-15)
    # all round the wall
    np.testing.assert_allclose(wall_radius([bead], 0.4, np.linspace(0, 2 * math.pi, 7), R), R - 0.003)


def test_a_deposit_is_local_in_arc_length_and_angle_and_wraps_round():
    dep = Deposit(s=0.6, theta=math.radians(350.0), angular_width=math.radians(40.0), height=0.005, length=0.05)
    assert wall_radius([dep], 0.6, math.radians(350.0), R) == pytest.approx(R - 0.005)
    # 10 deg away (half of its half width): half its height, on both sides of 0 deg
    for theta in (340.0, 360.0, 0.0):
        assert wall_radius([dep], 0.6, math.radians(theta), R) == pytest.approx(R - 0.0025)
    assert wall_radius([dep], 0.6, math.radians(180.0), R) == pytest.approx(R)
    assert wall_radius([dep], 0.6 + 0.0125, math.radians(350.0), R) == pytest.approx(R - 0.0025)
    assert wall_radius([dep], 0.6 + 0.03, math.radians(350.0), R) == pytest.approx(R)


def test_an_oval_stretch_has_the_diameter_ratio_on_its_axes_and_keeps_the_mean_radius():
    ov = Ovality(s=0.2, length=0.4, ratio=1.1, axis=math.radians(30.0), transition=0.05)
    theta = np.linspace(0.0, 2.0 * math.pi, 3600, endpoint=False)
    r = wall_radius([ov], 0.4, theta, R)
    assert r.max() / r.min() == pytest.approx(1.1, rel=1e-6)
    assert theta[np.argmax(r)] == pytest.approx(math.radians(30.0), abs=1e-3)
    assert r.mean() == pytest.approx(R, rel=1e-9)
    assert min_wall_radius(ov, R) == pytest.approx(r.min(), rel=1e-6)
    # it blends in over the transition: round before it, half way at its middle, full past it
    at_axis = [float(wall_radius([ov], s, math.radians(30.0), R)) for s in (0.19, 0.225, 0.26, 0.575, 0.61)]
    full = R * (1 + ov.deviation)
    np.testing.assert_allclose(at_axis, [R, (R + full) / 2, full, (R + full) / 2, R], rtol=1e-9)


def test_features_add_up_and_the_network_knows_them(tmp_path):
    path = tmp_path / "net.yaml"
    path.write_text(textwrap.dedent("""\
        network:
          name: t
          inner_radius: 0.1379
          sections: [{type: straight, length: 1.0}]
          features:
            - {type: weld_bead, s: 0.4, height: 0.003, width: 0.012, name: joint 1}
            - {type: deposit, s: 0.4, theta_deg: 90, angular_width_deg: 40, height: 0.002, length: 0.05}
            - {type: ovality, s: 0.7, length: 0.2, ratio: 1.05}
        """))
    net = PipeNetwork.from_config(load_network(path))
    assert [f.kind for f in net.features] == ["weld_bead", "deposit", "ovality"]
    assert net.wall_radius(0.4, math.pi / 2) == pytest.approx(R - 0.005)
    assert net.wall_radius(0.4, 0.0) == pytest.approx(R - 0.003)
    assert [feature_label(f) for f in net.features] == ["weld_bead 'joint 1' at s = 0.400 m", "deposit at s = 0.400 m",
                                                        "ovality at s = 0.700 m"]
    assert net.features_near(0.25, 0.2) == net.features[:2] and net.features_near(0.95, 0.1) == net.features[2:]
    assert net.features_near(0.1, 0.1) == []


@pytest.mark.parametrize(("feature", "key", "words"), [
    ("{type: weld_bead, s: 0.4, height: 0.007, width: 0.01}", "network.features[0].height", "less than or equal"),
    ("{type: weld_bead, s: 0.995, height: 0.003, width: 0.02}", "network.features[0].s", "outside the network"),
    ("{type: deposit, s: 0.5, theta_deg: 0, angular_width_deg: 30, height: 0.08, length: 0.05}",
     "network.features[0].height", "half the bore"),
    ("{type: ovality, s: 0.1, length: 0.05, ratio: 1.1, transition: 0.05}", "network.features[0].transition",
     "do not fit"),
    ("{type: ovality, s: 0.1, length: 0.5, ratio: 1.5}", "network.features[0].ratio", "less than or equal"),
    ("{type: dent, s: 0.1}", "network.features[0]", "tag"),
])
def test_a_bad_feature_names_its_key(tmp_path, feature, key, words):
    path = tmp_path / "net.yaml"
    path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections: [{type: straight, length: 1.0}]\n"
                    f"  features:\n    - {feature}\n")
    with pytest.raises(ConfigError) as info:
        load_network(path)
    text = str(info.value)
    assert key in text and words in text, text

