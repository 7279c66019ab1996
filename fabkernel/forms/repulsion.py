"""The surface by repulsion (thesis 3.1.3) and the lip a bowl is cut at (thesis 4.3.2).

A flat grid of points at ``level`` lies under the placed movement. Each grid point goes down
by the deformation depth where it lies within the deformation width of the movement's design
curves, measured in plan; the moved grid carries a B-spline surface. The thesis moves the
points by the whole depth (the ``step`` law); its 4.3.5 leaves a depth that varies for later:
here the depth may also fall off smoothly with the distance (``cosine``, ``gaussian``) and
follow the movement's own height (a body low to the ground digs deeper).

Distances are exact to the curves' polylines (a KD-tree of the segments, then the distance
to each segment that can be within reach), not to samples: a polyline of chords ``c`` long
on a curve of radius ``r`` lies within ``c^2 / 8 r`` of it (0.03 mm for 5 mm chords at
r = 100 mm), the only approximation.

The surface is a height field: a bicubic B-spline interpolating the grid, whose x and y are
the parameters themselves (poles at the Greville abscissae of the knots, which a cubic
reproduces exactly), so it passes through every grid point and ``z = f(x, y)`` everywhere.

The lip is the surface cut by the horizontal plane ``slice_below`` under the level. Its
closed loops are found on the height field (contours of a fine sampling, each point then
moved onto ``f = level - slice_below`` by Newton steps along the gradient). The largest loop
not inside another is the lip; every other loop is returned with its place, for the design
to report. No closed loop is an InputError naming what to change.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from ..errors import InputError

__all__ = ["DEPTH_LAWS", "Loop", "Repulsion", "RepulsionGrid", "depth_law", "lip_curve", "lip_loops", "plan_distances",
           "repulsion_grid", "surface_face"]

Law = Literal["step", "cosine", "gaussian"]
DEPTH_LAWS: tuple[str, ...] = ("step", "cosine", "gaussian")
#: The gaussian law's spread as a share of the deformation width; the bell is lowered and
#: rescaled so that it reaches zero at the width (no step at its edge: 1.1 % was cut off).
GAUSSIAN_SIGMA_SHARE = 1.0 / 3.0
#: The grid must resolve the deformation: at least this many spacings across its width.
MIN_SPACINGS_PER_WIDTH = 2.0
#: Contours are traced on the height field sampled this many times finer than the grid.
CONTOUR_REFINE = 4
#: Newton steps that move each contour point onto the slice level, and how near (mm) it ends.
SLICE_NEWTON_STEPS = 8
SLICE_TOL_MM = 1e-6


@dataclass(frozen=True)
class Repulsion:
    """The parameters of the surface by repulsion (mm).

    width: the deformation width, the plan distance from the curves within which the grid is
    moved; depth: how far down, at the curves; spacing: of the grid; level: of the flat grid
    (z); margin: how far the grid reaches beyond the curves' plan extent (default: the width
    and two spacings, so the deformation never reaches the grid's edge); law: how the depth
    falls off with the distance (``step``: the whole depth within the width, the thesis's;
    ``cosine``: half a cosine wave to zero at the width; ``gaussian``: a bell of spread
    GAUSSIAN_SIGMA_SHARE x width, brought to zero at the width); follow_height: 0 digs the
    same depth everywhere (the thesis), 1 digs the whole depth under the movement's lowest
    point and none under its highest, linear in the height of the nearest place on the
    curves between."""

    width: float
    depth: float
    spacing: float
    level: float = 0.0
    margin: float | None = None
    law: str = "step"
    follow_height: float = 0.0

    def __post_init__(self):
        for name in ("width", "depth", "spacing"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                raise InputError(f"repulsion {name}={v!r}: give a positive length in mm")
        if self.law not in DEPTH_LAWS:
            raise InputError(f"repulsion law={self.law!r}: use one of {', '.join(DEPTH_LAWS)}")
        if not 0.0 <= self.follow_height <= 1.0:
            raise InputError(f"repulsion follow_height={self.follow_height!r}: give a share from 0 (the thesis's "
                             "even depth) to 1 (the whole depth under the lowest point only)")
        if self.spacing * MIN_SPACINGS_PER_WIDTH > self.width:
            raise InputError(
                f"repulsion spacing {self.spacing:g} mm is coarser than the deformation width {self.width:g} mm can "
                f"resolve: use a spacing of at most {self.width / MIN_SPACINGS_PER_WIDTH:g} mm (width / "
                f"{MIN_SPACINGS_PER_WIDTH:g}) or a wider deformation")
        if self.margin is not None and (not np.isfinite(self.margin) or self.margin < 0):
            raise InputError(f"repulsion margin={self.margin!r}: give a length of 0 mm or more")

    @property
    def reach(self) -> float:
        """How far the grid reaches beyond the curves' plan extent (mm)."""
        return self.width + 2.0 * self.spacing if self.margin is None else float(self.margin)


