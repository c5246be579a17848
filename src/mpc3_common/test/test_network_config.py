"""NetworkConfig and load_network: the shipped networks load, every invalid file names file, key and reason."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest

from mpc3_common.config import ConfigError, NetworkConfig, config_dir, load_network
from mpc3_common.geometry import PipeNetwork

NETWORKS = ("paper", "straight", "elbow_horizontal", "spatial", "paper_low_friction", "paper_weld_beads",
            "paper_deposit", "reducer_level")


def write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "net.yaml"
    path.write_text(textwrap.dedent(body))
    return path


def net_yaml(sections: str, extra: str = "", start: str = "") -> str:
    return "network:\n  name: t\n  inner_radius: 0.1379\n" + start + "  sections:\n" + sections + extra


def load_error(tmp_path: Path, body: str) -> ConfigError:
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as info:
        load_network(path)
    assert info.value.file == str(path)
    return info.value


def messages(err: ConfigError) -> list[str]:
    return str(err).splitlines()


@pytest.mark.parametrize("name", NETWORKS)
def test_shipped_networks_load(name):
    cfg = load_network(config_dir() / "networks" / f"{name}.yaml")
    net = PipeNetwork.from_config(cfg)
    assert net.length > 0
    assert net.self_intersections() == []


def test_paper_network_content():
    cfg = load_network(config_dir() / "networks" / "paper.yaml")
    assert cfg.inner_radius == 0.1379
    assert [s.type for s in cfg.sections] == ["straight", "bend", "straight", "bend", "straight"]
    assert [s.angle_deg for s in cfg.sections if s.type == "bend"] == [90.0, 180.0]
    assert {s.plane_deg for s in cfg.sections if s.type == "bend"} == {0.0}
    low = load_network(config_dir() / "networks" / "paper_low_friction.yaml")
    assert low.sections == cfg.sections
    assert [(p.section, p.from_deg, p.to_deg, p.friction) for p in low.friction_patches] == [
        (1, -40.0, 40.0, 0.1), (3, -40.0, 40.0, 0.1)]


def test_start_is_normalised_and_orthogonalised(tmp_path):
    start = "  start:\n    position: [1, 2, 3]\n    direction: [0, 0, 2]\n    normal: [1, 0, 1]\n"
    cfg = load_network(write(tmp_path, net_yaml("    - {type: straight, length: 1}\n", start=start)))
    assert cfg.start.direction == (0.0, 0.0, 1.0)
    assert cfg.start.normal == (1.0, 0.0, 0.0)
    assert cfg.start.position == (1.0, 2.0, 3.0)


def test_defaults():
    cfg = NetworkConfig.model_validate({"name": "d", "inner_radius": 0.1, "sections": [
        {"type": "bend", "angle_deg": 10, "radius": 0.5}]})
    assert cfg.sections[0].plane_deg == 0.0
    assert cfg.start.direction == (0.0, 0.0, 1.0)
    assert cfg.friction_patches == []


@pytest.mark.parametrize(
    ("sections", "key", "reason"),
    [
        ("    - {type: straight, length: -0.5}\n", "network.sections[0].length", "greater than 0"),
        ("    - {type: straight, length: 0}\n", "network.sections[0].length", "greater than 0"),
        ("    - {type: straight, length: abc}\n", "network.sections[0].length", "wrong type"),
        ("    - {type: straight}\n", "network.sections[0].length", "missing key"),
        ("    - {type: straight, length: 1, colour: red}\n", "network.sections[0].colour", "unknown key"),
        ("    - {type: bend, angle_deg: 400, radius: 0.5}\n", "network.sections[0].angle_deg", "360"),
        ("    - {type: bend, angle_deg: 0, radius: 0.5}\n", "network.sections[0].angle_deg", "greater than 0"),
        ("    - {type: bend, angle_deg: 90, radius: -1}\n", "network.sections[0].radius", "greater than 0"),
        ("    - {type: twist, length: 1}\n", "network.sections[0]", "twist"),
        ("    - {length: 1}\n", "network.sections[0]", "type"),
    ],
)
def test_section_errors(tmp_path, sections, key, reason):
    err = load_error(tmp_path, net_yaml(sections))
    lines = messages(err)
    assert any(line.startswith(f"{tmp_path / 'net.yaml'}: {key}: ") and reason in line for line in lines), lines


def test_no_sections(tmp_path):
    err = load_error(tmp_path, "network:\n  name: t\n  inner_radius: 0.1379\n  sections: []\n")
    assert err.key == "network.sections"
    assert "at least 1" in err.reason


def test_missing_sections_and_unknown_top_key(tmp_path):
    err = load_error(tmp_path, "network:\n  name: t\n  inner_radius: 0.1379\n  colour: red\n")
    text = str(err)
    assert "network.sections: missing key" in text
    assert "network.colour: unknown key" in text


def test_bend_radius_must_exceed_the_pipe_radius(tmp_path):
    err = load_error(tmp_path, net_yaml(
        "    - {type: straight, length: 1}\n    - {type: bend, angle_deg: 90, radius: 0.1, plane_deg: 0}\n"))
    assert str(err) == (f"{tmp_path / 'net.yaml'}: network.sections[1].radius: bend radius 0.1 m must exceed "
                        "the pipe's inner radius 0.1379 m (the wall would fold)")


def test_self_intersecting_network_refused(tmp_path):
    err = load_error(tmp_path, net_yaml(
        "    - {type: straight, length: 1.0}\n"
        "    - {type: bend, angle_deg: 180, radius: 0.15}\n"
        "    - {type: straight, length: 0.5}\n"
        "    - {type: bend, angle_deg: 180, radius: 0.15}\n"
        "    - {type: straight, length: 0.3}\n"))
    assert err.key == "network.sections"
    assert "the pipe intersects itself" in err.reason
    assert "closer than 2 * inner_radius = 0.276 m" in err.reason


def test_tight_but_valid_hairpin_accepted(tmp_path):
    cfg = load_network(write(tmp_path, net_yaml(
        "    - {type: straight, length: 1.0}\n"
        "    - {type: bend, angle_deg: 180, radius: 0.15}\n"
        "    - {type: straight, length: 1.0}\n")))
    assert PipeNetwork.from_config(cfg).length == pytest.approx(2.0 + math.pi * 0.15)


def test_full_circle_refused_as_self_intersecting(tmp_path):
    err = load_error(tmp_path, net_yaml("    - {type: bend, angle_deg: 360, radius: 0.5}\n"))
    assert "intersects itself" in err.reason


@pytest.mark.parametrize(
    ("start", "key", "reason"),
    [
        ("  start:\n    direction: [0, 0, 0]\n", "network.start.direction", "zero vector"),
        ("  start:\n    direction: [0, 0, 1]\n    normal: [0, 0, -3]\n", "network.start.normal", "parallel"),
        ("  start:\n    position: [0, 0]\n", "network.start.position", ""),
        ("  start:\n    position: [0, 0, .nan]\n", "network.start.position[2]", "finite"),
    ],
)
def test_start_errors(tmp_path, start, key, reason):
    err = load_error(tmp_path, net_yaml("    - {type: straight, length: 1}\n", start=start))
    assert any(line.startswith(f"{tmp_path / 'net.yaml'}: {key}") and reason in line for line in messages(err)), \
        messages(err)


def test_friction_patch_errors(tmp_path):
    base = "    - {type: straight, length: 1}\n    - {type: bend, angle_deg: 90, radius: 0.5}\n"
    err = load_error(tmp_path, net_yaml(
        base, "  friction_patches:\n    - {section: 5, from_deg: -30, to_deg: 30, friction: 0.1}\n"))
    assert err.key == "network.friction_patches[0].section"
    assert "no section 5" in err.reason and "0..1" in err.reason
    err = load_error(tmp_path, net_yaml(
        base, "  friction_patches:\n    - {section: 1, from_deg: 30, to_deg: -30, friction: 0.1}\n"))
    assert err.key == "network.friction_patches[0].to_deg"
    err = load_error(tmp_path, net_yaml(
        base, "  friction_patches:\n    - {section: 1, from_deg: -30, to_deg: 30, friction: -0.1}\n"))
    assert err.key == "network.friction_patches[0].friction"
