"""Developable strips between two rails: the climbing panels' surfaces (thesis 4.2.3-4.2.4).

The thesis lofts the symmetric limbs by equal parameters, which twists the sheet. A sheet
of plastic bends without stretching only along a developable surface, whose rulings are
*torsal*: the tangents of both rails and the ruling lie in one plane, so the surface normal
does not turn along the ruling. :func:`developable_strip` chooses such rulings between two
rails given by stations (points with their exact tangents):

- every ruling joins a station of rail A to a station of rail B, and each step along the strip
  advances one rail by one station, so the strip is a chain of planar triangles: it unrolls
  exactly (each ruling keeps its length, each triangle its shape);
- of all such chains from the first ruling to the last, the one with the least squared twist
  is taken (dynamic programming over the station grid). Where a torsal ruling exists the
  twist there is nil; a straight on one rail fans onto one point of the other (a plane).
  Where none exists (two skew straights), the least twisted chain of planar triangles stands
  in, and its twist is reported.

Lengths mm, angles degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError

#: rulings making less than this angle with a rail's tangent are not taken (the surface
#: normal is undefined along them)
MIN_RULING_ANGLE_DEG = 5.0
_PENALTY = 1e6
_TIE = 1e-4


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def twist_deg(pa, ta, pb, tb) -> np.ndarray:
    """Angle (degrees) between the surface normals at the two ends of the rulings from ``pa``
    (tangent ``ta`` of rail A) to ``pb`` (tangent ``tb`` of rail B); broadcasting arrays of
    (..., 3). Nil for a torsal ruling."""
    d = np.asarray(pb, float) - np.asarray(pa, float)
    na, nb = np.cross(ta, d), np.cross(tb, d)
    la, lb = np.linalg.norm(na, axis=-1), np.linalg.norm(nb, axis=-1)
    cos = np.sum(na * nb, axis=-1) / np.maximum(la * lb, 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _cost(a, ta, b, tb) -> np.ndarray:
    d = b[None, :, :] - a[:, None, :]
    length = np.linalg.norm(d, axis=-1)
    tw = twist_deg(a[:, None, :], ta[:, None, :], b[None, :, :], tb[None, :, :])
    du = d / np.maximum(length, 1e-9)[..., None]
    sin_lim = math.sin(math.radians(MIN_RULING_ANGLE_DEG))
    along = (np.linalg.norm(np.cross(ta[:, None, :], du), axis=-1) < sin_lim) | (
        np.linalg.norm(np.cross(tb[None, :, :], du), axis=-1) < sin_lim)
    # among equally twisted rulings (a plane stretch), the one squarest to both rails: a tie-break
    # far below any twist that matters (0.01 deg squared)
    square = 2.0 - np.linalg.norm(np.cross(ta[:, None, :], du), axis=-1) - np.linalg.norm(np.cross(tb[None, :, :], du), axis=-1)
    return np.where(along | (length < 1e-6), _PENALTY, tw * tw + _TIE * square), tw


def _least_twist_path(cost: np.ndarray) -> np.ndarray:
    """The monotone unit-step path (0,0) -> (N-1,M-1) through ``cost`` of least sum."""
    n, m = cost.shape
    total = np.empty_like(cost)
    from_above = np.zeros(cost.shape, bool)
    total[0] = np.cumsum(cost[0])
    for i in range(1, n):
        above = total[i - 1] + cost[i]
        prefix = np.cumsum(cost[i])
        row = prefix + np.minimum.accumulate(above - prefix)
        total[i] = row
        from_above[i] = above <= row + 1e-9 * np.maximum(1.0, np.abs(row))
    i, j, out = n - 1, m - 1, [(n - 1, m - 1)]
    while i or j:
        if i and (j == 0 or from_above[i, j]):
            i -= 1
        else:
            j -= 1
        out.append((i, j))
    return np.asarray(out[::-1], int)


@dataclass(frozen=True)
class Strip:
    """A chain of planar triangles between rail A and rail B, and its development."""

    a: np.ndarray  # (N,3) stations of rail A
    b: np.ndarray  # (M,3)
    ta: np.ndarray  # (N,3) unit tangents
    tb: np.ndarray
    sa: np.ndarray  # (N,) arc lengths
    sb: np.ndarray
    path: np.ndarray  # (K,2): the rulings (i, j) in order
    twist: np.ndarray  # (K,) degrees, per ruling
    a2: np.ndarray  # (N,2) development of rail A's stations
    b2: np.ndarray  # (M,2)
    tri: np.ndarray = field(repr=False)  # (T,3) rows of vertex keys: i for A, N + j for B

    @property
    def vertices3(self) -> np.ndarray:
        return np.vstack([self.a, self.b])

    @property
    def vertices2(self) -> np.ndarray:
        return np.vstack([self.a2, self.b2])

    def triangles3(self) -> np.ndarray:
        return self.vertices3[self.tri]

    def triangles2(self) -> np.ndarray:
        return self.vertices2[self.tri]

    def normals(self) -> np.ndarray:
        """(T,3) unit normals of the triangles, all on one side of the strip."""
        t = self.triangles3()
        return _unit(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))

    def locate(self, xy, within: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For points of the development, the triangle each lies in (-1 outside) and its
        barycentric coordinates. ``within`` (first, last ruling) keeps to the triangles between
        those rulings: a long strip's development may lie over itself, a panel's does not."""
        p = np.atleast_2d(np.asarray(xy, float))
        k0, k1 = within if within is not None else (0, len(self.tri))
        t = self.triangles2()[k0:k1]
        v0, v1, v2 = t[:, 0], t[:, 1], t[:, 2]
        e1, e2 = v1 - v0, v2 - v0
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        q = p[:, None, :] - v0[None]
        l1 = (q[..., 0] * e2[None, :, 1] - q[..., 1] * e2[None, :, 0]) / det[None]
        l2 = (e1[None, :, 0] * q[..., 1] - e1[None, :, 1] * q[..., 0]) / det[None]
        l0 = 1.0 - l1 - l2
        worst = np.minimum(np.minimum(l0, l1), l2)  # (P,T): >= 0 inside
        k = np.argmax(worst, axis=1)
        rows = np.arange(len(p))
        inside = worst[rows, k] >= -1e-7
        bary = np.stack([l0[rows, k], l1[rows, k], l2[rows, k]], axis=1)
        return np.where(inside, k + k0, -1), bary

    def to_3d(self, xy, within: tuple[int, int] | None = None) -> np.ndarray:
        """Points of the development carried onto the strip (the isometry, triangle by
        triangle; ``within`` as for :meth:`locate`). A point outside raises GeometryError."""
        k, bary = self.locate(xy, within)
        if np.any(k < 0):
            bad = np.atleast_2d(np.asarray(xy, float))[k < 0][0]
            raise GeometryError(f"point ({bad[0]:.1f}, {bad[1]:.1f}) mm lies outside the developed strip")
        return np.einsum("pk,pkd->pd", bary, self.triangles3()[k])

    def normal_at(self, xy, within: tuple[int, int] | None = None) -> np.ndarray:
        k, _ = self.locate(xy, within)
        return self.normals()[np.maximum(k, 0)]

    def ruling_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """Each ruling's length on the strip (3D) and in the development."""
        i, j = self.path[:, 0], self.path[:, 1]
        return (np.linalg.norm(self.b[j] - self.a[i], axis=1), np.linalg.norm(self.b2[j] - self.a2[i], axis=1))

    def folds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Across each inner ruling: the signed fold angle (degrees) between the triangles on
        both sides, the distance between their centroids in the development (mm), and the
        ruling's midpoint (3D)."""
        n = self.normals()
        t2 = self.triangles2()
        c2 = t2.mean(axis=1)
        i, j = self.path[1:-1, 0], self.path[1:-1, 1]
        d = _unit(self.b[j] - self.a[i])
        cross = np.cross(n[:-1], n[1:])
        ang = np.degrees(np.arctan2(np.sum(cross * d, axis=1), np.sum(n[:-1] * n[1:], axis=1)))
        w = np.linalg.norm(c2[1:] - c2[:-1], axis=1)
        mid = 0.5 * (self.a[i] + self.b[j])
        return ang, w, mid

    def gaussian_curvature(self, spacing_mm: float = 150.0, rulings: tuple[int, int] | None = None) -> np.ndarray:
        """Gaussian curvature (1/m^2) of the smooth ruled surface through rulings about
        ``spacing_mm`` apart, at their middle, over the rulings ``(first, last)`` (all by
        default): nil where the rulings are torsal."""
        k0, k1 = rulings if rulings is not None else (0, len(self.path) - 1)
        i, j = self.path[k0:k1 + 1, 0], self.path[k0:k1 + 1, 1]
        pa, pb = self.a[i], self.b[j]
        s = np.concatenate([[0.0], np.cumsum(0.5 * (np.linalg.norm(np.diff(pa, axis=0), axis=1)
                                                     + np.linalg.norm(np.diff(pb, axis=0), axis=1)))])
        out = []
        k = 0
        while k < len(s) - 1:
            m = int(np.searchsorted(s, s[k] + spacing_mm))
            if m >= len(s):
                break
            da, d0, d1 = pa[m] - pa[k], pb[k] - pa[k], pb[m] - pa[m]
            dd = d1 - d0
            r_s, r_v = da + 0.5 * dd, 0.5 * (d0 + d1)
            num = float(np.dot(da, np.cross(r_v, dd))) ** 2
            den = float(np.linalg.norm(np.cross(r_s, r_v))) ** 4
            if den > 0:
                out.append(-num / den * 1e6)
            k = m
        return np.asarray(out)


