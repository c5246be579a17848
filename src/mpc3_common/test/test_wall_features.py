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



def test_a_reducer_tapers_the_bore_and_keeps_it_and_a_second_one_starts_from_there(tmp_path):
    path = tmp_path / "net.yaml"
    path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections: [{type: straight, length: 1.5}]\n"
                    "  features:\n    - {type: reducer, s: 0.4, length: 0.2, to_radius: 0.1299}\n"
                    "    - {type: reducer, s: 1.0, length: 0.1, to_radius: 0.1349}\n")
    net = PipeNetwork.from_config(load_network(path))
    first, second = net.features
    assert (first.from_radius, second.from_radius) == (R, 0.1299)
    s = np.array([0.3, 0.4, 0.5, 0.6, 0.9, 1.05, 1.2])
    expected = [R, R, (R + 0.1299) / 2, 0.1299, 0.1299, (0.1299 + 0.1349) / 2, 0.1349]
    np.testing.assert_allclose(net.bore_radius(s), expected, atol=1e-12)
    np.testing.assert_allclose(net.wall_radius(s, 2.0), expected, atol=1e-12)   # round: the same at every angle


def test_kims_law_after_a_reducer_takes_the_narrower_bore(tmp_path):
    from mpc3_common.kinematics import kim_track_speeds, theoretical_track_speeds

    path = tmp_path / "net.yaml"
    path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections:\n"
                    "    - {type: straight, length: 0.5}\n    - {type: bend, angle_deg: 90, radius: 0.4188}\n"
                    "  features: [{type: reducer, s: 0.1, length: 0.2, to_radius: 0.12}]\n")
    net = PipeNetwork.from_config(load_network(path))
    np.testing.assert_allclose(theoretical_track_speeds(net, 0.8, 0.0, 0.05), kim_track_speeds(0.05, 0.4188, 0.12, 0.0))


def test_reducers_out_of_order_and_a_bore_the_modules_cannot_follow_are_refused(tmp_path):
    from mpc3_common.config import config_dir, load_robot
    from mpc3_common.config.fit import check_robot_fits

    path = tmp_path / "net.yaml"
    path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections: [{type: straight, length: 1.5}]\n"
                    "  features:\n    - {type: reducer, s: 0.4, length: 0.4, to_radius: 0.1299}\n"
                    "    - {type: reducer, s: 0.7, length: 0.1, to_radius: 0.1349}\n")
    with pytest.raises(ConfigError) as info:
        load_network(path)
    assert "network.features[1].s" in str(info.value) and "one after another" in str(info.value)
    robot = load_robot(config_dir() / "robot.yaml")
    stop, reach = robot.module.spring.max_compression, robot.module.extended_contact_radius
    for to_radius in (reach - stop - 0.001, reach + 0.002):        # past the stop; out of reach
        path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections: [{type: straight, length: 1.5}]\n"
                        f"  features: [{{type: reducer, s: 0.4, length: 0.2, to_radius: {to_radius}}}]\n")
        net = PipeNetwork.from_config(load_network(path))
        with pytest.raises(ConfigError) as info:
            check_robot_fits(robot, net, str(path), "robot.yaml")
        text = str(info.value)
        assert "network.features[0].to_radius" in text and "cannot follow the reducer" in text, text
    path.write_text("network:\n  name: t\n  inner_radius: 0.1379\n  sections: [{type: straight, length: 1.5}]\n"
                    "  features: [{type: reducer, s: 0.4, length: 0.2, to_radius: 0.1299}]\n")
    check_robot_fits(robot, PipeNetwork.from_config(load_network(path)), str(path), "robot.yaml")