@dataclass(frozen=True)
class RepulsionGrid:
    """The moved grid: ``z[i, j]`` at ``(x[i], y[j])``, and each grid point's plan distance to
    the nearest curve (inf beyond the width)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    distance: np.ndarray
    params: Repulsion

    @property
    def points(self) -> np.ndarray:
        """(nx * ny, 3) the grid's points, x varying slowest."""
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        return np.column_stack([X.ravel(), Y.ravel(), self.z.ravel()])


def depth_law(t: np.ndarray, law: str) -> np.ndarray:
    """The share of the depth at plan distance ``t`` (a share of the width): 1 at the curve,
    0 at and beyond the width (the step law: 1 up to the width itself)."""
    t = np.asarray(t, float)
    inside = t <= 1.0
    if law == "step":
        return np.where(inside, 1.0, 0.0)
    if law == "cosine":
        return np.where(inside, 0.5 * (1.0 + np.cos(np.pi * np.minimum(t, 1.0))), 0.0)
    if law == "gaussian":
        s = GAUSSIAN_SIGMA_SHARE
        edge = np.exp(-0.5 / (s * s))
        return np.where(inside, (np.exp(-0.5 * (np.minimum(t, 1.0) / s) ** 2) - edge) / (1.0 - edge), 0.0)
    raise InputError(f"depth law {law!r}: use one of {', '.join(DEPTH_LAWS)}")


def _segments(curves: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Every polyline's segments as (start (M, 3), end (M, 3))."""
    a, b = [], []
    for i, c in enumerate(curves):
        c = np.asarray(c, float)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) < 2 or not np.isfinite(c).all():
            raise InputError(f"repulsion curve {i}: give at least 2 finite (x, y, z) points in mm, not shape {c.shape}")
        a.append(c[:-1])
        b.append(c[1:])
    if not a:
        raise InputError("repulsion: no curves to repel the grid")
    return np.vstack(a), np.vstack(b)


def _to_segments(xy, a, b, pi, si):
    """(plan distance, z of the nearest place) of each point ``pi`` to each segment ``si``."""
    d = b[si, :2] - a[si, :2]
    dd = np.einsum("ij,ij->i", d, d)
    w = np.where(dd > 0, np.einsum("ij,ij->i", xy[pi] - a[si, :2], d) / np.where(dd > 0, dd, 1.0), 0.0)
    foot = a[si] + np.clip(w, 0.0, 1.0)[:, None] * (b[si] - a[si])
    return np.linalg.norm(xy[pi] - foot[:, :2], axis=1), foot[:, 2]


def _flat(lists) -> tuple[np.ndarray, np.ndarray]:
    counts = np.fromiter((len(p) for p in lists), dtype=np.int64, count=len(lists))
    return np.repeat(np.arange(len(lists)), counts), np.fromiter((s for p in lists for s in p), dtype=np.int64,
                                                                  count=int(counts.sum()))


def plan_distances(points_xy: np.ndarray, curves: Sequence[np.ndarray], reach: float, nearest: bool = False):
    """For each plan point, every segment of ``curves`` within plan distance ``reach`` (or,
    ``nearest``, only those that can be the nearest): (point index, distance, z of the nearest
    place on the segment), as flat arrays."""
    return _segment_distances(points_xy, *_segments(curves), reach, nearest)


