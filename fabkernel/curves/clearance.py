"""Clearance between design curves: where tubes on these centrelines would touch.

:func:`find_clashes` samples every curve densely (spacing a quarter of ``min_distance``),
finds sample pairs closer than ``min_distance`` plus the sampling slack with
``scipy.spatial.cKDTree``, keeps one pair per passage (the closest, suppressing its arc-length
neighbourhood), and refines it to the true closest pair of points: on polylines exactly, segment
against segment in closed form; on splines and edges by a bounded 2-D minimisation on the curves
themselves. A curve is also checked against itself, ignoring pairs
less than ``pi * min_distance`` apart along the arc (a bend of that length cannot bring a tube
back onto itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from fabkernel.errors import InputError

# --- parameters of this algorithm (the tolerances a user sets are arguments; see ----------
# --- fabkernel.tolerances for the shared ones) ---------------------------------------------
#: Sample spacing as a share of min_distance: two curves closer than d - spacing cannot hide
#: between samples (the slack is added to the search radius, the refinement removes it).
CLEAR_SAMPLE_SHARE = 0.25
#: Along one curve, pairs closer than this many min_distance of arc length are neighbours.
CLEAR_SELF_ARC = np.pi
#: Cap on samples per curve, so a huge curve with a tiny distance cannot exhaust memory.
CLEAR_MAX_SAMPLES = 200_000


@dataclass(frozen=True)
class Clash:
    """Two places closer than ``min_distance``: on curve ``a`` and curve ``b`` (may be equal)."""

    a: int  #: index of the first curve in the list passed
    b: int  #: index of the second curve (== a for a self-clash)
    name_a: str
    name_b: str
    point_a: tuple[float, float, float]
    point_b: tuple[float, float, float]
    u_a: float  #: curve parameter at point_a
    u_b: float
    s_a: float  #: arc length (mm) from the start of curve a to point_a
    s_b: float
    distance: float  #: mm
    min_distance: float

    @property
    def is_self(self) -> bool:
        return self.a == self.b

    def __str__(self) -> str:
        where = (
            f"{self.name_a} at s={self.s_a:.0f} mm and "
            + (f"s={self.s_b:.0f} mm" if self.is_self else f"{self.name_b} at s={self.s_b:.0f} mm")
        )
        return (
            f"clash: {where} are {self.distance:.1f} mm apart (< {self.min_distance:g} mm), "
            f"at {np.round(self.point_a, 1).tolist()}"
        )


class _Curve:
    """Uniform view of a DesignCurve, a build123d Edge or an (N, 3) polyline."""

    #: for an (N, 3) polyline, its points and their arc lengths (its parameter): None otherwise
    polyline: tuple[np.ndarray, np.ndarray] | None = None

    def __init__(self, obj, index: int):
        self.index = index
        self.name = f"curve {index}"
        sp = getattr(obj, "_spline", None)
        if sp is not None:
            self.name = getattr(getattr(obj, "report", None), "name", self.name)
            self.periodic = bool(sp.periodic)
            self.lo, self.hi = float(sp.breaks[0]), float(sp.breaks[-1])
            self._eval = lambda u: sp(np.atleast_1d(np.asarray(u, float)))
            return
        wrapped = getattr(obj, "wrapped", None)
        if wrapped is not None:
            from OCP.BRepAdaptor import BRepAdaptor_Curve

            ad = BRepAdaptor_Curve(wrapped)
            self.periodic = bool(ad.IsPeriodic())
            self.lo, self.hi = float(ad.FirstParameter()), float(ad.LastParameter())

            def ev(u):
                out = []
                for x in np.atleast_1d(np.asarray(u, float)):
                    p = ad.Value(float(x))
                    out.append((p.X(), p.Y(), p.Z()))
                return np.array(out, float)

            self._eval = ev
            return
        try:
            P = np.asarray(obj, float)
        except (TypeError, ValueError):
            raise InputError(
                f"find_clashes: curve {index} is a {type(obj).__name__}; pass DesignCurves, Edges or (N, 3) arrays"
            ) from None
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.isfinite(P).all():
            raise InputError(f"find_clashes: curve {index} has shape {P.shape}; pass (N >= 2, 3) finite points")
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
        self.polyline = (P, s)
        self.periodic = False
        self.lo, self.hi = 0.0, float(s[-1])
        self._eval = lambda u: np.stack(
            [np.interp(np.atleast_1d(u), s, P[:, i]) for i in range(3)], axis=1
        )

    def __call__(self, u):
        if self.periodic:
            u = self.lo + np.mod(np.asarray(u, float) - self.lo, self.hi - self.lo)
        else:
            u = np.clip(u, self.lo, self.hi)
        return self._eval(u)

    def sample(self, spacing: float):
        # a first coarse pass measures the length, then the parameter is sampled densely
        uc = np.linspace(self.lo, self.hi, 257)
        length = np.linalg.norm(np.diff(self(uc), axis=0), axis=1).sum()
        n = int(np.clip(np.ceil(length / spacing) * 2, 16, CLEAR_MAX_SAMPLES))
        u = np.linspace(self.lo, self.hi, n + 1)
        X = self(u)
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))]
        if self.periodic:
            u, X, s = u[:-1], X[:-1], s
        self.u, self.X, self.s, self.length = u, X, s[: len(u)], float(s[-1])
        self.du = (self.hi - self.lo) / n


def _refine(ca: _Curve, cb: _Curve, ua: float, ub: float, same: bool):
    """Closest pair near (ua, ub): bounded minimisation of the squared distance."""
    wa, wb = 3 * ca.du, 3 * cb.du

    def f(x):
        d = ca(np.array([x[0]]))[0] - cb(np.array([x[1]]))[0]
        return float(d @ d)

    bounds = [(ua - wa, ua + wa), (ub - wb, ub + wb)]
    if not ca.periodic:
        bounds[0] = (max(bounds[0][0], ca.lo), min(bounds[0][1], ca.hi))
    if not cb.periodic:
        bounds[1] = (max(bounds[1][0], cb.lo), min(bounds[1][1], cb.hi))
    res = minimize(f, x0=[ua, ub], bounds=bounds, method="L-BFGS-B", options={"ftol": 1e-14, "gtol": 1e-10})
    x = res.x if res.fun <= f([ua, ub]) else np.array([ua, ub])
    return float(x[0]), float(x[1]), float(np.sqrt(f(x)))


def _segment_pairs(P0, P1, Q0, Q1):
    """Closest points of segment pairs P0P1, Q0Q1 ((M, 3) each): their parameters s, t in [0, 1]
    and the distances. Minimises |P0 + s d1 - Q0 - t d2| over the unit square: the unclamped
    minimum of the quadratic, clamped onto an edge, then the other parameter re-optimised."""
    d1, d2, r = P1 - P0, Q1 - Q0, P0 - Q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    b = np.einsum("ij,ij->i", d1, d2)
    c = np.einsum("ij,ij->i", d1, r)
    f = np.einsum("ij,ij->i", d2, r)
    tiny = 1e-18
    det = a * e - b * b
    s = np.where(det > tiny * np.maximum(a * e, tiny), (b * f - c * e) / np.where(det > 0, det, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    t = np.where(e > tiny, (b * s + f) / np.where(e > tiny, e, 1.0), 0.0)
    a_safe = np.where(a > tiny, a, 1.0)
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s))
    s = np.where(a > tiny, s, 0.0)
    t = np.clip(t, 0.0, 1.0)
    gap = (P0 + s[:, None] * d1) - (Q0 + t[:, None] * d2)
    return s, t, np.sqrt(np.einsum("ij,ij->i", gap, gap))


def segment_distance(p0, p1, q0, q1) -> float:
    """Closest distance (mm) between the segments p0p1 and q0q1 (3-vectors)."""
    a = [np.asarray(x, float).reshape(1, 3) for x in (p0, p1, q0, q1)]
    return float(_segment_pairs(*a)[2][0])


def _refine_polylines(ca: _Curve, cb: _Curve, ua: float, ub: float, same: bool):
    """Closest pair near (ua, ub) of two polylines, exactly: every pair of their segments within
    three sample spacings of the start pair, segment to segment in closed form."""
    (P, sp), (Q, sq) = ca.polyline, cb.polyline  # type: ignore[misc]

    def near(s, u, du):
        lo = max(int(np.searchsorted(s, u - 3 * du, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(s, u + 3 * du, side="left")), len(s) - 1)
        return np.arange(lo, max(hi, lo + 1))

    ka, kb = np.meshgrid(near(sp, ua, ca.du), near(sq, ub, cb.du), indexing="ij")
    ka, kb = ka.ravel(), kb.ravel()
    if same:
        # a curve against itself: only pairs of segments apart along it (not one segment with itself)
        keep = ka != kb
        ka, kb = ka[keep], kb[keep]
        if not len(ka):
            return ua, ub, float(np.linalg.norm(ca(np.array([ua]))[0] - cb(np.array([ub]))[0]))
    s, t, d = _segment_pairs(P[ka], P[ka + 1], Q[kb], Q[kb + 1])
    m = int(np.argmin(d))
    u_a = sp[ka[m]] + s[m] * (sp[ka[m] + 1] - sp[ka[m]])
    u_b = sq[kb[m]] + t[m] * (sq[kb[m] + 1] - sq[kb[m]])
    return float(u_a), float(u_b), float(d[m])


def _arc_at(c: _Curve, u: float) -> float:
    uu = c.lo + np.mod(u - c.lo, c.hi - c.lo) if c.periodic else u
    return float(np.interp(uu, np.r_[c.u, c.hi], np.r_[c.s, c.length]))


def _passages(ca: _Curve, cb: _Curve, i: np.ndarray, j: np.ndarray, link: float) -> list[np.ndarray]:
    """Group close sample pairs into passages: connected in (s_a, s_b) within ``link`` mm."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    pts = np.c_[ca.s[i], cb.s[j]]
    tree = cKDTree(pts)
    edges = tree.query_pairs(link, p=np.inf, output_type="ndarray")
    if ca.periodic or cb.periodic:
        # join pairs across the seam of a closed curve
        for axis, c in ((0, ca), (1, cb)):
            if c.periodic:
                sh = pts.copy()
                sh[:, axis] += c.length
                extra = cKDTree(sh).query_ball_tree(tree, link, p=np.inf)
                more = [(a, b) for a, bs in enumerate(extra) for b in bs]
                if more:
                    edges = np.r_[edges.reshape(-1, 2), np.array(more)]
    n = len(pts)
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)) if len(edges) else coo_matrix((n, n))
    ncomp, lab = connected_components(g, directed=False)
    return [np.flatnonzero(lab == c) for c in range(ncomp)]


