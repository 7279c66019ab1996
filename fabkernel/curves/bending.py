"""Rotary-draw bending: line-arc-line centrelines fitted to a design curve, and their bend table.

A rotary-draw bender makes only two things: straights and arcs of the die's centreline radius
(CLR). :func:`line_arc_centreline` turns a design curve (a build123d Edge or dense points on it)
into such a centreline: a polyline of intersection points (IPs) whose corners are filleted with
the CLR, every straight between two bends at least a clamp length long, within ``tol_bend`` of
the design curve both ways, with few bends.

Algorithm (greedy on tangent lines, then local minimax reduction):

1. resample the design curve uniformly by arc length; tangents and principal normals by
   finite differences;
2. greedy: every straight lies on a line through a design point (a *station*, shifted about half the
   tolerance towards the centre of curvature, or not shifted) along the design's tangent there. From the
   current line, the farthest next station is taken for which the IP (the point of the current
   line closest to the station's tangent line), the CLR fillets and the straights keep all
   design points in the window within tolerance both ways, and every straight between bends at
   least a clamp long. A tight turn thus becomes one bend whose IP sits outside the curve where
   its tangent lines meet. When no next station works, it backtracks to spread-out earlier
   choices (and, at the start, to chords instead of the start tangent);
3. reduce (optional, ``reduce=True``): try deleting every bend, smallest first, moving its
   neighbouring IPs (Nelder-Mead on their coordinates, minimising the largest local deviation
   with penalties for short straights); keep the deletions that stay within tolerance;
4. verify the finished centreline against the design both ways (design to centreline exactly,
   centreline to design on 2 mm samples); where it is off, insert an IP and repeat.

The bend table (:class:`BendTable`) gives per bend the LRA triple: length of straight before it,
rotation (plane change about the straight, signed, degrees) and bend angle; plus the cut length
with grip and tail allowances. :meth:`BendTable.to_ips` turns LRA back into IP coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from fabkernel.curves.bend_table import BendRow, BendTable
from fabkernel.errors import GeometryError, InputError
from fabkernel import tables

# --- tolerances (the lead will move these to fabkernel.tolerances) -------------------------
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
    """Dense points along a build123d Edge or Wire, about ``spacing`` apart."""
    from OCP.BRepAdaptor import BRepAdaptor_CompCurve, BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_AbscissaPoint, GCPnts_UniformAbscissa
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
    ua = GCPnts_UniformAbscissa(ad, n)
    if not ua.IsDone():
        raise GeometryError("could not sample the design curve uniformly; rebuild it as one B-spline edge")
    pts = []
    for i in range(1, ua.NbPoints() + 1):
        p = ad.Value(ua.Parameter(i))
        pts.append((p.X(), p.Y(), p.Z()))
    return np.asarray(pts, dtype=float)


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


# =========================================================================================
# public result types
# =========================================================================================


@dataclass(frozen=True)
class Bend:
    """One bend of a line-arc centreline. Lengths mm, angles degrees."""

    index: int
    ip: tuple[float, float, float]
    angle_deg: float
    radius: float
    tangent_length: float
    arc_length: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    centre: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class Deviation:
    """Largest distance (mm) design-to-centreline and centreline-to-design."""

    design_to_centreline: float
    centreline_to_design: float

    @property
    def max(self) -> float:
        return max(self.design_to_centreline, self.centreline_to_design)


@dataclass(frozen=True)
class Centreline:
    """A tangent-continuous line-arc-line centreline: IPs filleted at one CLR."""

    ips: np.ndarray  # (M,3): start, IP1..IPn, end
    clr: float
    clamp: float
    od: float | None
    section: tables.CHS | None
    bends: tuple[Bend, ...]
    straights: tuple[float, ...]  # len(bends)+1 straight lengths
    deviation: Deviation | None = None
    _fillet: _Fillet | None = field(default=None, repr=False, compare=False)

    @property
    def length(self) -> float:
        """Developed centreline length (mm)."""
        return float(sum(self.straights) + sum(b.arc_length for b in self.bends))

    @property
    def n_bends(self) -> int:
        return len(self.bends)

    @property
    def bends_per_m(self) -> float:
        return self.n_bends / (self.length / 1000.0)

    @property
    def min_inner_straight(self) -> float:
        """Shortest straight between two bends (inf with fewer than 2 bends)."""
        inner = self.straights[1:-1]
        return float(min(inner)) if inner else math.inf

    def edges(self):
        """The centreline as build123d Edges: lines and circular arcs, in order."""
        from build123d import Edge

        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        out = []
        for k in range(len(f.d)):
            a, b = f.line_a[k], f.line_b[k]
            if np.linalg.norm(b - a) > 1e-9:
                out.append(Edge.make_line(tuple(a), tuple(b)))
            if k < len(f.theta):
                th = f.theta[k]
                c = f.centre[k]
                mid = c + self.clr * (math.cos(th / 2) * f.u[k] + math.sin(th / 2) * f.v[k])
                out.append(Edge.make_three_point_arc(tuple(f.t_in[k]), tuple(mid), tuple(f.t_out[k])))
        return out

    @property
    def wire(self):
        """The centreline as one build123d Wire (G1: lines tangent to arcs)."""
        from build123d import Wire

        try:
            return Wire(self.edges())
        except Exception as exc:  # OCC refuses to connect the edges
            raise GeometryError(f"line-arc centreline with {self.n_bends} bends could not be joined into a wire: {exc}") from exc

    def sample(self, step: float = CENTRELINE_SAMPLE_MM) -> np.ndarray:
        """Points along the centreline about ``step`` apart."""
        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        return _fillet_samples(f, step)

    def bend_table(self, *, grip: float | None = None, tail: float | None = None) -> BendTable:
        """The LRA bend table. Default allowances: grip = 2 x OD, tail = 1 x OD (0 without OD)."""
        od = self.od or 0.0
        grip = GRIP_FACTOR * od if grip is None else float(grip)
        tail = TAIL_FACTOR * od if tail is None else float(tail)
        if not (math.isfinite(grip) and grip >= 0 and math.isfinite(tail) and tail >= 0):
            raise InputError(f"grip {grip!r} and tail {tail!r} allowances must be >= 0 mm")
        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        rows = []
        n_prev = None
        for i, b in enumerate(self.bends):
            d = f.d[i]
            n = np.asarray(b.normal)
            if n_prev is None:
                rot = 0.0
            else:
                rot = math.degrees(math.atan2(np.dot(np.cross(n_prev, n), d), np.dot(n_prev, n)))
            n_prev = n
            rows.append(
                BendRow(i + 1, self.straights[i], rot, b.angle_deg, self.clr, b.arc_length, *b.ip)
            )
        if self.bends:
            first_normal = tuple(self.bends[0].normal)
        else:
            first_normal = tuple(_any_perp(f.d[0]))
        return BendTable(
            tuple(rows),
            self.straights[-1],
            self.clr,
            grip,
            tail,
            tuple(self.ips[0]),
            tuple(self.ips[-1]),
            tuple(f.d[0]),
            first_normal,
        )


def _any_perp(d: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    p = np.cross(d, a)
    return p / np.linalg.norm(p)


def _resolve_die(od, section, clr, clamp) -> tuple[float, float, float, tables.CHS | None]:
    sec = None
    if section is not None:
        sec = tables.chs(section)
        if od is not None and abs(float(od) - sec.od) > 1e-9:
            raise InputError(f"od {od!r} disagrees with section {sec.name}; give one of them")
        od = sec.od
    if od is None:
        raise InputError("give the tube: od=<mm> or section='42.4x3.2'")
    od = _check_positive("od", od, "give the tube's outside diameter in mm")
    if clr is None:
        clr = tables.DEFAULT_CLR_FACTOR * od
    else:
        clr = _check_positive("clr", clr, "give the die's centreline radius in mm")
        clr = tables.check_clr(od, clr)
    if clamp is None:
        clamp = tables.CLAMP_FACTOR * od
    else:
        clamp = float(clamp)
        if not math.isfinite(clamp) or clamp < 0:
            raise InputError(f"clamp = {clamp!r} must be >= 0 mm; give the clamp die length")
    if clr <= od / 2.0:
        raise InputError(f"clr {clr:g} mm is not larger than the tube radius {od / 2:g} mm; use a larger die")
    return od, clr, clamp, sec


def centreline_from_ips(
    ips, *, clr: float, clamp: float = 0.0, od: float | None = None, section=None, design=None
) -> Centreline:
    """The line-arc centreline of a given IP polyline [start, IP1, ..., end], filleted at ``clr``.

    Raises :class:`GeometryError` when a fillet does not fit (a straight would be negative, or a
    bend >= 180°). Straights shorter than ``clamp`` are allowed here (see
    :attr:`Centreline.min_inner_straight`); the fitter never makes them. With ``design`` the
    deviation both ways is measured.
    """
    ips = np.asarray(ips, dtype=float)
    if ips.ndim != 2 or ips.shape[1] != 3 or len(ips) < 2 or not np.all(np.isfinite(ips)):
        raise InputError(f"IPs must be a finite (M>=2, 3) array, got shape {ips.shape}")
    sec = tables.chs(section) if section is not None else None
    if sec is not None:
        od = sec.od
    clr = _check_positive("clr", clr, "give the die's centreline radius in mm")
    # drop vertices that do not bend
    keep = [0]
    for i in range(1, len(ips) - 1):
        a, b, c = ips[keep[-1]], ips[i], ips[i + 1]
        u, w = b - a, c - b
        if np.linalg.norm(u) < 1e-9:
            continue
        cosang = np.dot(u, w) / max(np.linalg.norm(u) * np.linalg.norm(w), 1e-300)
        if math.degrees(math.acos(min(1.0, max(-1.0, cosang)))) >= MIN_BEND_DEG:
            keep.append(i)
    keep.append(len(ips) - 1)
    ips = ips[keep]
    f = _fillet(ips, clr)
    if np.any(f.seg < 1e-9):
        raise GeometryError("two IPs coincide; remove the duplicate")
    if np.any(np.degrees(f.theta) > MAX_BEND_DEG):
        k = int(np.argmax(f.theta))
        raise GeometryError(f"bend {k + 1} of {math.degrees(f.theta[k]):.1f}° is too sharp for one draw; split it")
    if np.any(f.straights < -1e-9):
        k = int(np.argmin(f.straights))
        raise GeometryError(
            f"fillets of CLR {clr:g} mm overlap on straight {k} ({f.straights[k]:.1f} mm); "
            "use a smaller CLR or IPs farther apart"
        )
    bends = []
    for i in range(len(f.theta)):
        n = np.cross(f.d[i], f.d[i + 1])
        n /= np.linalg.norm(n)
        bends.append(
            Bend(
                i + 1,
                tuple(ips[i + 1]),
                math.degrees(f.theta[i]),
                clr,
                float(f.t[i]),
                float(clr * f.theta[i]),
                tuple(f.t_in[i]),
                tuple(f.t_out[i]),
                tuple(f.centre[i]),
                tuple(n),
            )
        )
    cl = Centreline(ips, clr, float(clamp), od, sec, tuple(bends), tuple(float(s) for s in np.maximum(f.straights, 0.0)), None, f)
    if design is not None:
        D = design_points(design) if hasattr(design, "wrapped") else np.asarray(design, float)
        object.__setattr__(cl, "deviation", measure_deviation(D, cl))
    return cl


def measure_deviation(D: np.ndarray, cl: Centreline, step: float = CENTRELINE_SAMPLE_MM) -> Deviation:
    """Deviation both ways between dense design points D and a centreline.

    Design-to-centreline is exact (point to every line and arc); centreline-to-design uses
    centreline samples ``step`` apart against the design polyline.
    """
    f = cl._fillet if cl._fillet is not None else _fillet(cl.ips, cl.clr)
    d2c = 0.0
    for i in range(0, len(D), 512):
        d2c = max(d2c, float(_fillet_dist(D[i : i + 512], f).max()))
    S = _fillet_samples(f, step)
    c2d = float(dist_to_polyline(S, D).max())
    return Deviation(d2c, c2d)


# =========================================================================================
# the fitter
# =========================================================================================


def _tangent_frames(D: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit tangents, unit principal normals and curvature of uniformly spaced points D."""
    h = float(np.linalg.norm(D[1] - D[0]))
    T = np.gradient(D, axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1), 1e-300)[:, None]
    dT = np.gradient(T, axis=0) / max(h, 1e-300)
    # smooth the curvature vector a little: second differences of 2 mm samples are noisy
    w = max(1, int(round(10.0 / max(h, 1e-9))))
    if len(D) > 2 * w + 1:
        ker = np.ones(2 * w + 1) / (2 * w + 1)
        dT = np.column_stack([np.convolve(np.pad(dT[:, j], w, mode="edge"), ker, mode="valid") for j in range(3)])
    dT -= np.einsum("ij,ij->i", dT, T)[:, None] * T
    kappa = np.linalg.norm(dT, axis=1)
    Nrm = dT / np.maximum(kappa, 1e-300)[:, None]
    return T, Nrm, kappa