def _segment_distances(points_xy, a, b, reach: float, nearest: bool):
    """:func:`plan_distances` to the segments ``a[i]`` -> ``b[i]``."""
    from scipy.spatial import cKDTree

    mid = 0.5 * (a[:, :2] + b[:, :2])
    half = float(0.5 * np.linalg.norm(b[:, :2] - a[:, :2], axis=1).max())
    tree = cKDTree(mid)
    # a segment is no nearer to a point than its middle less the longest half segment
    if nearest:
        dm, _ = tree.query(points_xy)
        sel = np.flatnonzero(dm - half <= reach)
        lists = tree.query_ball_point(points_xy[sel], dm[sel] + half)
        pi, si = _flat(lists)
        pi = sel[pi]
    else:
        pi, si = _flat(cKDTree(points_xy).query_ball_tree(tree, reach + half))
    dist, fz = _to_segments(points_xy, a, b, pi, si)
    keep = dist <= reach
    return pi[keep], dist[keep], fz[keep]


def repulsion_grid(curves: Sequence[np.ndarray], params: Repulsion) -> RepulsionGrid:
    """The grid under ``curves`` ((N, 3) polylines in mm, e.g. design curves sampled a few mm
    apart) moved down as ``params`` says. Where several places of the curves reach a grid
    point, the deepest move wins."""
    a, b = _segments(curves)
    allp = np.vstack([a, b])
    lo, hi = allp[:, :2].min(axis=0) - params.reach, allp[:, :2].max(axis=0) + params.reach
    n = np.ceil((hi - lo) / params.spacing).astype(int)
    x = lo[0] + params.spacing * np.arange(n[0] + 1)
    y = lo[1] + params.spacing * np.arange(n[1] + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    xy = np.column_stack([X.ravel(), Y.ravel()])
    # with an even depth the move falls with the distance alone: the nearest place decides
    pi, dist, fz = _segment_distances(xy, a, b, params.width, params.follow_height == 0)
    zlo, zhi = float(allp[:, 2].min()), float(allp[:, 2].max())
    gain = np.ones_like(fz)
    if params.follow_height > 0 and zhi > zlo:
        gain = 1.0 - params.follow_height * (fz - zlo) / (zhi - zlo)
    move = np.zeros(len(xy))
    np.maximum.at(move, pi, params.depth * depth_law(dist / params.width, params.law) * gain)
    near = np.full(len(xy), np.inf)
    np.minimum.at(near, pi, dist)
    shape = (len(x), len(y))
    return RepulsionGrid(x, y, (params.level - move).reshape(shape), near.reshape(shape), params)


# --- the height field -------------------------------------------------------------------------
def _height_field(grid: RepulsionGrid):
    """scipy's bicubic interpolation of the grid (a B-spline on not-a-knot knots)."""
    from scipy.interpolate import RectBivariateSpline

    return RectBivariateSpline(grid.x, grid.y, grid.z, kx=3, ky=3, s=0)


def _greville(t: np.ndarray, k: int) -> np.ndarray:
    n = len(t) - k - 1
    return np.array([t[i + 1 : i + k + 1].mean() for i in range(n)])


def surface_face(grid: RepulsionGrid):
    """The surface through the grid as one OCC face (a build123d Face on a
    ``Geom_BSplineSurface``): the height field's own knots and coefficients, with x and y
    poles at the Greville abscissae, so that the face is exactly ``z = f(x, y)``."""
    from build123d import Face
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    f = _height_field(grid)
    tx, ty, c = f.tck[0], f.tck[1], f.tck[2]
    k = 3
    gx, gy = _greville(tx, k), _greville(ty, k)
    C = np.asarray(c).reshape(len(gx), len(gy))
    poles = TColgp_Array2OfPnt(1, len(gx), 1, len(gy))
    for i, px in enumerate(gx):
        for j, py in enumerate(gy):
            poles.SetValue(i + 1, j + 1, gp_Pnt(float(px), float(py), float(C[i, j])))

    def knots(t):
        u, m = np.unique(t, return_counts=True)
        ku, mu = TColStd_Array1OfReal(1, len(u)), TColStd_Array1OfInteger(1, len(u))
        for i, (a, b) in enumerate(zip(u, m)):
            ku.SetValue(i + 1, float(a))
            mu.SetValue(i + 1, int(b))
        return ku, mu

    (ux, mx), (uy, my) = knots(tx), knots(ty)
    surface = Geom_BSplineSurface(poles, ux, uy, mx, my, k, k)
    mk = BRepBuilderAPI_MakeFace(surface, 1e-6)
    if not mk.IsDone():
        raise InputError("repulsion surface: OpenCascade refused the grid's B-spline surface; use a finer spacing")
    return Face(mk.Face())


# --- the lip -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Loop:
    """A closed loop of the slice: points (M, 3) on ``f = z`` in order, its plan area (mm^2,
    positive), its plan centroid, and whether another loop encloses it."""

    points: np.ndarray
    area: float
    centroid: tuple[float, float, float]
    inner: bool


def lip_loops(grid: RepulsionGrid, slice_below: float) -> tuple[Loop, list[Loop]]:
    """The slice of the surface ``slice_below`` mm under its level: (the lip, the other
    loops). The lip is the largest closed loop that no other encloses."""
    import contourpy
    from shapely.geometry import Polygon

    p = grid.params
    if not np.isfinite(slice_below) or slice_below <= 0:
        raise InputError(f"lip slice {slice_below!r} mm under the level: give a positive depth, less than the "
                         f"deformation depth {p.depth:g} mm (a slice at or above the level cuts nothing)")
    z = p.level - slice_below
    f = _height_field(grid)
    xs = np.linspace(grid.x[0], grid.x[-1], (len(grid.x) - 1) * CONTOUR_REFINE + 1)
    ys = np.linspace(grid.y[0], grid.y[-1], (len(grid.y) - 1) * CONTOUR_REFINE + 1)
    F = f(xs, ys)
    lines = contourpy.contour_generator(xs, ys, F.T, name="serial").lines(z)
    closed = [L for L in lines if len(L) >= 4 and np.allclose(L[0], L[-1])]
    if not closed:
        deepest = float(grid.z.min())
        raise InputError(
            f"the surface by repulsion has no closed loop {slice_below:g} mm under its level (z = {z:g} mm; the "
            f"deepest point is {p.level - deepest:g} mm down): with a deformation depth of {p.depth:g} mm and a "
            f"width of {p.width:g} mm, slice higher (a smaller slice depth), dig deeper or widen the deformation")
    loops = []
    polys = []
    for L in closed:
        P = _onto_level(f, L[:-1], z)
        poly = Polygon(P)
        polys.append(poly)
        c = poly.centroid
        loops.append((np.column_stack([P, np.full(len(P), z)]), abs(poly.area), (c.x, c.y, z)))
    inner = [any(j != i and polys[j].contains(polys[i].representative_point()) and polys[j].area > polys[i].area
                 for j in range(len(polys))) for i in range(len(polys))]
    found = [Loop(P, a, c, inn) for (P, a, c), inn in zip(loops, inner)]
    outer = [l for l in found if not l.inner]
    lip = max(outer, key=lambda l: l.area)
    return lip, [l for l in found if l is not lip]


def _onto_level(f, P: np.ndarray, z: float) -> np.ndarray:
    """Contour points moved onto f = z by Newton steps along the gradient."""
    P = np.array(P, float)
    for _ in range(SLICE_NEWTON_STEPS):
        v = f.ev(P[:, 0], P[:, 1]) - z
        if np.abs(v).max() <= SLICE_TOL_MM:
            break
        gx, gy = f.ev(P[:, 0], P[:, 1], dx=1), f.ev(P[:, 0], P[:, 1], dy=1)
        g2 = np.maximum(gx * gx + gy * gy, 1e-12)
        P -= (v / g2)[:, None] * np.column_stack([gx, gy])
    return P


#: The lip's points are handed to the fit this far apart (mm) along the loop.
LIP_POINT_SPACING_MM = 50.0


def lip_curve(lip: Loop, *, tol: float, r_min: float | None, name: str = "lip"):
    """The lip rebuilt as one periodic design curve (thesis 4.3.2: "rebuilt with less control
    points"), through the curves layer: within ``tol`` of the loop where ``r_min`` allows,
    never tighter than ``r_min`` (its FitReport says where r_min forced it off)."""
    from ..curves.fit import fit

    P = lip.points
    seg = np.linalg.norm(np.diff(np.vstack([P, P[:1]]), axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(int(np.ceil(s[-1] / LIP_POINT_SPACING_MM)), 8)
    at = np.linspace(0.0, s[-1], n, endpoint=False)
    Q = np.column_stack([np.interp(at, s, np.r_[P[:, i], P[0, i]]) for i in range(3)])
    # the loop lies on the slice's level: so does its curve, exactly
    return fit(Q, tol=tol, r_min=r_min, periodic=True, name=name).on_level(float(P[0, 2]))