def find_clashes(curves, min_distance: float, *, self_check: bool = True) -> list:
    """Places where curves pass closer than ``min_distance`` (mm) to each other or to themselves.

    curves: a sequence of DesignCurve, build123d Edge or (N, 3) arrays. Returns one
    :class:`Clash` per passage, closest first.
    """
    if not np.isfinite(min_distance) or min_distance <= 0:
        raise InputError(f"find_clashes: min_distance={min_distance!r}; give a positive distance in mm")
    items = [_Curve(c, i) for i, c in enumerate(curves)]
    spacing = CLEAR_SAMPLE_SHARE * min_distance
    for c in items:
        c.sample(spacing)
    trees = [cKDTree(c.X) for c in items]
    radius = min_distance + spacing
    window = CLEAR_SELF_ARC * min_distance
    out: list[Clash] = []
    for ia, ca in enumerate(items):
        for ib in range(ia, len(items)):
            cb = items[ib]
            same = ia == ib
            if same and not self_check:
                continue
            pairs = trees[ia].query_ball_tree(trees[ib], radius) if not same else None
            if same:
                P = trees[ia].query_pairs(radius, output_type="ndarray")
                if len(P) == 0:
                    continue
                i, j = P[:, 0], P[:, 1]
                ds = np.abs(ca.s[i] - ca.s[j])
                if ca.periodic:
                    ds = np.minimum(ds, ca.length - ds)
                keep = ds > window
                i, j = i[keep], j[keep]
            else:
                i = np.repeat(np.arange(len(pairs)), [len(p) for p in pairs])
                j = np.concatenate([np.asarray(p, int) for p in pairs]) if len(i) else np.zeros(0, int)
            if len(i) == 0:
                continue
            d = np.linalg.norm(ca.X[i] - cb.X[j], axis=1)
            # one passage = one connected set of close pairs in (arc on a, arc on b)
            for members in _passages(ca, cb, i, j, 2.5 * spacing):
                k = members[np.argmin(d[members])]
                refine = _refine_polylines if ca.polyline is not None and cb.polyline is not None else _refine
                ua, ub, dist = refine(ca, cb, ca.u[i[k]], cb.u[j[k]], same)
                if dist >= min_distance:
                    continue
                pa = ca(np.array([ua]))[0]
                pb = cb(np.array([ub]))[0]
                sa, sb = _arc_at(ca, ua), _arc_at(cb, ub)
                out.append(
                    Clash(
                        a=ca.index, b=cb.index, name_a=ca.name, name_b=cb.name,
                        point_a=tuple(map(float, pa)), point_b=tuple(map(float, pb)),
                        u_a=ua, u_b=ub, s_a=sa, s_b=sb, distance=dist, min_distance=float(min_distance),
                    )
                )
    out.sort(key=lambda c: c.distance)
    return out


def find_clashes_by_pair(curves, need) -> list:
    """Like :func:`find_clashes`, with each pair's own distance: ``need[i][j]`` (mm) for curves
    i and j. One search runs per distinct distance and keeps its own pairs, so a passage is a
    connected stretch closer than that pair's distance: a deep approach of one pair (a welded
    node) cannot hide a shallower one of a pair with a smaller distance beside it, as one
    search with the largest distance for all would. Closest first."""
    need = np.asarray(need, float)
    out = []
    for d in sorted(set(need.ravel().tolist())):
        out += [c for c in find_clashes(curves, d) if need[c.a, c.b] == d and c.distance < d]
    out.sort(key=lambda c: c.distance)
    return out