def developable_strip(sa, a, ta, sb, b, tb) -> Strip:
    """The least-twisted chain of planar triangles between two rails, each given by arc
    lengths, points and unit tangents of its stations (``curves.rail_stations``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ta, tb = _unit(np.asarray(ta, float)), _unit(np.asarray(tb, float))
    if len(a) < 2 or len(b) < 2:
        raise GeometryError("a developable strip needs at least two stations on each rail")
    cost, tw = _cost(a, ta, b, tb)
    path = _least_twist_path(cost)
    n = len(a)
    a2, b2 = np.full((len(a), 2), np.nan), np.full((len(b), 2), np.nan)
    i0, j0 = path[0]
    a2[i0] = (0.0, 0.0)
    b2[j0] = (0.0, float(np.linalg.norm(b[j0] - a[i0])))
    tris = []
    for (i, j), (i1, j1) in zip(path[:-1], path[1:]):
        new3 = a[i1] if i1 != i else b[j1]
        pa2, pb2 = a2[i], b2[j]
        length = float(np.linalg.norm(pb2 - pa2))
        if length < 1e-9:
            raise GeometryError(f"the rails touch at ({a[i][0]:.0f}, {a[i][1]:.0f}, {a[i][2]:.0f}) mm: no strip between them there")
        e = (pb2 - pa2) / length
        right = np.array([e[1], -e[0]])
        da, db = float(np.linalg.norm(new3 - a[i])), float(np.linalg.norm(new3 - b[j]))
        x = (da * da - db * db + length * length) / (2.0 * length)
        y = math.sqrt(max(da * da - x * x, 0.0))
        p2 = pa2 + x * e + y * right
        if i1 != i:
            a2[i1] = p2
            tris.append((i, n + j, i1))
        else:
            b2[j1] = p2
            tris.append((i, n + j, n + j1))
    twist = tw[path[:, 0], path[:, 1]]
    return Strip(a, b, ta, tb, np.asarray(sa, float), np.asarray(sb, float), path, twist, a2, b2, np.asarray(tris, int))