def _closest_on_first(pa, da, pb, db):
    """Point of line (pa, da) closest to line (pb, db), or None if they are parallel."""
    b = float(da @ db)
    den = 1.0 - b * b
    if den < 1e-10:
        return None
    w = pa - pb
    d, e = float(da @ w), float(db @ w)
    return pa + ((b * e - d) / den) * da


class _Greedy:
    """Tangent-station greedy: every straight lies on a (slightly shifted) tangent line of the design.

    Station s_k gives the line l_k through D[s_k] + shift * N[s_k] along T[s_k]; IP_k is where
    l_(k-1) and l_k (nearly) meet. From each state the farthest next station is taken whose
    local centreline stays within tolerance with every straight long enough.
    """

    def __init__(self, D, r, clamp, tol, aim):
        self.D, self.r, self.clamp, self.tol, self.aim = D, r, clamp, tol, aim
        self.h = float(np.linalg.norm(D[1] - D[0]))
        self.T, self.N, self.kappa = _tangent_frames(D)
        self.tree = cKDTree(D)
        self.step = max(1, int(round(min(tol / 2.0, 5.0) / max(self.h, 1e-9))))
        self.stride = max(1, int(round(min(tol / 3.0, 3.0) / max(self.h, 1e-9))))
        self.half_h2 = (self.h / 2.0) ** 2
        self.g_line = np.linspace(0.0, 1.0, 9)[:, None, None]
        self.g_arc = np.linspace(0.0, 1.0, 9)[None, :]

    def line(self, s: int, shift_frac: float):
        k = self.kappa[s]
        shift = shift_frac * self.aim * min(1.0, k * 10.0 * self.r)
        return self.D[s] + shift * self.N[s], self.T[s]

    def _check(self, sub: np.ndarray, a: int, b: int, need: np.ndarray, segs: np.ndarray, bends: np.ndarray):
        """(ok, dev) for the sub polyline against design points a..b."""
        f = _fillet(sub, self.r)
        if np.any(f.seg < 1e-9) or (len(f.theta) and np.degrees(f.theta).max() > MAX_BEND_DEG):
            return False, math.inf
        if np.any(f.straights[segs] < need - 1e-9):
            return False, math.inf
        stride = max(self.stride, (b - a) // 400 + 1)
        P = self.D[a : b + 1 : stride]
        dev = float(_fillet_dist(P, f).max()) if len(P) else 0.0
        if dev > self.aim:
            return False, dev
        A, B = f.line_a[segs], f.line_b[segs]
        samp = [(A[None] + self.g_line * (B - A)[None]).reshape(-1, 3)]
        if len(bends):
            al = f.theta[bends][:, None] * self.g_arc
            c, u, v = f.centre[bends], f.u[bends], f.v[bends]
            samp.append((c[:, None, :] + self.r * (np.cos(al)[..., None] * u[:, None, :] + np.sin(al)[..., None] * v[:, None, :])).reshape(-1, 3))
        dd, _ = self.tree.query(np.vstack(samp))
        dev = max(dev, float(np.sqrt(np.maximum(dd * dd - self.half_h2, 0.0)).max()))
        return dev <= self.aim, dev

    def run(self, budget: int) -> list[np.ndarray]:
        """IPs [start, IP1, ..., end]; the first straight leaves along the start tangent, or
        along a chord from the start (10-80 mm long) if no centreline follows the tangent."""
        D = self.D
        dirs = [self.T[0].copy()]
        for mm in START_CHORDS_MM:
            j = min(int(round(mm / max(self.h, 1e-9))), len(D) - 1)
            v = D[j] - D[0]
            if j > 0 and np.linalg.norm(v) > 0:
                dirs.append(v / np.linalg.norm(v))
        for k, d0 in enumerate(dirs):
            try:
                return self._run(budget if k == 0 else max(budget // 2, 20), d0)
            except GeometryError:
                if k == len(dirs) - 1:
                    raise
        raise AssertionError("unreachable")

    def _run(self, budget: int, d0: np.ndarray) -> list[np.ndarray]:
        D = self.D
        ips = [D[0].copy()]
        stations = [0]
        lines = [(D[0].copy(), d0)]
        options: list[list] = [[]]  # untried alternatives for each chosen station
        while True:
            budget -= 1
            if budget < 0:
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm found no centreline within "
                    f"tol {self.tol:g} mm (stuck near design point {stations[-1]}); use a larger tol_bend, a smaller "
                    "CLR/clamp or a smoother design curve"
                )
            if self._can_finish(ips, stations):
                return ips + [D[-1].copy()]
            cands = self._candidates(ips, stations, lines)
            if cands:
                best = cands.pop()
                ips.append(best[1])
                stations.append(best[0])
                lines.append(best[2])
                # keep spread-out alternatives for backtracking (near-identical ones fail alike)
                alts = []
                span = best[0] - stations[-2]
                for frac in BACKTRACK_FRACTIONS:
                    lim = stations[-2] + frac * span
                    pick = [c for c in cands if c[0] <= lim]
                    if pick and all(pick[-1][0] != a[0] for a in alts):
                        alts.append(pick[-1])
                options.append(alts)
                continue
            # backtrack to the latest state that still has alternatives
            while len(ips) > 1 and not options[-1]:
                ips.pop()
                stations.pop()
                lines.pop()
                options.pop()
            if len(ips) == 1 and not options[-1]:
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm cannot follow the design within "
                    f"tol {self.tol:g} mm from its start; use a larger tol_bend, a smaller CLR/clamp or a smoother curve"
                )
            alt = options[-1].pop()
            ips[-1], stations[-1], lines[-1] = alt[1], alt[0], alt[2]

    def _sub(self, ips, extra):
        pts = ips[-3:] + extra
        return np.asarray(pts), len(ips[-3:])

    def _can_finish(self, ips, stations) -> bool:
        n = len(self.D)
        k = len(ips) - 1
        sub, m = self._sub(ips, [self.D[-1]])
        a = stations[k - 1] if k >= 1 else 0
        # segments of sub: last two straights (k-1 and k) -- or all when short
        K = len(sub) - 1
        segs = np.arange(max(K - 2, 0), K)
        need = np.array([0.0 if (j == K - 1 or k - (K - 1 - j) == 0) else self.clamp for j in segs])
        bends = np.arange(max(K - 3, 0), K - 1)
        ok, _ = self._check(sub, a, n - 1, need, segs, bends)
        return ok

    def _candidates(self, ips, stations, lines) -> list:
        """Feasible next stations as (station, IP, line), nearest first (the best is last)."""
        D, n = self.D, len(self.D)
        k = len(ips) - 1
        s_k = stations[k]
        pk, dk = lines[k]
        a = stations[k - 1] if k >= 1 else 0
        out = []
        worst_run = 0
        start = s_k + self.step
        for s in range(start, n - 1, self.step):
            cos = float(dk @ self.T[s])
            if cos > math.cos(math.radians(MIN_BEND_DEG * 4)):
                continue
            if cos < math.cos(math.radians(MAX_BEND_DEG)):
                break
            found = False
            for frac in (0.5, 0.0):
                pl, dl = self.line(s, frac)
                meet = _closest_on_first(pk, dk, pl, dl)
                if meet is None:
                    continue
                ip = meet  # on the current line, so straight k lies on it exactly
                if (ip - ips[-1]) @ dk <= 0:
                    continue
                # the next line runs from the IP through the (shifted) station point
                to = pl - ip
                if np.linalg.norm(to) > 0.25 * self.r and float(to @ dl) > 0:
                    dl = to / np.linalg.norm(to)
                # end point on the new line beyond the IP, past the station
                ahead = max(float((D[s] - ip) @ dl), 0.0)
                f_t = self.r * math.tan(min(math.acos(max(-1.0, min(1.0, cos))), math.radians(179.0)) / 2.0)
                ahead = max(float((D[s] - ip) @ dl), 0.0)
                E = ip + dl * (max(ahead, f_t) + 1.0)
                sub, m = self._sub(ips, [ip, E])
                K = len(sub) - 1
                # segments to check: straight k-1 (if it has a bend on both sides) and straight k
                segs = np.arange(max(K - 3, 0), K - 1)
                need = np.array([0.0 if (k - (K - 2 - sg) == 0) else self.clamp for sg in segs])
                bends = np.arange(max(K - 4, 0), K - 1)
                ok, dev = self._check(sub, a, s, need, segs, bends)
                if ok:
                    out.append((s, ip, (ip, dl)))
                    found = True
                    break
            if found:
                worst_run = 0
            else:
                worst_run += 1
                run_mm = worst_run * self.step * self.h
                if (out and run_mm > max(4 * self.r, 300.0)) or run_mm > max(8 * self.r, 800.0):
                    break
        return out


class _Fitter:
    """State of the line-arc fit: IPs, their anchor indices on the design, per-point deviation."""

    def __init__(self, D: np.ndarray, r: float, clamp: float, tol: float, ips: list):
        self.D = D
        self.r = r
        self.clamp = clamp
        self.tol = tol
        self.aim = tol * TOL_MARGIN
        self.h = float(np.linalg.norm(D[1] - D[0]))
        self.tree = cKDTree(D)
        self.stride = max(1, int(round(min(tol / 2.0, 4.0) / max(self.h, 1e-9))))
        self.ips = [np.asarray(p, float).copy() for p in ips]
        _, near = self.tree.query(np.asarray(self.ips))
        anc = [0]
        for j in near[1:-1]:
            anc.append(min(max(int(j), anc[-1] + 1), len(D) - 2))
        anc.append(len(D) - 1)
        self.anc = anc
        self.dev = np.zeros(len(D))
        self.update_dev(0, len(self.ips) - 1)

    @property
    def n(self) -> int:
        return len(self.ips)

    # local evaluation -------------------------------------------------------------------
    def update_dev(self, i0: int, i1: int) -> None:
        """Recompute the deviation of design points from anchor i0-1 to anchor i1+1."""
        lo, hi = max(i0 - 3, 0), min(i1 + 3, self.n - 1)
        f = _fillet(np.asarray(self.ips[lo : hi + 1]), self.r)
        a, b = self.anc[max(i0 - 1, 0)], self.anc[min(i1 + 1, self.n - 1)]
        for s in range(a, b + 1, 1024):
            e = min(s + 1024, b + 1)
            self.dev[s:e] = _fillet_dist(self.D[s:e], f)

    def evaluator(self, i0: int, i1: int, ips: list | None = None):
        """f(x) -> (objective, deviation, violation) when IPs i0..i1 take coordinates x.

        Measures design points from anchor i0-1 to anchor i1+1 (decimated) against the local
        centreline, centreline samples of the straights and arcs next to the moved IPs against
        the design, and the clamp / end straight and bend-angle constraints of those segments.
        """
        ips = self.ips if ips is None else ips
        n = len(ips)
        lo, hi = max(i0 - 2, 0), min(i1 + 2, n - 1)
        a, b = self.anc[max(i0 - 1, 0)], self.anc[min(i1 + 1, n - 1)]
        stride = max(self.stride, (b - a) // OPT_MAX_POINTS + 1)
        P = self.D[a : b + 1 : stride]
        base = np.asarray(ips[lo : hi + 1], dtype=float)
        segs = np.arange(max(i0 - 1, 0) - lo, min(i1, n - 2) - lo + 1)  # segments touching moved IPs
        need = np.where((segs + lo == 0) | (segs + lo == n - 2), 0.0, self.clamp)
        bends = np.array([j - lo - 1 for j in range(max(i0 - 1, 1), min(i1 + 1, n - 2) + 1)], dtype=int)
        half_h2 = (self.h / 2.0) ** 2
        r, aim, tree = self.r, self.aim, self.tree
        g_line = np.linspace(0.0, 1.0, 9)[:, None, None]
        g_arc = np.linspace(0.0, 1.0, 7)[None, :]
        max_deg = MAX_BEND_DEG

        def fun(x):
            pts = base.copy()
            if x is not None and len(x):
                pts[i0 - lo : i1 - lo + 1] = np.asarray(x).reshape(-1, 3)
            f = _fillet(pts, r)
            viol = float(np.maximum(need - f.straights[segs], 0.0).sum())
            if len(f.theta):
                viol += float(np.maximum(np.degrees(f.theta) - max_deg, 0.0).sum()) * 10.0
            dev = float(_fillet_dist(P, f).max()) if len(P) else 0.0
            # centreline -> design on the moved part
            A, B = f.line_a[segs], f.line_b[segs]
            samp = [(A[None] + g_line * (B - A)[None]).reshape(-1, 3)]
            if len(bends):
                al = f.theta[bends][:, None] * g_arc  # (nb, 7)
                c, u, v = f.centre[bends], f.u[bends], f.v[bends]
                arc = c[:, None, :] + r * (np.cos(al)[..., None] * u[:, None, :] + np.sin(al)[..., None] * v[:, None, :])
                samp.append(arc.reshape(-1, 3))
            dd, _ = tree.query(np.vstack(samp))
            dev = max(dev, float(np.sqrt(np.maximum(dd * dd - half_h2, 0.0)).max()))
            return dev + max(0.0, dev - aim) * 4.0 + 20.0 * viol, dev, viol

        return fun

    def optimise(self, movable: list[int], maxfev: int = 300) -> tuple[float, float]:
        """Move IPs ``movable`` (consecutive, interior) to minimise the local objective."""
        movable = [i for i in movable if 0 < i < self.n - 1]
        if not movable:
            fun = self.evaluator(1, 0)
            return fun(None)[1:]
        i0, i1 = movable[0], movable[-1]
        fun = self.evaluator(i0, i1)
        x0 = np.concatenate([self.ips[i] for i in movable])
        f0 = fun(x0)
        step = max(self.tol, 1.0) * 1.5
        simplex = np.vstack([x0] + [x0 + step * e for e in np.eye(len(x0))])
        res = minimize(
            lambda x: fun(x)[0],
            x0,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "maxfev": maxfev * len(movable), "xatol": 0.05, "fatol": 0.02},
        )
        x = res.x if res.fun < f0[0] else x0
        for j, i in enumerate(movable):
            self.ips[i] = x[3 * j : 3 * j + 3].copy()
        self.fix_anchors(movable)
        return fun(x)[1:]

    def fix_anchors(self, movable: list[int]) -> None:
        for i in movable:
            a, b = self.anc[i - 1], self.anc[i + 1]
            if b - a < 2:
                continue
            seg = self.D[a + 1 : b]
            self.anc[i] = a + 1 + int(np.argmin(np.linalg.norm(seg - self.ips[i], axis=1)))

    def local_cost(self, i0: int, i1: int) -> tuple[float, float]:
        """(deviation, violation) around IPs i0..i1 as they stand."""
        return self.evaluator(max(i0, 1), min(i1, self.n - 2))(None)[1:]

    # edits ------------------------------------------------------------------------------
    def _snapshot(self):
        return [p.copy() for p in self.ips], list(self.anc)

    def _restore(self, snap):
        self.ips, self.anc = [p.copy() for p in snap[0]], list(snap[1])

    def try_delete(self, i: int, *, need_ok: bool) -> bool:
        """Delete IP i and re-optimise its neighbours.

        With ``need_ok`` the result must be within aim and without violations; otherwise it
        must merely not be worse (less violation, deviation within aim or not increased).
        """
        if not 0 < i < self.n - 1:
            return False
        snap = self._snapshot()
        dev0, viol0 = self.local_cost(i - 1, i + 1)
        del self.ips[i]
        del self.anc[i]
        dev1, viol1 = self.optimise([i - 1, i])
        # judge on the same neighbourhood, one IP wider
        dev1, viol1 = self.local_cost(i - 2, i + 1)
        if need_ok:
            ok = dev1 <= self.aim and viol1 <= 1e-6
        else:
            ok = viol1 < viol0 - 1e-6 and (dev1 <= self.aim or dev1 <= dev0 + 1e-9)
        if ok:
            self.update_dev(max(i - 2, 0), min(i + 1, self.n - 1))
            return True
        self._restore(snap)
        return False

    def insert(self, w: int) -> bool:
        """Add an IP at design point w (or next to it) and optimise it with its neighbours."""
        if w in self.anc:
            j = self.anc.index(w)
            left = w - self.anc[j - 1] if j > 0 else -1
            right = self.anc[j + 1] - w if j < self.n - 1 else -1
            w = w - left // 2 if left >= right else w + right // 2
        k = int(np.searchsorted(self.anc, w)) - 1
        k = min(max(k, 0), self.n - 2)
        if not self.anc[k] < w < self.anc[k + 1]:
            return False
        self.ips.insert(k + 1, self.D[w].copy())
        self.anc.insert(k + 1, w)
        i = k + 1
        dev, viol = self.optimise([i])
        if dev > self.aim or viol > 1e-6:
            self.optimise([i - 1, i, i + 1])
        self.update_dev(max(i - 2, 0), min(i + 2, self.n - 1))
        return True

    def violating_segments(self) -> list[int]:
        f = _fillet(np.asarray(self.ips), self.r)
        bad = []
        for k in range(len(f.seg)):
            real_end = k == 0 or k == len(f.seg) - 1
            need = 0.0 if real_end else self.clamp
            if f.straights[k] < need - 1e-6:
                bad.append(k)
            elif k < len(f.theta) and math.degrees(f.theta[k]) > MAX_BEND_DEG:
                bad.append(k)
        return bad

    # phases -----------------------------------------------------------------------------
    def repair(self, budget: int) -> None:
        """Remove clamp / fit violations by deleting IPs next to them (or moving them)."""
        stuck: set[int] = set()
        while budget > 0:
            bad = [k for k in self.violating_segments() if k not in stuck]
            if not bad:
                return
            budget -= 1
            k = bad[0]
            f = _fillet(np.asarray(self.ips), self.r)
            cands = [i for i in (k, k + 1) if 0 < i < self.n - 1]
            cands.sort(key=lambda i: f.theta[i - 1])
            if any(self.try_delete(i, need_ok=False) for i in cands):
                stuck.clear()
                continue
            dev, viol = self.optimise([i for i in (k - 1, k, k + 1, k + 2) if 0 < i < self.n - 1])
            self.update_dev(max(k - 2, 0), min(k + 3, self.n - 1))
            if viol > 1e-6:
                stuck.add(k)

    def reduce(self) -> None:
        """Delete bends, smallest angle first, while everything stays within tolerance."""
        failed: set[tuple] = set()
        while True:
            f = _fillet(np.asarray(self.ips), self.r)
            if not len(f.theta):
                return
            progress = False
            for j in np.argsort(f.theta):
                i = int(j) + 1
                key = tuple(np.round(self.ips[i], 3))
                if key in failed:
                    continue
                if self.try_delete(i, need_ok=True):
                    progress = True
                    break
                failed.add(key)
            if not progress:
                return

    def refine(self, budget: int) -> int:
        """Insert IPs where the design is farther than aim from the centreline."""
        while True:
            w = int(np.argmax(self.dev))
            if self.dev[w] <= self.aim:
                return budget
            if budget <= 0 or not self.insert(w):
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm cannot reach tol {self.tol:g} mm "
                    f"near design point {w} (deviation {self.dev[w]:.1f} mm); use a larger tol_bend, a smaller "
                    "CLR/clamp or a smoother design curve"
                )
            budget -= 1


