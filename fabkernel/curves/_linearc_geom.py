"""Line-arc geometry for rotary-draw centrelines: design-curve sampling, tolerances, vectorised
distances to lines and arcs, and the filleted IP polyline (private to :mod:`fabkernel.curves.bending`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fabkernel.errors import GeometryError, InputError


# --- parameters of this algorithm (the tolerances a user sets are arguments; see ----------
# --- fabkernel.tolerances for the shared ones) ---------------------------------------------
#: Design curves are resampled at this spacing at most: fine enough that chord sag on a curve
#: of 100 mm radius (1e-3 mm) is far below any bending tolerance.
DESIGN_SPACING_MM = 2.0
#: Centreline-to-design deviation is measured on centreline samples this far apart.
CENTRELINE_SAMPLE_MM = 2.0
#: The fitter aims at this fraction of ``tol_bend`` so that the exact check afterwards has margin.
TOL_MARGIN = 0.92
#: Bends smaller than this (degrees) are not bends: the polyline vertex is dropped.
MIN_BEND_DEG = 0.05
#: A bend of more than this (degrees) cannot be drawn in one stroke on a rotary-draw bender.
MAX_BEND_DEG = 179.0
#: The optimiser's objective looks at no more than this many design points per window: enough
#: to see a bend (windows span a few hundred mm) while keeping one evaluation cheap.
OPT_MAX_POINTS = 120
#: When the greedy line-arc fit gets stuck it retries earlier bends at these fractions of the
#: chosen straight (spread out: neighbouring choices fail for the same reason).
BACKTRACK_FRACTIONS = (0.3, 0.55, 0.8)
#: If the greedy fit cannot start along the design's start tangent it tries chords this long.
START_CHORDS_MM = (10.0, 20.0, 40.0, 80.0)
#: Fewest points a design curve must have (the brief: fewer than 4 is not a curve).
MIN_POINTS = 4
#: Length below which a design curve counts as zero length (mm).
MIN_LENGTH_MM = 1e-6

#: Default grip allowance (mm per OD): the clamp die must hold the tube before the first bend.
GRIP_FACTOR = 2.0
#: Default tail allowance (mm per OD): saw cut and squaring of the far end.
TAIL_FACTOR = 1.0


# =========================================================================================
# design-curve input
# =========================================================================================


def _edge_points(shape, spacing: float) -> np.ndarray:
    """Dense points along a build123d Edge or Wire, on average ``spacing`` apart, no two
    neighbours more than ``2 * spacing`` apart.

    Samples uniformly in the curve parameter (cheap: one evaluation per point) and doubles the
    number of samples until the longest chord is short enough; :func:`design_points` then
    resamples the polyline uniformly by arc length. (An exact uniform-abscissa sampling costs
    an arc-length integration per point: seconds on a 10 m B-spline.)
    """
    from OCP.BRepAdaptor import BRepAdaptor_CompCurve, BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_AbscissaPoint
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_WIRE

    occ = shape.wrapped
    if occ.ShapeType() == TopAbs_EDGE:
        ad = BRepAdaptor_Curve(occ)
    elif occ.ShapeType() == TopAbs_WIRE:
        ad = BRepAdaptor_CompCurve(occ)
    else:
        raise InputError(f"design curve {shape!r} is neither an Edge nor a Wire")
    length = GCPnts_AbscissaPoint.Length_s(ad)
    if not math.isfinite(length) or length <= MIN_LENGTH_MM:
        raise InputError(f"design curve has length {length!r} mm; give a curve of positive length")
    n = max(int(math.ceil(length / spacing)) + 1, 64)
    u0, u1 = ad.FirstParameter(), ad.LastParameter()
    for _ in range(EDGE_SAMPLE_DOUBLINGS):
        pts = []
        for u in np.linspace(u0, u1, n):
            p = ad.Value(float(u))
            pts.append((p.X(), p.Y(), p.Z()))
        pts = np.asarray(pts, dtype=float)
        if float(np.linalg.norm(np.diff(pts, axis=0), axis=1).max()) <= 2.0 * spacing:
            return pts
        n = 2 * n - 1
    raise GeometryError("could not sample the design curve evenly; rebuild it as one B-spline edge with a regular parametrisation")


#: Parameter-uniform edge sampling doubles its samples at most this often (see :func:`_edge_points`).
EDGE_SAMPLE_DOUBLINGS = 8


def design_points(design, spacing: float = DESIGN_SPACING_MM) -> np.ndarray:
    """The design curve as (N,3) points uniformly ``spacing`` apart (or closer).

    ``design`` is a build123d Edge / Wire or an (N,3) array of dense points on the curve.
    Raises :class:`InputError` on fewer than 4 points, NaN or infinite values, or zero length.
    """
    if hasattr(design, "wrapped"):
        pts = _edge_points(design, spacing / 4.0)
    else:
        try:
            pts = np.asarray(design, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"design curve must be an Edge or (N,3) points, got {type(design).__name__}") from None
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"design points have shape {pts.shape}; give an (N,3) array of mm")
        if len(pts) < MIN_POINTS:
            raise InputError(f"design curve has {len(pts)} points; give at least {MIN_POINTS}")
        if not np.all(np.isfinite(pts)):
            bad = int(np.argwhere(~np.isfinite(pts).all(axis=1))[0, 0])
            raise InputError(f"design point {bad} is {pts[bad].tolist()} (NaN or inf); clean the curve first")
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    pts = pts[keep]
    seg = seg[keep[1:]]
    length = float(seg.sum())
    if length <= MIN_LENGTH_MM:
        raise InputError(f"design curve has zero length ({length:g} mm); give points that move")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(math.ceil(length / spacing)) + 1, MIN_POINTS)
    su = np.linspace(0.0, length, n)
    return np.column_stack([np.interp(su, s, pts[:, k]) for k in range(3)])


def _check_positive(name: str, value, hint: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r} is not a number; {hint}") from None
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name} = {value!r} must be a positive number of mm; {hint}")
    return v


# =========================================================================================
# distances to lines and arcs (vectorised)
# =========================================================================================


def _dist_lines(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(n,) distance from each point of P to the nearest of the segments A[k]-B[k]."""
    if len(A) == 0:
        return np.full(len(P), np.inf)
    AB = B - A
    L2 = np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-300)
    Q = P[:, None, :] - A[None, :, :]
    t = np.clip(np.einsum("nkj,kj->nk", Q, AB) / L2, 0.0, 1.0)
    D = Q - t[..., None] * AB[None]
    return np.sqrt(np.einsum("nkj,nkj->nk", D, D).min(axis=1))


