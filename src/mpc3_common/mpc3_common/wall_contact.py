"""Where a roller touches the pipe wall: the exact contact of a sphere with the network's wall (pure Python).

The round wall is a tube of radius r about the centreline: its points lie at distance r from their nearest
centreline point, and its normal there is the direction from that point. A sphere of radius a centred at c,
at distance rho from its nearest centreline point q, therefore touches the wall at q + r e (e the unit vector
from q to c), with the wall's normal -e and the gap r - rho - a. This is exact in straights and bends alike
(a torus is the tube about a circle), for any sphere with a < r, since the sphere curves more than the wall.

Where a wall feature comes within reach (a weld bead narrower than a roller, a deposit, ovality, a reducer), the
wall is no tube: the sphere's contact is found as the wall point nearest its centre, searched on a grid of arc
lengths and angles about the point under the centre (and refined between grid lines along the pipe).

Scalar maths on tuples for the round wall: it runs for nine rollers every physics step, where numpy's per-call
cost would be most of the work. The world lays a plane tangent to the wall at each roller's touch, so that the
contact solver sees the exact wall (docs/model.md, "The exact wall, measured against the mesh").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import BendSection, PipeNetwork, StraightSection
from .wall_features import Deposit, Ovality

Vec = tuple[float, float, float]
EXTENSION = 1.0e3        # m, how far the first and last frames are extended by straight lines (frame_at's law)
FEATURE_SEARCH_S = 33    # grid lines along the pipe over +-a about the point under the centre
FEATURE_SEARCH_ANGLE = 9  # grid lines round the pipe over +-a / r, for features that vary round the pipe


@dataclass(frozen=True)
class WallTouch:
    """A sphere's contact with the wall (world frame): the wall point it is nearest, the wall's unit normal there
    (into the pipe, toward the sphere's centre), the gap from the sphere's surface (m; negative: it presses in),
    the arc length and angle about the axis of the point (the angle is worked out only where the network has
    friction patches or wall features, else 0), and the piece of centreline it was found on."""

    point: Vec
    normal: Vec
    gap: float
    s: float
    angle: float
    piece: int


def _t(v: np.ndarray) -> Vec:
    return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True)
class _Line:
    s0: float
    length: float
    p0: Vec
    t: Vec
    n: Vec
    b: Vec


@dataclass(frozen=True)
class _Arc:
    s0: float
    length: float
    radius: float
    angle: float
    centre: Vec
    axis: Vec
    t0: Vec
    out0: Vec      # from the centre of curvature to the start point: -inner
    n0: Vec
    b0: Vec


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class WallContact:
    """The wall of one PipeNetwork as a roller meets it. `touch(centre, radius, hint)` is the contact of a sphere;
    `hint` is the piece of centreline its last touch was on (the rollers move a few mm per step)."""

    def __init__(self, network: PipeNetwork) -> None:
        self.network = network
        self.radius = network.inner_radius
        start, end = network.start, network.end
        pieces: list[_Line | _Arc] = [_Line(-EXTENSION, EXTENSION, _t(start.position - EXTENSION * start.tangent),
                                            _t(start.tangent), _t(start.normal), _t(start.binormal))]
        for sec in network.sections:
            f = sec.start
            if isinstance(sec, StraightSection):
                pieces.append(_Line(sec.s_start, sec.length, _t(f.position), _t(f.tangent), _t(f.normal),
                                    _t(f.binormal)))
            else:
                assert isinstance(sec, BendSection)
                pieces.append(_Arc(sec.s_start, sec.length, sec.radius, sec.angle, _t(sec.centre), _t(sec.axis),
                                   _t(f.tangent), _t(-sec.inner), _t(f.normal), _t(f.binormal)))
        pieces.append(_Line(network.length, EXTENSION, _t(end.position), _t(end.tangent), _t(end.normal),
                            _t(end.binormal)))
        self._pieces = pieces
        self._features = list(network.features)

    def start_piece(self, s: float) -> int:
        """The piece that holds arc length s: a hint for the first touch."""
        if s < 0.0:
            return 0
        if s > self.network.length:
            return len(self._pieces) - 1
        return self.network.section_index(s) + 1

    # ------------------------------------------------------------------ the centreline
    def _nearest_on(self, k: int, c: Vec) -> tuple[float, Vec, Vec, float]:
        """(distance, nearest point q, c - q, arc length) on piece k."""
        pc = self._pieces[k]
        if isinstance(pc, _Line):
            w = (c[0] - pc.p0[0], c[1] - pc.p0[1], c[2] - pc.p0[2])
            u = min(max(_dot(w, pc.t), 0.0), pc.length)
            q = (pc.p0[0] + u * pc.t[0], pc.p0[1] + u * pc.t[1], pc.p0[2] + u * pc.t[2])
        else:
            w = (c[0] - pc.centre[0], c[1] - pc.centre[1], c[2] - pc.centre[2])
            phi = math.atan2(_dot(w, pc.t0), _dot(w, pc.out0)) % (2.0 * math.pi)
            if phi > pc.angle:   # beyond the arc: the nearer end (by angle, which orders the distance)
                phi = pc.angle if phi - pc.angle < 2.0 * math.pi - phi else 0.0
            sn, cs = math.sin(phi), math.cos(phi)
            r = pc.radius
            q = (pc.centre[0] + r * (sn * pc.t0[0] + cs * pc.out0[0]),
                 pc.centre[1] + r * (sn * pc.t0[1] + cs * pc.out0[1]),
                 pc.centre[2] + r * (sn * pc.t0[2] + cs * pc.out0[2]))
            u = phi * r
        e = (c[0] - q[0], c[1] - q[1], c[2] - q[2])
        return math.sqrt(_dot(e, e)), q, e, pc.s0 + u

    def _angle(self, k: int, s: float, e: Vec) -> float:
        """rad, the angle of the radial vector e about the axis at arc length s of piece k (from n, about t)."""
        pc = self._pieces[k]
        if isinstance(pc, _Line):
            return math.atan2(_dot(e, pc.b), _dot(e, pc.n))
        phi = (s - pc.s0) / pc.radius     # e rotated back to the bend's start frame (Rodrigues, angle -phi)
        a = pc.axis
        cs, sn = math.cos(phi), math.sin(phi)
        axe = (a[1] * e[2] - a[2] * e[1], a[2] * e[0] - a[0] * e[2], a[0] * e[1] - a[1] * e[0])
        ae = _dot(a, e) * (1.0 - cs)
        back = (e[0] * cs - axe[0] * sn + a[0] * ae, e[1] * cs - axe[1] * sn + a[1] * ae,
                e[2] * cs - axe[2] * sn + a[2] * ae)
        return math.atan2(_dot(back, pc.b0), _dot(back, pc.n0))

    def nearest(self, c: Vec, hint: int) -> tuple[int, float, Vec, Vec, float]:
        """(piece, distance, q, c - q, s): the nearest centreline point of c, searched on the pieces next to hint."""
        best: tuple[int, float, Vec, Vec, float] | None = None
        for k in range(max(0, hint - 1), min(len(self._pieces) - 1, hint + 1) + 1):
            d, q, e, s = self._nearest_on(k, c)
            if best is None or d < best[1]:
                best = (k, d, q, e, s)
        assert best is not None
        return best

    # ------------------------------------------------------------------ the contact
    def touch(self, centre: Vec, radius: float, hint: int) -> WallTouch:
        k, rho, q, e, s = self.nearest(centre, hint)
        features = self._features and self.network.features_near(s, radius)
        if features:
            return self._touch_features(centre, radius, k, s, self._angle(k, s, e), features)
        inv = 1.0 / rho if rho > 0.0 else 0.0
        u = (e[0] * inv, e[1] * inv, e[2] * inv)
        r = self.radius
        point = (q[0] + r * u[0], q[1] + r * u[1], q[2] + r * u[2])
        angle = self._angle(k, s, e) if self.network.friction_patches else 0.0
        return WallTouch(point, (-u[0], -u[1], -u[2]), r - rho - radius, s, angle, k)

    def _touch_features(self, c: Vec, radius: float, k: int, s: float, angle: float,
                        features: list) -> WallTouch:
        net = self.network
        ds = np.linspace(-radius, radius, FEATURE_SEARCH_S)
        round_the_pipe = any(isinstance(f, (Deposit, Ovality)) for f in features)
        half = radius / self.radius
        da = np.linspace(-half, half, FEATURE_SEARCH_ANGLE) if round_the_pipe else np.zeros(1)
        sv = s + ds
        pos, nrm, bnm = self.frames(sv)
        th = angle + da
        rw = net.wall_radius(sv[:, None], th[None, :])                        # (S, A)
        radial = (np.cos(th)[None, :, None] * nrm[:, None, :] + np.sin(th)[None, :, None] * bnm[:, None, :])
        pts = pos[:, None, :] + rw[:, :, None] * radial                       # (S, A, 3)
        cv = np.asarray(c)
        dist = np.linalg.norm(pts - cv, axis=2)
        i, j = np.unravel_index(int(np.argmin(dist)), dist.shape)
        s_best = float(sv[i])
        if 0 < i < len(sv) - 1:    # the parabola through the grid minimum and its neighbours along the pipe
            d0, d1, d2 = dist[i - 1, j], dist[i, j], dist[i + 1, j]
            curv = d0 - 2.0 * d1 + d2
            if curv > 0.0:
                s_best += 0.5 * float(ds[1] - ds[0]) * float(d0 - d2) / float(curv)
        p1, n1, b1 = self.frames(np.array([s_best]))
        a_best = float(th[j])
        r1 = float(net.wall_radius(s_best, a_best))
        point = p1[0] + r1 * (math.cos(a_best) * n1[0] + math.sin(a_best) * b1[0])
        away = cv - point
        d = float(np.linalg.norm(away))
        normal = away / d if d > 0.0 else -(math.cos(a_best) * n1[0] + math.sin(a_best) * b1[0])
        if d > 0.0 and float(np.dot(away, math.cos(a_best) * n1[0] + math.sin(a_best) * b1[0])) > 0.0:
            d, normal = -d, -normal     # the centre lies beyond the wall
        return WallTouch(_t(point), _t(normal), d - radius, s_best, a_best, k)

    def frames(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, normals, binormals), each (N, 3), of the centreline frames at the arc lengths s."""
        out = [self.network.frame_at(float(x)) for x in s]
        return (np.array([f.position for f in out]), np.array([f.normal for f in out]),
                np.array([f.binormal for f in out]))
