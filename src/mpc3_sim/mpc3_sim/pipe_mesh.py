"""Triangle mesh of a PipeNetwork's inner wall (pure numpy): rings of vertices along the centreline.

Each ring is a regular polygon of `facets` sides in the cross-section plane (vertex k at angle 2 pi k / facets from
n, right-handed about t). The vertices sit at r / cos(pi / facets) so that every flat facet lies at the inner
radius r: a sphere touching a facet touches it at distance r from the axis. Where a wall feature stands in, r is
the wall's radius at the vertex (PipeNetwork.wall_radius). Rings every `max_step` m in straights and every
`max_bend_angle` rad (or `max_step`, whichever is finer) in bends, finer across features; section boundaries are
rings. Normals
(right-hand winding) point into the pipe, toward the axis. The entry and the exit are open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpc3_common.geometry import PipeNetwork
from mpc3_common.wall_features import Ovality, WallFeature


@dataclass(frozen=True)
class WallMesh:
    """One piece of the wall: vertices (N, 3), triangles (M, 3) indexing them, its friction (None = default)."""

    vertices: np.ndarray
    indices: np.ndarray
    friction: float | None


FEATURE_RINGS = 16      # rings at least across a bead's or deposit's foot-to-foot extent (and 4 per ovality ramp)


def feature_ring_step(feature: WallFeature) -> tuple[float, float, float]:
    """(from s, to s, ring step) that resolves a wall feature's profile."""
    lo, hi = feature.span
    if isinstance(feature, Ovality):
        return lo, hi, feature.transition / 4.0 if feature.transition > 0.0 else hi - lo
    return lo, hi, (hi - lo) / FEATURE_RINGS


def ring_arc_lengths(network: PipeNetwork, max_step: float = 0.02,
                     max_bend_angle: float = math.radians(2.0)) -> np.ndarray:
    """Arc lengths of the rings: every section boundary, then evenly spaced no wider than the section's step,
    and finer across the wall features (feature_ring_step)."""
    if not (max_step > 0.0 and max_bend_angle > 0.0):
        raise ValueError("max_step and max_bend_angle must be > 0")
    parts = []
    for sec in network.sections:
        step = max_step if sec.kind == "straight" else min(max_step, sec.radius * max_bend_angle)
        n = max(1, math.ceil(sec.length / step - 1e-9))
        parts.append(sec.s_start + np.linspace(0.0, sec.length, n + 1)[:-1])
    regular = np.concatenate([*parts, [network.length]])
    extra = []
    for feature in network.features:
        lo, hi, step = feature_ring_step(feature)
        lo, hi = max(lo, 0.0), min(hi, network.length)
        if hi > lo and step < max_step:
            extra.append(np.linspace(lo, hi, math.ceil((hi - lo) / step - 1e-9) + 1))
    if not extra:
        return regular
    # a feature's ring within a micrometre of a regular one (a section boundary) would make needle triangles
    fine = np.unique(np.concatenate(extra))
    i = np.clip(np.searchsorted(regular, fine), 1, len(regular) - 1)
    apart = np.minimum(np.abs(fine - regular[i - 1]), np.abs(fine - regular[i])) > 1e-6
    merged = np.unique(np.concatenate([regular, fine[apart]]))
    return merged[np.concatenate([[True], np.diff(merged) > 1e-6])]


def ring_vertices(network: PipeNetwork, s_values: np.ndarray, facets: int) -> np.ndarray:
    """(rings, facets, 3) vertex positions, each at the wall's radius there (network.wall_radius)."""
    phi = 2.0 * math.pi * np.arange(facets) / facets
    c, s = np.cos(phi), np.sin(phi)
    rho = network.wall_radius(np.asarray(s_values, dtype=float)[:, None], phi[None, :]) / math.cos(math.pi / facets)
    out = np.empty((len(s_values), facets, 3))
    for j, sv in enumerate(s_values):
        f = network.frame_at(float(sv))
        out[j] = f.position + rho[j][:, None] * (c[:, None] * f.normal + s[:, None] * f.binormal)
    return out