def _dist_arcs(P, C, U, V, r, phi) -> np.ndarray:
    """(n,) distance from each point of P to the nearest arc C + r(cos a U + sin a V), a in [0, phi]."""
    if len(C) == 0:
        return np.full(len(P), np.inf)
    Q = P[:, None, :] - C[None]
    x = np.einsum("nkj,kj->nk", Q, U)
    y = np.einsum("nkj,kj->nk", Q, V)
    q2 = np.einsum("nkj,nkj->nk", Q, Q)
    rho = np.sqrt(x * x + y * y)
    z2 = np.maximum(q2 - rho * rho, 0.0)
    ang = np.mod(np.arctan2(y, x), 2 * np.pi)
    d_in = np.sqrt(z2 + (rho - r[None]) ** 2)
    S = C + r[:, None] * U
    E = C + r[:, None] * (np.cos(phi)[:, None] * U + np.sin(phi)[:, None] * V)
    dS = np.linalg.norm(P[:, None, :] - S[None], axis=2)
    dE = np.linalg.norm(P[:, None, :] - E[None], axis=2)
    d = np.where(ang <= phi[None], d_in, np.minimum(dS, dE))
    return d.min(axis=1)


def dist_to_polyline(Q: np.ndarray, D: np.ndarray, tree: cKDTree | None = None, k: int = 4) -> np.ndarray:
    """(n,) distance from points Q to the dense polyline D (nearest-vertex neighbourhood search)."""
    tree = tree or cKDTree(D)
    k = min(k, len(D))
    _, idx = tree.query(Q, k=k)
    idx = np.atleast_2d(idx.reshape(len(Q), -1))
    best = np.full(len(Q), np.inf)
    for col in range(idx.shape[1]):
        i = idx[:, col]
        for j0 in (i - 1, i):
            j0 = np.clip(j0, 0, len(D) - 2)
            a, b = D[j0], D[j0 + 1]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", Q - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
            best = np.minimum(best, np.linalg.norm(Q - (a + t[:, None] * ab), axis=1))
    return best


