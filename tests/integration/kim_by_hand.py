"""Kim et al.'s bend law and the paper network's arc lengths, written out here from the YAML file and the paper,
apart from the project's kinematics and geometry: the numbers the tests judge the project against."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from mpc3_common.config import config_dir

PAPER_FILE = config_dir() / "networks" / "paper.yaml"
ROBOT_FILE = config_dir() / "robot.yaml"


def sections_by_hand(network_file: Path = PAPER_FILE) -> list[tuple[float, float, dict]]:
    """(s_start, s_end, section) of a network file, the arc lengths summed here."""
    doc = yaml.safe_load(network_file.read_text())["network"]
    out, s = [], 0.0
    for sec in doc["sections"]:
        length = sec["length"] if sec["type"] == "straight" else sec["radius"] * math.radians(sec["angle_deg"])
        out.append((s, s + length, sec))
        s += length
    return out


def pipe_radius(network_file: Path = PAPER_FILE) -> float:
    return float(yaml.safe_load(network_file.read_text())["network"]["inner_radius"])


def kim(v: float, big_r: float, r: float, mu_deg: float, plane_deg: float) -> np.ndarray:
    """Kim et al.: track i at angle mu + 120 i deg from n runs on the circle of radius R - r cos(angle - plane)."""
    angles = np.radians(mu_deg + np.array([0.0, 120.0, 240.0]) - plane_deg)
    return v * (big_r - r * np.cos(angles)) / big_r


def ground_law(mu_deg: float, v: float, network_file: Path = PAPER_FILE) -> Callable[[float], np.ndarray]:
    """Each track's speed at arc length s: v in a straight, Kim's law in a bend."""
    r = pipe_radius(network_file)
    sections = sections_by_hand(network_file)

    def speeds(s: float) -> np.ndarray:
        for start, end, sec in sections:
            if start <= s < end and sec["type"] == "bend":
                return kim(v, sec["radius"], r, mu_deg, sec.get("plane_deg", 0.0))
        return np.full(3, v)
    return speeds
