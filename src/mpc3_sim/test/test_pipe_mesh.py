"""Inner-wall mesh: facets at the inner radius, normals toward the axis, ring spacing, open ends, patches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_sim.pipe_mesh import ring_arc_lengths, wall_mesh, wall_meshes


def _net(name: str) -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / f"{name}.yaml"))


@pytest.fixture(scope="module")
def paper():
    return _net("paper")


def test_rings_every_20_mm_and_2_degrees_with_section_boundaries(paper):
    s = ring_arc_lengths(paper)
    assert s[0] == 0.0 and s[-1] == pytest.approx(paper.length)
    for start in paper.section_starts:
        assert np.min(np.abs(s - start)) < 1e-12
    gaps = np.diff(s)
    for sec in paper.sections:
        inside = (s[:-1] >= sec.s_start - 1e-12) & (s[1:] <= sec.s_end + 1e-12)
        limit = 0.02 if sec.kind == "straight" else min(0.02, sec.radius * math.radians(2))
        assert gaps[inside].max() <= limit + 1e-12


def test_normals_point_to_the_axis_and_facets_lie_at_the_inner_radius(paper):
    v, t = wall_mesh(paper)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    normals = np.cross(b - a, c - a)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centres = (a + b + c) / 3
    rng = np.random.default_rng(1)
    rings = ring_arc_lengths(paper)
    for i in rng.choice(len(t), 400, replace=False):
        j = int(t[i].min()) // 48                     # the triangle spans rings j and j + 1
        frame = paper.frame_at(0.5 * (rings[j] + rings[j + 1]))
        to_axis = frame.position - centres[i]
        to_axis -= (to_axis @ frame.tangent) * frame.tangent
        assert normals[i] @ to_axis > 0.99 * np.linalg.norm(to_axis)
        # the facet's plane passes at the inner radius from the axis (vertices at r / cos(pi / 48))
        assert abs(normals[i] @ (a[i] - frame.position)) == pytest.approx(paper.inner_radius, rel=2e-3)


def test_entry_and_exit_are_open(paper):
    v, t = wall_mesh(paper)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    assert len(boundary) == 2 * 48
    last = len(ring_arc_lengths(paper)) - 1
    rings = np.unique(boundary) // 48
    assert set(rings.tolist()) == {0, last}
    for i in np.unique(boundary):
        frame = paper.frame_at(0.0 if i // 48 == 0 else paper.length)
        assert abs((v[i] - frame.position) @ frame.tangent) < 1e-9


def test_friction_patch_is_a_separate_mesh_on_its_strip():
    net = _net("paper_low_friction")
    meshes = wall_meshes(net)
    assert [m.friction for m in meshes] == [None, 0.1]
    whole = wall_mesh(net)[1]
    assert sum(len(m.indices) for m in meshes) == len(whole)
    patch = meshes[1]
    centres = patch.vertices[patch.indices].mean(axis=1)
    for c in centres[::7]:
        proj = net.project(c)
        f = proj.frame
        d = c - f.position
        angle = math.degrees(math.atan2(d @ f.binormal, d @ f.normal))
        assert proj.section_index in (1, 3)
        assert -40.0 - 1e-6 <= angle <= 40.0 + 1e-6


def _mirrored_triangles(verts_per_ring: int, tris: np.ndarray) -> set[frozenset[int]]:
    """The triangles reflected across the plane of the rings' vertex 0 (vertex k -> -k, same ring)."""
    ring, k = np.divmod(tris, verts_per_ring)
    return {frozenset(t) for t in (ring * verts_per_ring + (-k) % verts_per_ring).tolist()}


@pytest.mark.parametrize("diagonals, symmetric", [("checkerboard", True), ("uniform", False)])
def test_checkerboard_wall_is_its_own_mirror_image_across_the_bend_plane(paper, diagonals, symmetric):
    # the paper's bends lie in the n-t plane, which holds vertex 0 (and 24) of every ring
    _verts, tris = wall_mesh(paper, facets=48, diagonals=diagonals)
    same = {frozenset(t) for t in tris.tolist()}
    assert (_mirrored_triangles(48, tris) == same) is symmetric


def test_both_splits_cover_the_same_quads_with_normals_to_the_axis(paper):
    for diagonals in ("checkerboard", "uniform"):
        verts, tris = wall_mesh(paper, facets=16, diagonals=diagonals)
        a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
        normals = np.cross(b - a, c - a)
        centres = (a + b + c) / 3.0
        to_axis = np.array([paper.frame_at(paper.project(q).s).position - q for q in centres[::7]])
        assert np.all(np.einsum("ij,ij->i", normals[::7], to_axis) > 0.0)
        assert len(tris) == 2 * 16 * (len(ring_arc_lengths(paper)) - 1)
    with pytest.raises(ValueError):
        wall_mesh(paper, diagonals="diagonal")


def _bead_network(features: list) -> PipeNetwork:
    from mpc3_common.config import NetworkConfig

    return PipeNetwork.from_config(NetworkConfig.model_validate({
        "name": "bead", "inner_radius": 0.1379, "sections": [{"type": "straight", "length": 0.5}],
        "features": features}))


def test_the_mesh_follows_a_weld_bead_and_a_deposit():
    bead = {"type": "weld_bead", "s": 0.2, "height": 0.003, "width": 0.012}
    deposit = {"type": "deposit", "s": 0.35, "theta_deg": 90.0, "angular_width_deg": 60.0, "height": 0.004,
               "length": 0.04}
    net, facets = _bead_network([bead, deposit]), 48
    s = ring_arc_lengths(net)
    across = s[(s >= 0.194 - 1e-12) & (s <= 0.206 + 1e-12)]
    assert len(across) >= 17 and 0.2 in np.round(across, 12)                 # 16 steps across its feet
    round_rings = ring_arc_lengths(_bead_network([]))
    assert set(np.round(round_rings, 12)) <= set(np.round(s, 12))           # the regular rings stay
    v, _ = wall_mesh(net, facets=facets)
    rings = v.reshape(len(s), facets, 3)
    radial = np.hypot(rings[..., 0], rings[..., 1]) * math.cos(math.pi / facets)   # the pipe runs along z
    crest = int(np.argmin(np.abs(s - 0.2)))
    np.testing.assert_allclose(radial[crest], 0.1379 - 0.003, atol=1e-12)
    top = int(np.argmin(np.abs(s - 0.35)))
    k90 = facets // 4                                                        # vertex k at 2 pi k / facets from n
    assert radial[top, k90] == pytest.approx(0.1379 - 0.004, abs=1e-12)
    assert radial[top, 3 * k90] == pytest.approx(0.1379, abs=1e-12)
    assert np.allclose(radial[np.abs(s - 0.1) < 0.05], 0.1379, atol=1e-12)