# =========================================================================================
# filleted polyline geometry
# =========================================================================================


@dataclass
class _Fillet:
    """Geometry of the polyline ``ips`` with every interior corner filleted at radius ``r``."""

    ips: np.ndarray
    r: float
    d: np.ndarray  # (K,3) unit direction of segment k (ips[k] -> ips[k+1])
    seg: np.ndarray  # (K,) segment lengths
    theta: np.ndarray  # (K-1,) bend angle at ips[1..K-1], radians
    t: np.ndarray  # (K-1,) tangent length r tan(theta/2)
    t_in: np.ndarray  # (K-1,3) arc start
    t_out: np.ndarray  # (K-1,3) arc end
    centre: np.ndarray  # (K-1,3)
    u: np.ndarray  # (K-1,3) unit centre->arc start
    v: np.ndarray  # (K-1,3) unit travel direction at arc start
    straights: np.ndarray  # (K,) straight lengths between tangent points (may be < 0 if not fitting)
    line_a: np.ndarray
    line_b: np.ndarray


def _fillet(ips: np.ndarray, r: float) -> _Fillet:
    ips = np.asarray(ips, dtype=float)
    vec = np.diff(ips, axis=0)
    seg = np.linalg.norm(vec, axis=1)
    d = vec / np.maximum(seg, 1e-300)[:, None]
    din, dout = d[:-1], d[1:]
    cos = np.clip(np.einsum("ij,ij->i", din, dout), -1.0, 1.0)
    theta = np.arccos(cos)
    t = r * np.tan(np.minimum(theta, math.radians(179.9)) / 2.0)
    mid = ips[1:-1]
    t_in = mid - t[:, None] * din
    t_out = mid + t[:, None] * dout
    perp = dout - cos[:, None] * din
    pn = np.linalg.norm(perp, axis=1)
    u_dir = perp / np.maximum(pn, 1e-300)[:, None]
    centre = t_in + r * u_dir
    u = -u_dir
    v = din
    tt = np.concatenate([[0.0], t, [0.0]])
    straights = seg - tt[:-1] - tt[1:]
    starts = np.vstack([ips[:1], t_out])
    ends = np.vstack([t_in, ips[-1:]])
    return _Fillet(ips, r, d, seg, theta, t, t_in, t_out, centre, u, v, straights, starts, ends)


def _fillet_dist(P: np.ndarray, f: _Fillet) -> np.ndarray:
    dl = _dist_lines(P, f.line_a, f.line_b)
    if len(f.theta):
        da = _dist_arcs(P, f.centre, f.u, f.v, np.full(len(f.theta), f.r), f.theta)
        return np.minimum(dl, da)
    return dl


def _fillet_samples(f: _Fillet, step: float) -> np.ndarray:
    out = []
    for k in range(len(f.d)):
        a, b = f.line_a[k], f.line_b[k]
        n = max(int(math.ceil(np.linalg.norm(b - a) / step)), 1)
        out.append(a + np.linspace(0, 1, n + 1)[:, None] * (b - a))
        if k < len(f.theta):
            th = f.theta[k]
            n = max(int(math.ceil(f.r * th / step)), 1)
            al = np.linspace(0, th, n + 1)
            out.append(f.centre[k] + f.r * (np.cos(al)[:, None] * f.u[k] + np.sin(al)[:, None] * f.v[k]))
    return np.vstack(out)
