"""Fit cleaned motion trajectories with exact, bendable B-spline design curves.

:func:`fit` turns an (N, 3) polyline in mm into a :class:`DesignCurve`: ONE
``Geom_BSplineCurve`` wrapped in a build123d ``Edge``, plus a :class:`FitReport`.

Algorithm (all numerics in numpy/scipy, OCC only stores the result):

1. Chord-length parameter ``u`` (mm), so ``|c''|`` is about the curvature.
2. Least-squares B-spline with adaptive knots: start coarse, solve, correct the point
   parameters by projection, and halve every knot span holding a point farther than ``tol``;
   repeat until every point is within ``tol``. Few poles, where the movement needs them.
3. ``r_min``: if the certificate finds a knot span tighter than ``r_min``, the movement is
   rounded geometrically (:mod:`fabkernel.curves._pursuit`): a walker whose heading turns no
   faster than 1 / r_min follows the cleaned points, starts tight turns early enough to round
   them on their inside, and is back on the movement soon after. Its path, averaged so the
   curvature ramps, is fitted within ``tol / 2`` on even knots ``r_min / 4`` apart. Where the
   movement is gentler than ``r_min`` the path stays within ``tol / 2`` of it, so the points
   there keep ``tol``; the rest is reported as :class:`ForcedStretch` es. Should the spline
   still overshoot the radius, the walk is repeated with a wider radius; a local smoothing
   penalty is the last resort.
4. Both guarantees are verified on the final curve: deviation by projecting every point
   (the parametric residual is an upper bound on the distance), radius by the polynomial
   certificate (Bernstein bounds, no sampling gap) plus dense sampling for the reported value.
   If ``r_min`` cannot be reached, :class:`~fabkernel.errors.GeometryError` names the curve,
   the place and the radius reached.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
from scipy.sparse.linalg import spsolve

from fabkernel.curves import _pursuit, _rmin
from fabkernel.curves._bspline import _Spline, _to_edge
from fabkernel.errors import GeometryError, InputError

# --- parameters of this algorithm (the tolerances a user sets are arguments; see ----------
# --- fabkernel.tolerances for the shared ones) ---------------------------------------------
#: Two points closer than this (mm) count as one place: lengths below it are "zero".
FIT_ZERO_LENGTH_MM = 1e-9
#: Closed input whose last point is within this distance (mm) of the first repeats the first.
FIT_CLOSE_REPEAT_MM = 1e-6
#: Always-on bending penalty per knot span, lambda = FIT_RIDGE * width^3, a smoothing length
#: of about 0.2 span widths: keeps spans with few points from wiggling between them, and
#: shrinks with the span, so knot insertion can always reach tol (verified afterwards).
FIT_RIDGE = 0.2**4
#: Rounds of knot halving. Each round halves at least the worst span; 400 rounds cover
#: 1000-point recordings; more means the data cannot be met (GeometryError).
FIT_MAX_KNOT_ROUNDS = 400
#: Newton steps of parameter correction (projection of the points on the curve) per round.
FIT_PARAM_STEPS = 2
#: Per round, only spans whose worst error is at least this share of the worst are halved:
#: a knot fixes its neighbours too, so halving everything at once wastes about 30 % of poles.
FIT_INSERT_SHARE = 0.7
#: Initial interior knot spacing in data points; the adaptive loop refines. Measured over the
#: 82 shared curves at tol 1 mm: 12 points gave 0.60 of OCC's poles, 6 gives 0.56 (and is
#: faster: fewer rounds of halving); 4 gives no fewer.
FIT_INITIAL_POINTS_PER_SPAN = 6
#: Rounds of local r_min smoothing before giving up with a GeometryError.
FIT_MAX_RMIN_ROUNDS = 120
#: First smoothing length of a local rounding, as a share of r_min: the smallest rounding
#: that can matter; the loop lengthens it by FIT_ROUND_GROWTH per round while r_min fails.
FIT_ROUND_SIGMA0 = 0.1
FIT_ROUND_GROWTH = 1.3
#: Beyond the rounded stretch the smoothing length falls off with this slope (mm per mm),
#: slow enough that the stiff stretch blends into the free fit without a kink.
FIT_ROUND_SLOPE = 0.5
#: Penalty weight lambda = FIT_BEAM_FACTOR * rho * sigma^4 (rho = points per mm): the
#: equivalent kernel of a cubic smoothing spline has a width of about (lambda/rho)^(1/4)*sqrt2.
FIT_BEAM_FACTOR = 0.25
#: A rounding longer than this share of the whole curve is no longer local: give up.
FIT_ROUND_SIGMA_CAP = 1.0
#: Forced stretches separated by at most this many points within tol are reported as one.
FIT_STRETCH_GAP = 2
#: The curve follows the rounded path within this share of tol: wherever the path stays
#: within the rest of tol of a point (the movement gentler than r_min), the point keeps tol.
FIT_ROUND_KEEP = 0.5
#: Spacing of the rounded path's samples used as fit targets, as a share of r_min.
FIT_ROUND_TARGET_STEP = 0.05
#: A point's foot on the rounded path is searched this far (share of r_min, along the path)
#: around the first path position whose own foot reaches it, and its projection on the final
#: curve as far around its target's parameter: in a keyhole round a hairpin the walker's own
#: foot runs ahead of it by a few r_min.
FIT_ROUND_FOOT_WINDOW = 8.0
#: A rounded path farther than this many r_min from a point has not rounded a turn, it has
#: lost the movement (a loop much smaller than r_min): GeometryError.
FIT_ROUND_LOST = 3.0
#: Radius margins the rounding walks with, in turn, until the fitted spline keeps r_min.
FIT_ROUND_MARGINS = (1.05, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0)
#: Knot spacing of the fit to the rounded targets, as a share of r_min.
FIT_ROUND_SPAN = 0.25
#: Spacing (share of r_min) of the curve samples a point's projection starts from; Newton
#: steps then move at most this far.
FIT_ROUND_PROJECT_STEP = 0.01
#: The smoothing loop aims this much above r_min so the final certificate passes with margin.
FIT_RMIN_MARGIN = 1.01


# --- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForcedStretch:
    """A stretch where ``r_min`` forced the curve farther than ``tol`` from the points."""

    first: int  #: index of the first point farther than tol
    last: int  #: index of the last one (inclusive)
    s_start: float  #: arc length along the curve (mm) at the first point's foot
    s_end: float  #: ... at the last point's foot
    max_dev: float  #: largest point-to-curve distance in the stretch (mm)

    @property
    def index_range(self) -> tuple[int, int]:
        return (self.first, self.last)

    @property
    def arc_range(self) -> tuple[float, float]:
        return (self.s_start, self.s_end)


@dataclass(frozen=True)
class FitReport:
    """What the fit achieved, measured on the final curve."""

    name: str
    poles: int
    max_dev: float  #: max distance points -> curve (mm)
    p95_dev: float  #: 95th percentile of the same distances (mm)
    min_radius: float  #: smallest radius of curvature along the curve (mm), inf for a line
    forced: tuple[ForcedStretch, ...]
    tol: float
    r_min: float | None
    length: float = 0.0  #: arc length of the curve (mm)

    @property
    def ok(self) -> bool:
        """Every point within tol and (if asked) the radius at least r_min: nothing forced."""
        r_ok = self.r_min is None or self.min_radius >= self.r_min
        return r_ok and self.max_dev <= self.tol and not self.forced

    def __str__(self) -> str:
        rad = "line" if not np.isfinite(self.min_radius) else f"{self.min_radius:.1f} mm"
        rmin = "" if self.r_min is None else f" (r_min {self.r_min:g})"
        s = (
            f"{self.name}: {self.poles} poles, dev max {self.max_dev:.3f} / p95 "
            f"{self.p95_dev:.3f} mm (tol {self.tol:g}), min radius {rad}{rmin}"
        )
        if self.forced:
            worst = max(f.max_dev for f in self.forced)
            s += f", {len(self.forced)} forced stretch(es) up to {worst:.1f} mm"
        return s


@dataclass(frozen=True)
class DesignCurve:
    """An exact design curve: one B-spline edge and the report of how it fits the data."""

    edge: object  # build123d.Edge
    report: FitReport
    _spline: "_Spline" = field(repr=False, compare=False, default=None)

    @property
    def degree(self) -> int:
        return self._spline.k

    @property
    def periodic(self) -> bool:
        return self._spline.periodic

    @property
    def poles(self) -> np.ndarray:
        """(m, 3) control points as stored in the Geom_BSplineCurve."""
        return self._spline.P.copy()

    @property
    def knots(self) -> np.ndarray:
        """Distinct knots as stored in the Geom_BSplineCurve (mults: ends k+1, else 1)."""
        return self._spline.breaks.copy()

    @property
    def domain(self) -> tuple[float, float]:
        return (float(self._spline.breaks[0]), float(self._spline.breaks[-1]))

    def sample(self, n: int) -> np.ndarray:
        """(n, 3) points evenly spaced in the curve parameter (about arc length).

        A periodic curve is sampled on [start, end): the first point is not repeated.
        """
        n = int(n)
        if n < 2:
            raise InputError(f"sample: n={n}; ask for at least 2 points")
        a, b = self.domain
        u = np.linspace(a, b, n, endpoint=not self.periodic)
        return self._spline(u)

    def derivative(self, u: np.ndarray, nu: int = 1) -> np.ndarray:
        """Derivative of order ``nu`` at parameters ``u``."""
        return self._spline(np.asarray(u, float), nu)

    def translated(self, offset) -> "DesignCurve":
        """The same curve moved by ``offset`` (mm): its poles moved, so it is exact, and its
        report holds (the movement it fits is taken to move with it)."""
        v = np.asarray(offset, float).reshape(3)
        if not np.isfinite(v).all():
            raise InputError(f"translated: offset {offset!r} must be three finite numbers of mm")
        sp = self._spline.with_poles(self._spline.P + v)
        return DesignCurve(_to_edge(sp, self.report.name), self.report, sp)


# --- input checks ----------------------------------------------------------------------------
def _check_inputs(points, tol, r_min, degree, name, tube_radius):
    try:
        P = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"fit {name!r}: points are not numbers ({exc}); pass an (N, 3) array in mm") from None
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"fit {name!r}: points have shape {P.shape}; pass an (N, 3) array in mm")
    if len(P) < 4:
        raise InputError(f"fit {name!r}: {len(P)} points; pass at least 4")
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"fit {name!r}: point {i} is {P[i].tolist()} ({int(bad.sum())} non-finite points); "
            "fill or drop the gaps before fitting"
        )
    if not isinstance(tol, (int, float, np.floating, np.integer)) or not np.isfinite(tol) or tol <= 0:
        raise InputError(f"fit {name!r}: tol={tol!r}; give a positive deviation in mm, e.g. 1.0")
    if r_min is not None:
        if not isinstance(r_min, (int, float, np.floating, np.integer)) or not np.isfinite(r_min) or r_min <= 0:
            raise InputError(f"fit {name!r}: r_min={r_min!r}; give a positive bend radius in mm or None")
        if tube_radius is not None and r_min <= tube_radius:
            raise InputError(
                f"fit {name!r}: r_min={r_min:g} mm is not larger than the tube radius {tube_radius:g} mm; "
                "the tube would fold on itself: raise r_min (tube shops ask about 3 x OD)"
            )
    if tube_radius is not None and (not np.isfinite(tube_radius) or tube_radius <= 0):
        raise InputError(f"fit {name!r}: tube_radius={tube_radius!r}; give a positive radius in mm or None")
    if not isinstance(degree, (int, np.integer)) or not 2 <= degree <= 5:
        raise InputError(f"fit {name!r}: degree={degree!r}; use an integer from 2 to 5 (3 is usual)")
    return P


# --- the fit ---------------------------------------------------------------------------------
class _Problem:
    """Data, parameters and penalty weights of one fit."""

    def __init__(self, P: np.ndarray, k: int, periodic: bool, tol: float):
        self.X = P  # the points fitted, and what deviations are measured against
        self.k = k
        self.periodic = periodic
        self.tol = tol
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        if periodic:
            seg = np.r_[seg, np.linalg.norm(P[0] - P[-1])]
        self.length = float(seg.sum())
        # chord length; a tiny floor keeps the parameter strictly increasing at standstills
        floor = max(self.length, 1.0) * 1e-9
        seg = np.maximum(seg, floor)
        self.u = np.r_[0.0, np.cumsum(seg)[: len(P) - 1]]
        self.U = float(seg.sum())  # parameter domain [0, U]
        gap = seg if periodic else np.r_[seg, seg[-1]]
        self.du_max = 0.5 * np.minimum(gap[: len(P)], np.roll(gap, 1)[: len(P)] if periodic else np.r_[seg[0], seg][: len(P)])
        self.h = self.U / len(P)  # mean spacing: the scale of the ridge penalty

    def initial_breaks(self) -> np.ndarray:
        n_spans = max(1, len(self.X) // FIT_INITIAL_POINTS_PER_SPAN)
        if self.periodic:
            n_spans = max(n_spans, self.k + 1)
        return np.linspace(0.0, self.U, n_spans + 1)

    def solve(self, sp: _Spline, u: np.ndarray, lam: np.ndarray) -> _Spline:
        """Least squares + per-span bending penalty ``lam`` (mm^3 per span)."""
        A = sp.design(u)
        # Gauss-Legendre on each span, exact for |B''|^2 of the degree
        g, gw = np.polynomial.legendre.leggauss(max(self.k - 1, 1))
        b = sp.breaks
        hs = np.diff(b)
        uq = (b[:-1, None] + 0.5 * hs[:, None] * (g[None, :] + 1.0)).ravel()
        wq = (0.5 * hs[:, None] * gw[None, :]).ravel()
        lam_tot = lam + FIT_RIDGE * hs**3  # smoothing length ~ RIDGE^(1/4) * span width
        wq = wq * np.repeat(lam_tot, len(g))
        D2 = sp.design_d2(uq)
        G = D2.T @ sps.diags(wq) @ D2
        N = (A.T @ A + G).tocsc()
        rhs = A.T @ self.X
        try:
            Pl = spsolve(N, rhs)
        except Exception as exc:  # pragma: no cover - SuperLU failures are rare
            raise GeometryError(f"least-squares system failed ({exc})") from None
        Pl = np.asarray(Pl).reshape(-1, 3)
        if not np.isfinite(Pl).all():
            raise GeometryError("least-squares system is singular")
        return sp.with_poles(Pl)

    def correct(self, sp: _Spline, u: np.ndarray, steps: int = FIT_PARAM_STEPS) -> np.ndarray:
        """Newton steps projecting each point on the curve near its current parameter."""
        X = self.X
        for _ in range(steps):
            c = sp(u)
            d1 = sp(u, 1)
            d2 = sp(u, 2)
            r = c - X
            g = np.einsum("ij,ij->i", r, d1)
            H = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", r, d2)
            H = np.where(H > 1e-12, H, np.einsum("ij,ij->i", d1, d1) + 1e-12)
            du = -g / H
            # stay within the point's own stretch of the movement: half the data spacing
            du = np.clip(du, -self.du_max, self.du_max)
            un = sp.wrap(u + du)
            better = np.linalg.norm(sp(un) - X, axis=1) <= np.linalg.norm(r, axis=1)
            u = np.where(better, un, u)
        return u

    def residual(self, sp: _Spline, u: np.ndarray) -> np.ndarray:
        return np.linalg.norm(sp(u) - self.X, axis=1)


def _insert_knots(sp: _Spline, spans: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Halve the given spans; children inherit the span's penalty weight."""
    b = sp.breaks
    spans = np.unique(spans)
    mids = 0.5 * (b[spans] + b[spans + 1])
    nb = np.sort(np.r_[b, mids])
    nl = np.repeat(lam, np.where(np.isin(np.arange(len(lam)), spans), 2, 1))
    return nb, nl


