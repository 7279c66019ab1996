"""Roll bending: a tangent-continuous chain of circular arcs (biarcs) fitted to a design curve.

A roll bender (three-roll / section bender) makes arcs of any radius above the tube's limit, so
large free curves are cut into arcs of free radius, none tighter than ``r_min``.

Algorithm: the design curve is resampled by arc length with unit tangents from central
differences (periodic for closed curves). From the current point, the farthest design point is
searched (exponential then binary search) such that the *biarc* between the two points and
their tangents -- two arcs meeting tangent-continuously, equal tangent lengths -- has both
radii >= ``r_min`` and stays within ``tol`` of the design points between them both ways. The
chain is G1 by construction: each biarc starts with the tangent the last one ended with, and a
closed curve ends with its start tangent. A straight (infinite radius) arc appears only when
the two tangents and the chord are aligned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fabkernel.curves.bending import (
    CENTRELINE_SAMPLE_MM,
    DESIGN_SPACING_MM,
    _check_positive,
    _dist_arcs,
    _dist_lines,
    design_points,
    dist_to_polyline,
)
from fabkernel.errors import GeometryError, InputError
from fabkernel import tables

# --- parameters of this algorithm (the tolerances a user sets are arguments; see ----------
# --- fabkernel.tolerances for the shared ones) ---------------------------------------------
#: The fitter aims at this fraction of ``tol`` so that the exact check afterwards has margin.
BIARC_TOL_MARGIN = 0.95
#: A chord this close to the tangents (sine of the angle) makes the arc a straight line.
STRAIGHT_SINE = 1e-9
#: Design curves whose ends are closer than this (mm) are taken as closed.
CLOSED_GAP_MM = 1e-3


@dataclass(frozen=True)
class Arc:
    """One arc of a roll-bending chain. Lengths mm, angles degrees; a straight has radius inf."""

    index: int
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    tangent: tuple[float, float, float]  # unit direction at start
    radius: float
    angle_deg: float
    length: float
    centre: tuple[float, float, float] | None
    normal: tuple[float, float, float] | None  # plane normal, right hand with the travel

    @property
    def is_straight(self) -> bool:
        return math.isinf(self.radius)

    def as_dict(self) -> dict:
        c = self.centre or (math.nan,) * 3
        n = self.normal or (math.nan,) * 3
        return {
            "arc": self.index,
            "radius_mm": self.radius,
            "angle_deg": self.angle_deg,
            "arc_length_mm": self.length,
            "start_x_mm": self.start[0],
            "start_y_mm": self.start[1],
            "start_z_mm": self.start[2],
            "centre_x_mm": c[0],
            "centre_y_mm": c[1],
            "centre_z_mm": c[2],
            "normal_x": n[0],
            "normal_y": n[1],
            "normal_z": n[2],
        }

    def point(self, frac: float) -> np.ndarray:
        p0 = np.asarray(self.start)
        if self.is_straight:
            return p0 + frac * (np.asarray(self.end) - p0)
        c = np.asarray(self.centre)
        u = (p0 - c) / self.radius
        v = np.asarray(self.tangent)
        a = math.radians(self.angle_deg) * frac
        return c + self.radius * (math.cos(a) * u + math.sin(a) * v)


@dataclass(frozen=True)
class ArcChain:
    """A G1 chain of arcs; ``deviation`` is (design-to-chain, chain-to-design) max, mm."""

    arcs: tuple[Arc, ...]
    closed: bool
    r_min: float
    tol: float
    deviation: tuple[float, float]

    @property
    def length(self) -> float:
        return float(sum(a.length for a in self.arcs))

    @property
    def arcs_per_m(self) -> float:
        return len(self.arcs) / (self.length / 1000.0)

    @property
    def min_radius(self) -> float:
        return float(min(a.radius for a in self.arcs))

    def as_rows(self) -> list[dict]:
        """CSV-friendly rows, one per arc."""
        return [a.as_dict() for a in self.arcs]

    def edges(self):
        from build123d import Edge

        out = []
        for a in self.arcs:
            if a.is_straight:
                out.append(Edge.make_line(a.start, a.end))
            else:
                out.append(Edge.make_three_point_arc(a.start, tuple(a.point(0.5)), a.end))
        return out

    @property
    def wire(self):
        from build123d import Wire

        try:
            return Wire(self.edges())
        except Exception as exc:
            raise GeometryError(f"arc chain of {len(self.arcs)} arcs could not be joined into a wire: {exc}") from exc

    def sample(self, step: float = CENTRELINE_SAMPLE_MM) -> np.ndarray:
        pts = []
        for a in self.arcs:
            n = max(int(math.ceil(a.length / step)), 1)
            pts.extend(a.point(f) for f in np.linspace(0.0, 1.0, n + 1))
        return np.asarray(pts)


# =========================================================================================
# arcs and biarcs
# =========================================================================================


def _arc(p0: np.ndarray, t0: np.ndarray, p1: np.ndarray):
    """Arc from p0 with unit tangent t0 through p1: (radius, centre, u, v, phi, end tangent)."""
    c = p1 - p0
    cl2 = float(c @ c)
    along = float(c @ t0)
    perp = c - along * t0
    pn = float(np.linalg.norm(perp))
    if cl2 <= 0.0:
        return None
    if pn <= STRAIGHT_SINE * math.sqrt(cl2):
        if along <= 0:
            return None
        return (math.inf, None, None, t0, 0.0, t0)
    m = perp / pn
    r = cl2 / (2.0 * pn)
    centre = p0 + r * m
    phi = 2.0 * math.atan2(pn, along)
    ch = c / math.sqrt(cl2)
    t_end = 2.0 * float(ch @ t0) * ch - t0
    return (r, centre, -m, t0, phi, t_end / np.linalg.norm(t_end))


def _biarc(p0, t0, p1, t1):
    """Equal-tangent-length biarc from (p0, t0) to (p1, t1): list of two arcs, or None."""
    v = p1 - p0
    t = t0 + t1
    a = float(t @ t) - 4.0
    b = -2.0 * float(v @ t)
    c = float(v @ v)
    if c <= 0:
        return None
    if abs(a) < 1e-12:
        if -b <= 1e-12:
            return None
        d = c / (-b)
    else:
        disc = b * b - 4.0 * a * c
        d = (-b - math.sqrt(max(disc, 0.0))) / (2.0 * a)
    if not (d > 0 and math.isfinite(d)):
        return None
    q0 = p0 + d * t0
    q1 = p1 - d * t1
    pm = 0.5 * (q0 + q1)
    a1 = _arc(p0, t0, pm)
    if a1 is None:
        return None
    a2 = _arc(pm, a1[5], p1)
    if a2 is None:
        return None
    return [(p0, pm, a1), (pm, p1, a2)]


def _arc_len(a) -> float:
    r, _, _, _, phi, _ = a[2]
    if math.isinf(r):
        return float(np.linalg.norm(a[1] - a[0]))
    return r * phi


def _dist_to_pieces(P: np.ndarray, pieces) -> np.ndarray:
    lines = [(p, q) for p, q, a in pieces if math.isinf(a[0])]
    arcs = [(a[1], a[2], a[3], a[0], a[4]) for p, q, a in pieces if not math.isinf(a[0])]
    d = np.full(len(P), np.inf)
    if lines:
        d = np.minimum(d, _dist_lines(P, np.array([l[0] for l in lines]), np.array([l[1] for l in lines])))
    if arcs:
        C, U, V, R, PHI = (np.array(x, dtype=float) for x in zip(*arcs))
        d = np.minimum(d, _dist_arcs(P, C, U, V, R, PHI))
    return d


def _piece_samples(pieces, step: float) -> np.ndarray:
    out = []
    for p, q, a in pieces:
        r, c, u, v, phi, _ = a
        L = _arc_len((p, q, a))
        n = max(int(math.ceil(L / step)), 2)
        f = np.linspace(0, 1, n + 1)[:, None]
        if math.isinf(r):
            out.append(p + f * (q - p))
        else:
            al = f * phi
            out.append(c + r * (np.cos(al) * u + np.sin(al) * v))
    return np.vstack(out)


# =========================================================================================
# fitting
# =========================================================================================


def _tangents(D: np.ndarray, closed: bool) -> np.ndarray:
    if closed:
        T = np.roll(D, -1, axis=0) - np.roll(D, 1, axis=0)
    else:
        T = np.gradient(D, axis=0, edge_order=2)
    return T / np.maximum(np.linalg.norm(T, axis=1), 1e-300)[:, None]


def biarc_chain(
    design,
    *,
    r_min: float,
    tol: float,
    od: float | None = None,
    section=None,
    closed: bool | None = None,
) -> ArcChain:
    """Fit a G1 chain of arcs (radius >= ``r_min``) within ``tol`` (mm) of a design curve.

    ``design`` is a build123d Edge/Wire or (N,3) dense points. With ``od`` or ``section`` the
    tube is known and ``r_min`` must exceed its outside radius. ``closed=None`` detects a
    closed (periodic) design curve from its ends.
    """
    tol = _check_positive("tol", tol, "give the allowed deviation in mm, e.g. tol=5")
    r_min = _check_positive("r_min", r_min, "give the tightest roll radius in mm")
    if section is not None:
        od = tables.chs(section).od
    if od is not None:
        od = _check_positive("od", od, "give the tube's outside diameter in mm")
        if r_min <= od / 2.0:
            raise InputError(f"r_min {r_min:g} mm is not larger than the tube radius {od / 2:g} mm; use r_min > {od / 2:g}")
    if closed is None and hasattr(design, "wrapped") and hasattr(design, "is_closed"):
        closed = bool(design.is_closed)
    D = design_points(design, min(DESIGN_SPACING_MM, tol / 2.0))
    if closed is None:
        closed = bool(np.linalg.norm(D[0] - D[-1]) <= CLOSED_GAP_MM)
    if closed:
        if np.linalg.norm(D[0] - D[-1]) > max(CLOSED_GAP_MM, 2 * DESIGN_SPACING_MM):
            raise InputError(f"design curve is said to be closed but its ends are {np.linalg.norm(D[0] - D[-1]):.3f} mm apart")
        D = D[:-1]
        T = _tangents(D, True)
        D = np.vstack([D, D[:1]])
        T = np.vstack([T, T[:1]])
    else:
        T = _tangents(D, False)
    n = len(D)
    aim = tol * BIARC_TOL_MARGIN
    tree = cKDTree(D)
    h = float(np.linalg.norm(D[1] - D[0]))
    half_h2 = (h / 2.0) ** 2

    def try_span(i: int, j: int, t0: np.ndarray):
        pieces = _biarc(D[i], t0, D[j], T[j])
        if pieces is None:
            return None
        for _, _, a in pieces:
            if a[0] < r_min:
                return None
        stride = max(1, (j - i) // 600 + 1)
        P = D[i : j + 1 : stride]
        if float(_dist_to_pieces(P, pieces).max()) > aim:
            return None
        S = _piece_samples(pieces, max(h, min(tol, 4.0)))
        dd, _ = tree.query(S)
        if float(np.sqrt(np.maximum(dd * dd - half_h2, 0.0)).max()) > aim:
            return None
        return pieces

    pieces_all = []
    i = 0
    t_cur = T[0]
    while i < n - 1:
        best = None
        lo_ok = None
        hi_bad = None
        # exponential search: the first span that works, then the first that fails after it.
        # Very short spans are skipped when they fail: over a few samples the interpolation
        # noise of the points dominates the curvature of the biarc.
        step = 1
        while True:
            j = min(i + step, n - 1)
            got = try_span(i, j, t_cur)
            if got is not None:
                lo_ok, best = j, got
                if j == n - 1:
                    break
            elif lo_ok is not None or (step * h > max(4.0 * r_min, 50.0 * tol)):
                hi_bad = j
                break
            elif j == n - 1:
                hi_bad = j
                break
            step *= 2
        if lo_ok is None:
            raise GeometryError(
                f"roll-bending fit cannot follow the design curve near point {i} "
                f"({D[i].round(1).tolist()}) with r_min {r_min:g} mm within tol {tol:g} mm; "
                "smooth the design curve, use a smaller r_min or a larger tol"
            )
        if hi_bad is not None:
            a, b = lo_ok, hi_bad
            while b - a > 1:
                m = (a + b) // 2
                got = try_span(i, m, t_cur)
                if got is None:
                    b = m
                else:
                    a, best = m, got
            lo_ok = a
        pieces_all.extend(best)
        t_cur = best[-1][2][5]
        i = lo_ok

    # assemble and verify
    arcs = []
    for k, (p, q, a) in enumerate(pieces_all):
        r, c, u, v, phi, _ = a
        L = _arc_len((p, q, a))
        if L <= 1e-9:
            continue
        if math.isinf(r):
            arcs.append(Arc(len(arcs) + 1, tuple(p), tuple(q), tuple(v), math.inf, 0.0, L, None, None))
        else:
            nrm = np.cross(u, v)
            arcs.append(
                Arc(len(arcs) + 1, tuple(p), tuple(q), tuple(v), float(r), math.degrees(phi), float(L), tuple(c), tuple(nrm))
            )
    d2c = max(float(_dist_to_pieces(D[s : s + 1024], pieces_all).max()) for s in range(0, n, 1024))
    S = _piece_samples(pieces_all, CENTRELINE_SAMPLE_MM)
    c2d = float(dist_to_polyline(S, D, tree).max())
    if d2c > tol or c2d > tol:
        raise GeometryError(
            f"roll-bending chain deviates {max(d2c, c2d):.2f} mm > tol {tol:g} mm after construction; use a larger tol"
        )
    return ArcChain(tuple(arcs), bool(closed), r_min, tol, (d2c, c2d))


__all__ = ["Arc", "ArcChain", "biarc_chain"]