def line_arc_centreline(
    design,
    *,
    od: float | None = None,
    section=None,
    clr: float | None = None,
    clamp: float | None = None,
    tol_bend: float,
    reduce: bool = True,
) -> Centreline:
    """Fit a rotary-draw centreline (lines and arcs of radius ``clr``) to a design curve.

    ``design``: build123d Edge/Wire or (N,3) dense points (mm). Give the tube as ``od`` (mm) or
    ``section`` (``"42.4x3.2"`` or a :class:`~fabkernel.tables.CHS`). ``clr`` defaults to 3 x OD
    and must be one of the dies of :func:`fabkernel.tables.allowed_clrs`; ``clamp`` (shortest
    straight between bends) defaults to 2 x OD. The result is within ``tol_bend`` (mm) of the
    design curve both ways, verified after construction; otherwise :class:`GeometryError`.
    """
    tol = _check_positive("tol_bend", tol_bend, "give the allowed deviation in mm, e.g. tol_bend=10")
    od, clr, clamp, sec = _resolve_die(od, section, clr, clamp)
    D = design_points(design, min(DESIGN_SPACING_MM, tol / 2.0))
    greedy = _Greedy(D, clr, clamp, tol, tol * TOL_MARGIN)
    length = float(np.linalg.norm(np.diff(D, axis=0), axis=1).sum())
    ips = greedy.run(budget=int(10 * length / max(clamp, 0.5 * clr)) + 200)
    fit = _Fitter(D, clr, clamp, tol, ips=ips)
    budget = 4 * fit.n + 50
    fit.repair(budget)
    if reduce:
        fit.reduce()
    for _ in range(10):
        fit.refine(budget)
        fit.repair(budget)
        bad = fit.violating_segments()
        if bad:
            k = bad[0]
            raise GeometryError(
                f"line-arc fit cannot keep straight {k} at least clamp {clamp:g} mm long with CLR {clr:g} mm "
                f"within tol {tol:g} mm (near design point {fit.anc[k]}); use a larger tol_bend, a smaller CLR or clamp, "
                "or a smoother design curve"
            )
        cl = centreline_from_ips(np.asarray(fit.ips), clr=clr, clamp=clamp, od=od, section=sec)
        f = cl._fillet
        fit.dev = np.concatenate([_fillet_dist(D[i : i + 1024], f) for i in range(0, len(D), 1024)])
        S = _fillet_samples(f, CENTRELINE_SAMPLE_MM)
        c2d = dist_to_polyline(S, D, fit.tree)
        d2c = float(fit.dev.max())
        if d2c <= tol and float(c2d.max()) <= tol:
            object.__setattr__(cl, "deviation", Deviation(d2c, float(c2d.max())))
            return cl
        if float(c2d.max()) > tol:
            _, w = fit.tree.query(S[int(np.argmax(c2d))])
            fit.dev[int(w)] = max(fit.dev[int(w)], 2 * tol)
    raise GeometryError(
        f"line-arc centreline could not be verified within tol {tol:g} mm; use a larger tol_bend or a smaller CLR"
    )


__all__ = [
    "Bend",
    "BendRow",
    "BendTable",
    "Centreline",
    "Deviation",
    "centreline_from_ips",
    "design_points",
    "line_arc_centreline",
    "measure_deviation",
]