def _fit_tol(pb: _Problem, sp: _Spline, u: np.ndarray, lam: np.ndarray, frozen: np.ndarray | None = None):
    """Adaptive knot insertion until every point (outside ``frozen`` spans) is within tol.

    Each round: least squares, parameter correction, least squares again; then the spans
    holding a point beyond tol are halved, the worst first.
    """
    for _ in range(FIT_MAX_KNOT_ROUNDS):
        sp = pb.solve(sp, u, lam)
        u = pb.correct(sp, u)
        sp = pb.solve(sp, u, lam)
        res = pb.residual(sp, u)
        bad = res > pb.tol
        if frozen is not None:
            bad &= ~frozen[sp.span_of(u)]
        if not bad.any():
            return sp, u, lam
        spans = sp.span_of(u[bad])
        # worst spans first: a span whose error is far below the worst often gets fixed by
        # the knots inserted next to it
        worst = np.zeros(len(sp.breaks) - 1)
        np.maximum.at(worst, spans, res[bad])
        spans = np.flatnonzero(worst >= max(pb.tol, FIT_INSERT_SHARE * worst.max()))
        spans = spans[np.diff(sp.breaks)[spans] > 1e-6 * pb.h]
        if len(spans) == 0:
            break
        nb, lam = _insert_knots(sp, spans, lam)
        if frozen is not None:
            frozen = np.repeat(frozen, np.where(np.isin(np.arange(len(frozen)), np.unique(spans)), 2, 1))
        sp = _Spline(nb, pb.k, pb.periodic)
    if sp.P is None:
        sp = pb.solve(sp, u, lam)
    return sp, u, lam