def facet_centre_angles(facets: int) -> np.ndarray:
    """rad, angle of each facet's middle (facet k spans vertex k to vertex k + 1)."""
    return 2.0 * math.pi * (np.arange(facets) + 0.5) / facets


def _quad_friction(network: PipeNetwork, s_values: np.ndarray, facets: int) -> list[list[float | None]]:
    """Friction of each quad (ring j to j + 1, facet k): a patch's when the quad's middle lies in it."""
    angles = facet_centre_angles(facets)
    out = []
    for j in range(len(s_values) - 1):
        s_mid = 0.5 * (s_values[j] + s_values[j + 1])
        out.append([network.friction_at(s_mid, float(a)) for a in angles])
    return out


DIAGONALS = ("checkerboard", "uniform")


def _triangles(quads: list[tuple[int, int]], facets: int, diagonals: str = "checkerboard") -> np.ndarray:
    """Two triangles per quad (j, k), wound so that their normals point toward the axis.

    A twisted quad (every quad of a bend that is not on its plane) is two flat triangles with a crease along
    the diagonal. "uniform" splits every quad along the same diagonal: its mirror image across the bend plane
    (vertex k -> -k) has every crease leaning the other way, so the wall has a handedness. "checkerboard"
    alternates the diagonal with the parity of j + k; the mirror of quad (j, k) is quad (j, -k - 1), of the
    other parity, so with an even `facets` (a vertex row on the bend plane) the mesh is its own mirror image.
    """
    if diagonals not in DIAGONALS:
        raise ValueError(f"diagonals must be one of {DIAGONALS}, got {diagonals!r}")
    tris = []
    for j, k in quads:
        k1 = (k + 1) % facets
        a, b, c, d = j * facets + k, j * facets + k1, (j + 1) * facets + k, (j + 1) * facets + k1
        if diagonals == "uniform" or (j + k) % 2 == 0:
            tris.append((a, c, b))      # crease b-c
            tris.append((b, c, d))
        else:
            tris.append((a, d, b))      # crease a-d
            tris.append((a, c, d))
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def _compact(vertices: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used, inverse = np.unique(tris.ravel(), return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3)


def wall_meshes(network: PipeNetwork, facets: int = 48, max_step: float = 0.02,
                max_bend_angle: float = math.radians(2.0), diagonals: str = "checkerboard") -> list[WallMesh]:
    """The wall split by friction: the default wall first (friction None), then one mesh per patch friction."""
    if facets < 8:
        raise ValueError("facets must be >= 8")
    s_values = ring_arc_lengths(network, max_step, max_bend_angle)
    verts = ring_vertices(network, s_values, facets).reshape(-1, 3)
    groups: dict[float | None, list[tuple[int, int]]] = {None: []}
    for j, row in enumerate(_quad_friction(network, s_values, facets)):
        for k, mu in enumerate(row):
            groups.setdefault(mu, []).append((j, k))
    out = []
    for mu, quads in groups.items():
        if not quads:
            continue
        v, t = _compact(verts, _triangles(quads, facets, diagonals))
        out.append(WallMesh(v, t, mu))
    return out


def wall_mesh(network: PipeNetwork, facets: int = 48, max_step: float = 0.02,
              max_bend_angle: float = math.radians(2.0), diagonals: str = "checkerboard"
              ) -> tuple[np.ndarray, np.ndarray]:
    """The whole inner wall as one mesh: vertices (N, 3), triangles (M, 3)."""
    s_values = ring_arc_lengths(network, max_step, max_bend_angle)
    verts = ring_vertices(network, s_values, facets).reshape(-1, 3)
    quads = [(j, k) for j in range(len(s_values) - 1) for k in range(facets)]
    return verts, _triangles(quads, facets, diagonals)