def _grow(mask: np.ndarray, n: int, periodic: bool) -> np.ndarray:
    out = mask.copy()
    for _ in range(n):
        left = np.roll(out, 1)
        right = np.roll(out, -1)
        if not periodic:
            left[0] = False
            right[-1] = False
        out = out | left | right
    return out


def _arc_length_table(sp: _Spline, per_span: int = 16) -> tuple[np.ndarray, np.ndarray]:
    b = sp.breaks
    s = np.linspace(0, 1, per_span + 1)[:-1]
    uu = np.r_[(b[:-1, None] + np.diff(b)[:, None] * s[None, :]).ravel(), b[-1]]
    # Simpson-like: midpoint speeds integrated with fine steps
    mid = 0.5 * (uu[1:] + uu[:-1])
    g, w = np.polynomial.legendre.leggauss(3)
    du = np.diff(uu)
    sp_q = np.zeros(len(mid))
    for gi, wi in zip(g, w):
        sp_q += wi * np.linalg.norm(sp(mid + 0.5 * du * gi, 1), axis=1)
    seg = 0.5 * du * sp_q
    return uu, np.r_[0.0, np.cumsum(seg)]


def _deviations(pb: _Problem, sp: _Spline, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the curve near its own parameter (projection, >= true dist)."""
    u = pb.correct(sp, u, steps=4)
    return pb.residual(sp, u), u


def _forced_stretches(dev, u, tol, sp, table) -> tuple[ForcedStretch, ...]:
    over = dev > tol
    if not over.any():
        return ()
    uu, ss = table
    out = []
    idx = np.flatnonzero(over)
    # runs of indices; a point or two back within tol does not end a stretch
    cuts = np.flatnonzero(np.diff(idx) > FIT_STRETCH_GAP + 1)
    starts = np.r_[idx[0], idx[cuts + 1]]
    ends = np.r_[idx[cuts], idx[-1]]
    for a, b in zip(starts, ends):
        s0, s1 = np.interp([u[a], u[b]], uu, ss)
        out.append(ForcedStretch(int(a), int(b), float(s0), float(s1), float(dev[a : b + 1].max())))
    return tuple(out)


def fit(
    points,
    *,
    tol: float,
    r_min: float | None = None,
    periodic: bool = False,
    degree: int = 3,
    name: str = "curve",
    tube_radius: float | None = None,
) -> DesignCurve:
    """Fit an exact B-spline design curve to cleaned trajectory points.

    points: (N, 3) mm, N >= 4. tol: max distance points -> curve (mm), guaranteed except in
    the reported forced stretches. r_min: min radius of curvature (mm), guaranteed along the
    whole curve (GeometryError otherwise). periodic: the points go round a closed loop; the
    result is a truly periodic B-spline. tube_radius: if given, r_min must exceed it.
    """
    P = _check_inputs(points, tol, r_min, degree, name, tube_radius)
    tol = float(tol)
    if periodic and np.linalg.norm(P[-1] - P[0]) <= FIT_CLOSE_REPEAT_MM:
        P = P[:-1]
        if len(P) < 4:
            raise InputError(f"fit {name!r}: {len(P)} distinct points on the loop; pass at least 4")
    extent = np.ptp(P, axis=0).max()
    if extent <= FIT_ZERO_LENGTH_MM:
        raise InputError(f"fit {name!r}: all {len(P)} points coincide at {P[0].tolist()}; a curve needs a movement")
    pb = _Problem(P, degree, periodic, tol)

    sp = _Spline(pb.initial_breaks(), degree, periodic)
    lam = np.zeros(len(sp.breaks) - 1)
    sp, u, lam = _fit_tol(pb, sp, pb.u.copy(), lam)

    if r_min is not None and _rmin.violations(sp, float(r_min)).any():
        # the movement turns tighter than r_min: round those turns geometrically, then fit
        # the rounded path
        sp, u = _fit_rounded(pb, float(r_min), name)

    dev, u = _deviations(pb, sp, u)
    if r_min is None and dev.max() > tol:
        # the projection never increases a residual, so this means the knot loop gave up
        i = int(dev.argmax())
        raise GeometryError(
            f"fit {name!r}: point {i} stays {dev[i]:.3g} mm from the curve (tol {tol:g}); "
            "the data has a jump: clean it or raise tol"
        )
    rad = _rmin.min_radius(sp)
    if r_min is not None:
        cert = _rmin.violations(sp, r_min)
        if cert.any():
            j = int(np.flatnonzero(cert)[0])
            raise GeometryError(_rmin_message(name, sp, pb, u, j, r_min))
    table = _arc_length_table(sp)
    forced = _forced_stretches(dev, u, tol, sp, table) if r_min is not None else ()
    report = FitReport(
        name=name,
        poles=int(len(sp.P)),
        max_dev=float(dev.max()),
        p95_dev=float(np.percentile(dev, 95)),
        min_radius=float(rad[0]),
        forced=forced,
        tol=tol,
        r_min=None if r_min is None else float(r_min),
        length=float(table[1][-1]),
    )
    edge = _to_edge(sp, name)
    return DesignCurve(edge=edge, report=report, _spline=sp)


def _fit_rounded(pb: _Problem, r_min: float, name: str) -> tuple[_Spline, np.ndarray]:
    """Fit the rounded path; walk again with a wider radius while the spline's own overshoot
    still breaks r_min, and smooth locally only as the last resort."""
    for margin in FIT_ROUND_MARGINS:
        pt, idx, e = _rounded_problem(pb, r_min, margin)
        far = e > FIT_ROUND_LOST * r_min
        if far.any() or len(pt.X) < pt.k + 1:
            i = int(np.flatnonzero(far)[0]) if far.any() else 0
            s_i = float(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pb.X, axis=0), axis=1))][i])
            raise GeometryError(
                f"fit {name!r}: no curve with a radius of at least r_min {r_min:g} mm stays near the "
                f"movement: it is {e[i]:.0f} mm away at point {i}, arc length {s_i:.0f} mm "
                f"(xyz {np.round(pb.X[i], 1).tolist()}); the movement turns within a space smaller "
                "than the bend radius: lower r_min"
            )
        # even knots, short against r_min: a least-squares cubic then follows the rounded
        # path's curvature closely (an adaptive tol fit does not: a 0.5 mm wiggle on a 30 mm
        # span alone can halve the radius); the knot loop refines where the path needs it
        n_spans = max(int(np.ceil(pt.U / (FIT_ROUND_SPAN * r_min))), pt.k + 1 if pt.periodic else 1)
        sp = _Spline(np.linspace(0.0, pt.U, n_spans + 1), pt.k, pt.periodic)
        lam = np.zeros(n_spans)
        sp, ut, lam = _fit_tol(pt, sp, pt.u.copy(), lam)
        if not _rmin.violations(sp, r_min).any():
            break
    else:
        sp, ut, lam = _enforce_rmin(pt, sp, ut, lam, r_min, name)
    # each cleaned point starts its projection from the nearest of dense curve samples
    # around its target's parameter (the rounded path may pass a point at some distance
    # from where the point's own target sits)
    u0 = np.interp(idx, np.arange(len(ut)), ut)
    ds = FIT_ROUND_PROJECT_STEP * r_min
    us = np.arange(sp.breaks[0], sp.breaks[-1] + ds, ds)
    us = sp.wrap(us) if pt.periodic else np.clip(us, sp.breaks[0], sp.breaks[-1])
    C = sp(us)
    reach = int(np.ceil(FIT_ROUND_FOOT_WINDOW * r_min / ds))
    near, _ = _nearest_in_window(C, pb.X, np.searchsorted(us, u0), reach, 0, len(us) - 1, wrap=pt.periodic)
    u = us[near]
    pb.du_max = np.full(len(u), ds)
    return sp, u


def _nearest_in_window(S: np.ndarray, X: np.ndarray, start: np.ndarray, reach: int, lo: int, hi: int,
                       wrap: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For each point X[i], the index of the nearest of the samples S[start[i] - reach ..
    start[i] + reach] (clipped to [lo, hi], or wrapped round all of S) and its distance."""
    cand = start[:, None] + np.arange(-reach, reach + 1)[None, :]
    cand = np.mod(cand, len(S)) if wrap else np.clip(cand, lo, hi)
    d2 = ((S[cand] - X[:, None, :]) ** 2).sum(axis=2)
    rows = np.arange(len(X))
    best = d2.argmin(axis=1)
    return cand[rows, best], np.sqrt(d2[rows, best])


def _rounded_problem(pb: _Problem, r_min: float, margin: float) -> tuple[_Problem, np.ndarray, np.ndarray]:
    """The turn-limited pursuit path as fit targets, to be met within FIT_ROUND_KEEP * tol.

    Where the path stays within the other (1 - FIT_ROUND_KEEP) * tol of a point -- wherever
    the movement is gentler than r_min -- the curve is then within tol of the point; the
    cleaned points themselves are never fitted directly here, since their own small wiggles
    would break r_min again. Returns the problem and, per cleaned point, the (fractional)
    index of the target nearest its foot (the start of its projection on the final curve)
    and its distance to the path.
    """
    X = pb.X
    n = len(X)
    if pb.periodic:
        # walk three laps and keep the middle one: the walker has settled by then, and the
        # small mismatch where the lap closes is left to the periodic fit
        pu = _pursuit.pursue(np.vstack([X, X, X, X[:1]]), r_min, margin)
        s_all = pu.movement_s
        lap0, lap1 = pu.foot_index(np.array([s_all[n], s_all[2 * n]]))
        s_pts = s_all[n : 2 * n]
    else:
        pu = _pursuit.pursue(X, r_min, margin)
        lap0, lap1 = 0, len(pu.path) - 1
        s_pts = pu.movement_s
    Y = pu.path
    # each point's foot on the path: the nearest path position around the first step whose
    # own foot reaches the point
    f0 = pu.foot_index(s_pts)
    reach = int(np.ceil(FIT_ROUND_FOOT_WINDOW * r_min / pu.h))
    foot, e = _nearest_in_window(Y, X, f0, reach, lap0, lap1)

    step = max(int(round(FIT_ROUND_TARGET_STEP * r_min / pu.h)), 1)
    keep = np.arange(lap0, lap1 + (0 if pb.periodic else 1), step)
    if not pb.periodic and keep[-1] != lap1:
        keep = np.r_[keep, lap1]
    T = Y[keep]
    index = np.interp(foot, keep, np.arange(len(keep)))
    ok = np.r_[True, np.linalg.norm(np.diff(T, axis=0), axis=1) > FIT_ZERO_LENGTH_MM]
    if not ok.all():
        index = np.interp(index, np.arange(len(T)), np.cumsum(ok) - 1)
        T = T[ok]
    return _Problem(T, pb.k, pb.periodic, FIT_ROUND_KEEP * pb.tol), index, e


def _rmin_message(name, sp, pb, u, span, r_min) -> str:
    a, b = sp.breaks[span], sp.breaks[span + 1]
    rads = _rmin.span_min_radius(sp, np.array([span]))
    um = rads[1][0]
    p = sp(np.array([um]))[0]
    near = int(np.argmin(np.abs(u - um)))
    uu, ss = _arc_length_table(sp)
    s = float(np.interp(um, uu, ss))
    return (
        f"fit {name!r}: radius {rads[0][0]:.1f} mm < r_min {r_min:g} mm at arc length {s:.0f} mm "
        f"(near point {near}, xyz {np.round(p, 1).tolist()}, parameter {a:.1f}..{b:.1f}); "
        "lower r_min or clean the trajectory there"
    )


def _cone(sp: _Spline, sig: np.ndarray, periodic: bool) -> np.ndarray:
    """Effective smoothing length per span: max over spans k of sig_k - slope * distance.

    The fall-off lets a stiff span blend into its free neighbours instead of ending in a kink.
    """
    b = sp.breaks
    mid = 0.5 * (b[:-1] + b[1:])
    half = 0.5 * np.diff(b)
    src = np.flatnonzero(sig > 0)
    if len(src) == 0:
        return np.zeros(len(mid))
    d = np.abs(mid[:, None] - mid[None, src])
    if periodic:
        T = b[-1] - b[0]
        d = np.minimum(d, T - d)
    d = np.maximum(d - half[:, None] - half[None, src], 0.0)
    return np.maximum((sig[None, src] - FIT_ROUND_SLOPE * d).max(axis=1), 0.0)


def _enforce_rmin(pb: _Problem, sp: _Spline, u, lam, r_min: float, name: str):
    """Stiffen the spans where the radius is too small, and their neighbours, until r >= r_min.

    Every span carries a smoothing length sigma (mm); a violating span's sigma starts at
    FIT_ROUND_SIGMA0 * r_min and grows by FIT_ROUND_GROWTH per round. The penalty weight is
    lambda = FIT_BEAM_FACTOR * rho * sigma_eff^4 with sigma_eff the fall-off cone of all spans.
    Knots are still inserted, for tol, in spans well away from any stiff span.
    """
    target = r_min * FIT_RMIN_MARGIN
    sigma0 = FIT_ROUND_SIGMA0 * r_min
    cap = FIT_ROUND_SIGMA_CAP * max(pb.U, r_min)
    sig = np.zeros(len(sp.breaks) - 1)
    for _ in range(FIT_MAX_RMIN_ROUNDS):
        viol = _rmin.violations(sp, target, sampled_only=True)
        if not viol.any():
            # the samples are content: ask the certificate, which sees between them
            viol = _rmin.violations(sp, r_min)
            if not viol.any():
                break
        sig = np.where(viol, np.maximum(sig * FIT_ROUND_GROWTH, sigma0), sig)
        if sig.max() > cap:
            break  # nothing local left to do: the certificate in fit() reports the failure
        eff = _cone(sp, sig, pb.periodic)
        lam = FIT_BEAM_FACTOR * eff**4 / pb.h
        n_before = len(sp.breaks)
        sp2, u, lam2 = _fit_tol(pb, sp, u, lam, frozen=_grow(lam > 0, 2, pb.periodic))
        if len(sp2.breaks) != n_before:
            # children of a halved span inherit its sigma (halved spans have sigma 0 anyway)
            sig = np.interp(0.5 * (sp2.breaks[:-1] + sp2.breaks[1:]), 0.5 * (sp.breaks[:-1] + sp.breaks[1:]), sig)
        sp, lam = sp2, lam2
    return sp, u, lam
