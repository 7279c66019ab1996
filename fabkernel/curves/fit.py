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
   curvature ramps, is fitted within 0.5 mm on even knots ``r_min / 4`` apart, whatever
   ``tol``, so that what follows is the same for every ``tol``. Should the spline still
   overshoot the radius, the walk is repeated with a wider radius; a local
   smoothing penalty is the last resort. That curve keeps ``r_min`` but lags the movement by
   5-15 mm even where it is gentle, so it is only the start: its poles are then pulled to
   the curve nearest the points (Huber least squares) under a penalty on the sampled
   curvature (:func:`_pull`), the same whatever ``tol``. Where the movement is gentler than
   ``r_min`` that curve comes back onto it; spans it leaves too tight take the rounded
   curve's poles back.
4. What ``tol`` decides there (:func:`_calm_ladder`): how calm the curve may be. For a
   tolerance t each point may lie within t, or, where the nearest curve is farther (what
   ``r_min`` forces), within that distance plus a fifth of t. Calm curves are made inside
   those bands, straightened at a smoothing length of ``r_min / 2``, on a fixed ladder of t
   (1 to 256 mm in steps of sqrt 2), each rung from the one below, whatever ``tol`` was
   asked; ``tol`` says how far up the ladder the curve may go. So every ``tol`` chooses
   among the same curves, and a smaller ``tol`` never gives a calmer curve nor one farther
   from the points on the mean. No point is ever farther than its band. The points beyond
   ``tol`` are reported as
   :class:`ForcedStretch` es: there no curve keeping ``r_min`` (that the pull finds) comes
   within ``tol``.
5. Both guarantees are verified on the final curve: deviation by projecting every point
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
#: The pull towards the points (see _pull) is a least squares up to this distance, a share
#: of r_min (7 mm at r_min 350), and grows only linearly beyond (Huber): points a turn forces
#: far away do not drag the curve off the points it can still reach. On nine clips at r_min
#: 350, plain least squares kept 1.1 % of the points within tol 5 and 17 % within 25, this
#: 6.8 % and 29 %; the price is the largest deviation, 39 mm more on average (medians 2 mm
#: less).
FIT_PULL_HUBER = 0.02
#: The pull keeps the sampled radius above this multiple of r_min, so the certificate, which
#: also sees between the samples, passes.
FIT_PULL_RADIUS_MARGIN = 1.03
#: ... and the curve's speed |c'| above this (its parameter is about arc length). Radius >=
#: |c'|^2 / |c''| then makes |c''| <= FIT_PULL_SPEED^2 / r a sufficient condition, convex
#: in the poles, and the speed bound is linear: c' . t >= FIT_PULL_SPEED for any unit t.
FIT_PULL_SPEED = 0.95
#: Radius samples per knot span, the knots included.
FIT_PULL_SAMPLES = 10
#: Weights of the radius penalty, in turn, in mm per unit of relative excess per mm of r_min:
#: at 10 and r_min 350, a sample 1 % too tight is a residual of 35 mm.
#: A light penalty first lets the curve find which turns must give way (from the heaviest
#: alone the solver crawls); each round starts where the last ended, and the first whose curve
#: passes the certificate is kept.
FIT_PULL_WEIGHTS = (1.0, 10.0, 100.0)
#: Damped Gauss-Newton steps per weight at most (each: one sparse solve and one projection
#: step of the points); on nine clips 60 left the median deviation 6 mm higher than 150, and
#: 300 gave 3 mm less for 20 % more time per fit.
FIT_PULL_STEPS = 150
#: A weight's steps end once one gains less than this share of the cost, or once the damping
#: (mm^2 per mm^2 of pole movement) passes FIT_PULL_MAX_DAMPING: no step is taken any more.
FIT_PULL_STALL = 1e-6
FIT_PULL_MAX_DAMPING = 1e8
#: Bending weight, as (share of the Huber length)^2 per mm of r_min: only decides the shape
#: where neither a point nor the radius does (between the points).
FIT_PULL_FAIR = 0.1
#: Where the last weight still leaves spans tighter than r_min, the poles shaping them go back
#: towards the rounded curve's: their share of the pulled curve is halved per round, below
#: FIT_PULL_BLEND_FLOOR it is none, and from pole to pole it changes by at most
#: FIT_PULL_BLEND_STEP (a fade, not a step).
FIT_PULL_BLEND_ROUNDS = 40
FIT_PULL_BLEND_FLOOR = 0.05
FIT_PULL_BLEND_STEP = 0.25
#: Rounds of _relax at most, on every rung of the ladder; with halved shares a pole's is gone
#: after five, so this is a guard, and the rung below is the answer if it is reached.
FIT_RELAX_ROUNDS = 60
#: _calm's bending penalty has a smoothing length of this share of r_min: features shorter
#: than a bend radius are what a calmer curve leaves out.
FIT_CALM_SIGMA = 0.5
#: A calm curve counts a point from this share of its rung's tolerance inside its band, so
#: that the blend in _relax has little left to take back.
FIT_CALM_INSET = 0.1
#: Where r_min forces the curve off the movement, it may lie this share of tol farther than
#: the nearest curve: room for the calm curve to pass (the nearest curve's own distance is
#: what no curve keeping r_min, as found by the pull, improves on).
FIT_FORCED_SLACK = 0.2
#: The calm curve's weights, of the radius penalty and of the distance beyond the bands
#: alike: one more than the pull's, for the bands.
FIT_CALM_WEIGHTS = FIT_PULL_WEIGHTS + (1000.0,)
#: The pull is a local descent: from the walker's curve it settles where the rounding lagged
#: the movement, and pulling again from there gains little. The nearest curve is therefore
#: sought in rounds (_nearest): the curve so far straightened within wide bands, this share of
#: r_min (35 mm at 350) or its own distance plus a fifth of that, then pulled again. A round is
#: kept if it lowers the pull's Huber sum, and the rounds go on while one lowers it by at
#: least FIT_NEAREST_GAIN, FIT_NEAREST_ROUNDS at most. On bench_curves_tol's 82 curves
#: (r_min 350) the median deviation at tol 5 fell from 63 to 45 mm (the walker's: 70), the
#: tol 5 curve became nearer than the tol 25 one on the mean on 81 curves instead of 70, and
#: a fit took 2.6 times as long.
FIT_NEAREST_BAND = 0.1
FIT_NEAREST_ROUNDS = 4
FIT_NEAREST_GAIN = 0.005
#: The rounded curve the nearest curve starts from is fitted to the walker's path as for this
#: tol (mm), whatever tol was asked, so that the nearest curve, and every rung of the ladder
#: made from it, is the same for every tol. (The rounded path is gentle, and its even knots
#: r_min / 4 apart already hold it: on 16 benchmark curves at r_min 350 the rounded curve
#: came out the same, pole for pole, for tol 1, 5, 25 and 100.)
FIT_NEAREST_TOL_MM = 1.0
#: What tol decides where r_min shapes the curve is how calm it may be, and the calm curves
#: are made on this ladder of tolerances (mm, steps of sqrt 2), each from the one before,
#: whatever tol was asked: a tol takes the calmest rung that keeps within its bands. Every
#: tol then chooses from the same curves, and a smaller tol can never take a calmer or a
#: farther one (_calm_ladder). Above the top rung tol makes no calmer curve.
FIT_CALM_LADDER_MM = tuple(2.0 ** (j / 2) for j in range(17))
#: A rung is taken only if it is calmer than the rung taken before it by this share of its
#: turning (less would be within what two ways of measuring turning differ by), and no
#: nearer the points on the mean.
FIT_LADDER_CALMER = 1e-3
#: Sample spacing (mm of parameter, about arc length) of the search for each point's nearest
#: place on a rung (_distances).
FIT_LADDER_SAMPLE_MM = 2.0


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
def _span_gauss(breaks: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights of order ``n`` on every knot span, in span order."""
    g, w = np.polynomial.legendre.leggauss(n)
    h = np.diff(breaks)
    uq = (breaks[:-1, None] + 0.5 * h[:, None] * (g[None, :] + 1.0)).ravel()
    return uq, (0.5 * h[:, None] * w[None, :]).ravel()


def _newton_foot(sp: _Spline, X: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step of each point's foot on the curve from parameter ``u``: (the step in
    u, each point's distance to its foot at ``u``). The caller bounds the step and keeps it
    only where it brings the foot nearer."""
    r = sp(u) - X
    d1, d2 = sp(u, 1), sp(u, 2)
    H = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", r, d2)
    H = np.where(H > 1e-12, H, np.einsum("ij,ij->i", d1, d1) + 1e-12)
    return -np.einsum("ij,ij->i", r, d1) / H, np.linalg.norm(r, axis=1)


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
        nq = max(self.k - 1, 1)
        uq, wq = _span_gauss(sp.breaks, nq)
        hs = np.diff(sp.breaks)
        lam_tot = lam + FIT_RIDGE * hs**3  # smoothing length ~ RIDGE^(1/4) * span width
        wq = wq * np.repeat(lam_tot, nq)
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
            du, dist = _newton_foot(sp, X, u)
            # stay within the point's own stretch of the movement: half the data spacing
            du = np.clip(du, -self.du_max, self.du_max)
            un = sp.wrap(u + du)
            u = np.where(np.linalg.norm(sp(un) - X, axis=1) <= dist, un, u)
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
    the reported forced stretches; where r_min shapes the curve, tol also decides how calm it
    is, on a fixed ladder of tolerances (FIT_CALM_LADDER_MM): a smaller tol never gives a
    calmer curve nor one farther on the mean. r_min: min radius of curvature (mm),
    guaranteed along the whole curve (GeometryError otherwise). periodic: the points go round a closed loop; the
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
        # the movement turns tighter than r_min: the curve nearest it that keeps r_min, made
        # as calm as tol lets it
        sp, u = _nearest(pb, float(r_min), name)
        sp, u = _calm_ladder(pb, sp, u, float(r_min))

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
    # the figures reported are the distances to the nearest place on the curve, which
    # anyone measuring the edge finds; dev, the projection near each point's own parameter,
    # is an upper bound on them and marks the forced stretches
    dist = np.minimum(_distances(sp, pb.X), dev)
    report = FitReport(
        name=name,
        poles=int(len(sp.P)),
        max_dev=float(dist.max()),
        p95_dev=float(np.percentile(dist, 95)),
        min_radius=float(rad[0]),
        forced=forced,
        tol=tol,
        r_min=None if r_min is None else float(r_min),
        length=float(table[1][-1]),
    )
    edge = _to_edge(sp, name)
    return DesignCurve(edge=edge, report=report, _spline=sp)


def _fit_rounded(pb: _Problem, r_min: float, name: str, tol: float | None = None) -> tuple[_Spline, np.ndarray]:
    """Fit the rounded path (within FIT_ROUND_KEEP of ``tol``, pb.tol if not given); walk again
    with a wider radius while the spline's own overshoot still breaks r_min, and smooth
    locally only as the last resort."""
    for margin in FIT_ROUND_MARGINS:
        pt, idx, e = _rounded_problem(pb, r_min, margin, pb.tol if tol is None else tol)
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
    return sp, _reseat(pb, sp, np.interp(idx, np.arange(len(ut)), ut), r_min)


def _reseat(pb: _Problem, sp: _Spline, u0: np.ndarray, r_min: float) -> np.ndarray:
    """Each point's parameter on a rounded curve: the nearest of dense samples (spaced
    FIT_ROUND_PROJECT_STEP * r_min) within FIT_ROUND_FOOT_WINDOW * r_min of ``u0``; Newton
    steps from there then move at most one sample spacing each."""
    ds = FIT_ROUND_PROJECT_STEP * r_min
    us = np.arange(sp.breaks[0], sp.breaks[-1] + ds, ds)
    us = sp.wrap(us) if pb.periodic else np.clip(us, sp.breaks[0], sp.breaks[-1])
    reach = int(np.ceil(FIT_ROUND_FOOT_WINDOW * r_min / ds))
    near, _ = _nearest_in_window(sp(us), pb.X, np.searchsorted(us, u0), reach, 0, len(us) - 1, wrap=pb.periodic)
    pb.du_max = np.full(len(near), ds)
    return us[near]


def _nearest(pb: _Problem, r_min: float, name: str) -> tuple[_Spline, np.ndarray]:
    """The curve nearest the points that keeps r_min (whatever tol): the walker's rounded
    curve, pulled back to the points, then straightened and pulled again in rounds while that
    brings it nearer (FIT_NEAREST_BAND)."""
    sp, u = _fit_rounded(pb, r_min, name, tol=FIT_NEAREST_TOL_MM)
    sp, u = _pulled(pb, sp, u, r_min)
    dev, u = _deviations(pb, sp, u)
    cost = _huber_sum(dev, r_min)
    wide = FIT_NEAREST_BAND * r_min
    bending = _calm_bending(pb, r_min)
    for _ in range(FIT_NEAREST_ROUNDS):
        straight, u_s = _pull(pb, sp, u, r_min, band=np.maximum(wide, dev + FIT_FORCED_SLACK * wide), bending=bending)
        sp2, u2 = _pulled(pb, straight, u_s, r_min)
        if _rmin.violations(sp2, r_min).any():
            break
        dev2, u2 = _deviations(pb, sp2, u2)
        cost2 = _huber_sum(dev2, r_min)
        if cost2 >= cost:
            break
        gain = 1.0 - cost2 / cost
        sp, u, dev, cost = sp2, u2, dev2, cost2
        if gain < FIT_NEAREST_GAIN:
            break
    return sp, u


def _pulled(pb: _Problem, sp: _Spline, u: np.ndarray, r_min: float) -> tuple[_Spline, np.ndarray]:
    sp, u = _pull(pb, sp, u, r_min)
    # the pull moves the curve farther than its projection steps follow a point's foot
    return sp, pb.correct(sp, _reseat(pb, sp, u, r_min), steps=4)


def _huber_sum(dev: np.ndarray, r_min: float) -> float:
    """What the pull makes small: squares up to FIT_PULL_HUBER * r_min, linear beyond."""
    c = FIT_PULL_HUBER * r_min
    return float(np.where(dev <= c, dev * dev, c * (2.0 * dev - c)).sum())


class _Normal:
    """The normal equations (J^T J + mu I) x = rhs of the pull's least squares, made span by
    span and solved as a band.

    The unknowns are the poles' coordinates, pole j's coordinate a at 3 j + a. A row of J
    whose basis values start at scipy coefficient s (its knot span) touches the unknowns of
    poles s .. s + k only, so J^T J is a sum of 3 (k + 1) square blocks, one per knot span,
    each on the diagonal. For an open curve that is a band of half-width 3 k + 2, which a
    banded Cholesky solves in time linear in the poles; forming J, then J^T J, then a
    general sparse LU of it took most of a fit's time before (on HDM's 820-point left elbow
    at r_min 127 mm, 40 of 70 s). A periodic curve's last poles are also its first, so its
    blocks wrap round the corners: that matrix is solved as a sparse one.
    """

    def __init__(self, sp: _Spline):
        self.k = sp.k
        self.w = 3 * (sp.k + 1)  # the side of a span's block
        self.S = len(sp.breaks) - 1  # knot spans
        self.n = 3 * sp.n_poles  # unknowns
        self.periodic = sp.periodic
        # each block's unknowns: local 3 p + a is coefficient first + p, coordinate a
        loc = np.arange(self.w)
        self._p, self._a = loc // 3, loc % 3
        if sp.periodic:
            g = 3 * sp.fold[np.arange(self.S)[:, None] + self._p[None, :]] + self._a[None, :]  # (S, w)
            self._rows = np.repeat(g, self.w, axis=1).ravel()
            self._cols = np.tile(g, (1, self.w)).ravel()
        else:
            i, j = np.tril_indices(self.w)
            self._i, self._j = i, j
            col = 3 * np.arange(self.S)[:, None] + j[None, :]  # (S, pairs)
            self._band = ((i - j)[None, :] * self.n + col).ravel()

    def scalar_blocks(self, first: np.ndarray, vals: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """(S, k+1, k+1): per span, the sum of weight * b b^T over the rows of that span
        (the same for the three coordinates)."""
        k1 = self.k + 1
        outer = (weight[:, None, None] * vals[:, :, None] * vals[:, None, :]).reshape(len(first), -1)
        idx = (first[:, None] * k1 * k1 + np.arange(k1 * k1)[None, :]).ravel()
        return np.bincount(idx, outer.ravel(), minlength=self.S * k1 * k1).reshape(self.S, k1, k1)

    def expand(self, scalar: np.ndarray) -> np.ndarray:
        """(S, k+1, k+1) scalar blocks -> (S, w, w): the same block on every coordinate."""
        out = np.zeros((self.S, self.w, self.w))
        for a in range(3):
            out[:, a::3, a::3] = scalar
        return out

    def add_vector_rows(self, blocks: np.ndarray, first: np.ndarray, vals: np.ndarray, g: np.ndarray) -> None:
        """Add to ``blocks`` (S, w, w), per span, the sum of h h^T over rows whose Jacobian is
        the basis values times the direction g (coordinate a of pole first + p: vals[p] * g[a]).
        ``first`` must be sorted."""
        if not len(first):
            return
        h = (vals[:, :, None] * g[:, None, :]).reshape(len(first), self.w)
        # the rows of each span side by side (padded with zero rows), then one small matrix
        # product per span: H^T H
        new = np.r_[True, first[1:] != first[:-1]]
        group = np.cumsum(new) - 1
        starts = np.flatnonzero(new)
        slot = np.arange(len(first)) - starts[group]
        H = np.zeros((len(starts), int(slot.max()) + 1, self.w))
        H[group, slot] = h
        blocks[first[starts]] += np.matmul(H.transpose(0, 2, 1), H)

    def solve(self, blocks: np.ndarray, mu: float, rhs: np.ndarray) -> np.ndarray:
        from scipy.linalg import LinAlgError, solveh_banded

        if self.periodic:
            M = sps.coo_matrix((blocks.ravel(), (self._rows, self._cols)), shape=(self.n, self.n)).tocsc()
            return np.asarray(spsolve(M + mu * sps.identity(self.n, format="csc"), rhs))
        ab = np.bincount(self._band, blocks[:, self._i, self._j].ravel(), minlength=self.w * self.n)
        ab = ab.reshape(self.w, self.n)
        ab[0] += mu
        try:
            return solveh_banded(ab, rhs, lower=True, check_finite=False)
        except LinAlgError:  # pragma: no cover - J^T J + mu I is positive definite; rounding
            full = sps.diags([ab[d, : self.n - d] for d in range(self.w)], list(range(0, -self.w, -1)),
                             shape=(self.n, self.n))
            full = (full + sps.triu(full.T, 1)).tocsc()
            return np.asarray(spsolve(full, rhs))


def _pull(pb: _Problem, sp: _Spline, u: np.ndarray, r_min: float, band: np.ndarray | None = None,
          bending: float | None = None) -> tuple[_Spline, np.ndarray]:
    """The curve nearest the points that keeps r_min, found from the rounded curve.

    The rounded path keeps r_min but not the movement: it lags it by 5-15 mm even where the
    movement is gentle, and rounds a turn wider than it must. Here the rounded curve's poles
    (its knots stay) move to the least-squares fit of the points, Huber-weighted beyond
    FIT_PULL_HUBER * r_min, against a penalty on the sampled curvature beyond
    1 / (FIT_PULL_RADIUS_MARGIN * r_min) and a faint bending energy. Nothing here depends on
    tol: the curve comes back to the movement as close as r_min lets it, and _calm_ladder then
    measures every point's band against it. (Pulling only the points beyond 0.9 tol, tried
    first, let a larger tol win some points at others' cost: on nine clips at r_min 350 the
    tol 5 curve was farther than the tol 25 one at 6-57 % of the points.) Spans the penalty
    leaves too tight go back to the rounded curve (_blend_back); the certificate in fit()
    decides.

    With ``band`` (mm, per point) a point counts only by how far it lies beyond its band, the
    more with each weight, and ``bending`` replaces the faint bending weight: that is
    ``_calm``. Its weights then run to the last unless the bands hold and r_min is kept
    before, and a span left too tight goes back to the starting curve.
    """
    X = pb.X
    m = sp.n_poles
    hub = FIT_PULL_HUBER * r_min
    r_t = FIT_PULL_RADIUS_MARGIN * r_min
    v_lo = FIT_PULL_SPEED
    b = sp.breaks
    hs = np.diff(b)
    # the knots themselves are sampled too: a cubic's radius is often smallest there
    s = np.arange(FIT_PULL_SAMPLES) / FIT_PULL_SAMPLES
    uc = np.r_[(b[:-1, None] + hs[:, None] * s[None, :]).ravel(), b[-1]]
    D1 = sp.design_deriv(uc, 1).tocsr()
    D2 = sp.design_deriv(uc, 2).tocsr()
    uq, wq = _span_gauss(b, 2)
    lam = (FIT_PULL_FAIR * hub) ** 2 * r_min if bending is None else bending
    F = (sps.diags(np.sqrt(lam * wq)) @ sp.design_d2(uq)).tocsr()
    # the Jacobian's rows, each as its local basis values (k + 1 poles from its span's first)
    L1, L2 = sp.local_basis(uc, 1), sp.local_basis(uc, 2)
    fq, vq = sp.local_basis(uq, 2)
    normal = _Normal(sp)
    D1T, D2T, FT = D1.T.tocsr(), D2.T.tocsr(), F.T.tocsr()
    fair_blocks = normal.scalar_blocks(fq, vq, lam * wq)  # the same in every step

    def residuals(Q, A, t0, weight):
        """The residual blocks (points, |c''|, speed, bending) as the cost sees them, and
        what the normal equations need of them."""
        rv = A @ Q - X
        d = np.linalg.norm(rv, axis=1)
        # Huber: a point's residual vector is scaled so that its square grows like 2 c d
        # beyond c, not d^2
        if band is None:
            far = d > hub
            wd = np.where(far, np.sqrt(hub * np.maximum(2.0 * d - hub, 0.0)) / np.maximum(d, 1e-12), 1.0)
        else:
            # only the distance beyond the point's band counts, more each round
            wd = (weight / r_min) * np.maximum(d - band, 0.0) / np.maximum(d, 1e-12)
        a1 = D1 @ Q
        a2 = D2 @ Q
        n2 = np.linalg.norm(a2, axis=1)
        along = np.einsum("ij,ij->i", a1, t0)
        r_rad = weight * np.maximum(n2 * r_t / v_lo**2 - 1.0, 0.0)
        r_spd = weight * np.maximum(1.0 - along / v_lo, 0.0)
        r_fair = F @ Q
        cost = float((wd * wd * d * d).sum() + r_rad @ r_rad + r_spd @ r_spd + (r_fair * r_fair).sum())
        return cost, (rv, wd, a2, n2, r_rad, r_spd, r_fair)

    def step_of(A, first, vals, aux, t0, weight, mu):
        """The damped Gauss-Newton step: (J^T J + mu I) x = -J^T r, the Huber scale held
        fixed in the step (as in reweighted least squares)."""
        rv, wd, a2, n2, r_rad, r_spd, r_fair = aux
        c_rad, c_spd = weight * r_t / v_lo**2, weight / v_lo
        on_r = r_rad > 0.0
        on_s = r_spd > 0.0
        g_rad = a2[on_r] / np.maximum(n2[on_r], 1e-300)[:, None] * c_rad
        g_spd = -t0[on_s] * c_spd
        grad = A.T @ ((wd * wd)[:, None] * rv) + FT @ r_fair
        if on_r.any():
            w_rad = np.zeros_like(a2)
            w_rad[on_r] = g_rad * r_rad[on_r, None]
            grad += D2T @ w_rad
        if on_s.any():
            w_spd = np.zeros_like(a2)
            w_spd[on_s] = g_spd * r_spd[on_s, None]
            grad += D1T @ w_spd
        blocks = normal.expand(fair_blocks + normal.scalar_blocks(first, vals, wd * wd))
        rows_first = np.r_[L2[0][on_r], L1[0][on_s]]
        order = np.argsort(rows_first, kind="stable")
        normal.add_vector_rows(blocks, rows_first[order], np.vstack([L2[1][on_r], L1[1][on_s]])[order],
                               np.vstack([g_rad, g_spd])[order])
        return normal.solve(blocks, mu, -grad.ravel()).reshape(m, 3)

    best = (sp, u)
    P = sp.P.copy()
    weights = FIT_PULL_WEIGHTS if band is None else FIT_CALM_WEIGHTS
    for weight in [f * r_min for f in weights]:
        # Levenberg-Marquardt on the poles; the points' parameters take one projection step
        # after every accepted step (alternating, as in the tol fit). The tangents t0 of the
        # speed bound are the current curve's.
        A, first, vals = sp.design_local(u)
        t0 = _unit_rows(D1 @ P)
        cost, aux = residuals(P, A, t0, weight)
        mu = 1.0
        for _ in range(FIT_PULL_STEPS):
            # isotropic damping, a trust region in mm of pole movement: a radius penalty not
            # yet active is met gradually, not jumped over
            step = step_of(A, first, vals, aux, t0, weight, mu)
            cost_n, _ = residuals(P + step, A, t0, weight)
            if cost_n >= cost:
                mu *= 4.0
                if mu > FIT_PULL_MAX_DAMPING:
                    break
                continue
            P = P + step
            sp = sp.with_poles(P)
            u = pb.correct(sp, u, steps=1)
            A, first, vals = sp.design_local(u)
            t0 = _unit_rows(D1 @ P)
            cost_o = cost
            cost, aux = residuals(P, A, t0, weight)
            gain = cost_o - cost
            mu = max(mu / 3.0, 1e-9)
            if gain < FIT_PULL_STALL * cost:
                break
        sp = sp.with_poles(P)
        inside = band is None or (pb.residual(sp, u) <= band).all() or weight == weights[-1] * r_min
        if inside and not _rmin.violations(sp, r_min).any():
            return sp, u
    # the penalty left a few turns too tight: go back to the rounded curve there only
    sp = _blend_back(sp, best[0], r_min)
    if sp is None:
        return best
    # each point keeps whichever parameter (the pulled curve's or the rounded one's) lies
    # nearer on the blended curve
    ua, ub = pb.correct(sp, u), pb.correct(sp, best[1])
    u = np.where(pb.residual(sp, ua) <= pb.residual(sp, ub), ua, ub)
    return sp, u


def _span_poles(sp: _Spline, spans: np.ndarray) -> np.ndarray:
    """Indices of the poles that shape the given knot spans (k + 1 per span)."""
    j = spans[:, None] + np.arange(sp.k + 1)[None, :]
    return np.unique(sp.fold[j])


def _blend_back(pulled: _Spline, rounded: _Spline, r_min: float) -> _Spline | None:
    """The pulled curve's poles, moved back towards the rounded curve's (same knots) around
    every span that breaks r_min, until the certificate passes; None if it never does.

    A span shaped only by rounded poles is the rounded curve's own span, which keeps r_min,
    so this ends; the share taken from the pulled curve fades over a few poles, not at once.
    """
    P1, P0 = pulled.P, rounded.P
    alpha = np.ones(len(P0))
    for _ in range(FIT_PULL_BLEND_ROUNDS):
        sp = rounded.with_poles(P0 + alpha[:, None] * (P1 - P0))
        viol = _rmin.violations(sp, r_min)
        if not viol.any():
            return sp
        alpha = _halve(alpha, _span_poles(sp, np.flatnonzero(viol)), pulled.periodic)
    return None


def _halve(alpha: np.ndarray, hit: np.ndarray, periodic: bool) -> np.ndarray:
    """Blend shares: those of the poles ``hit`` halved (below FIT_PULL_BLEND_FLOOR, none), and
    no pole left with more than FIT_PULL_BLEND_STEP above its lesser neighbour: a fade, not a
    step. The ends of an open curve count as neighbours with a full share."""
    alpha = alpha.copy()
    alpha[hit] *= 0.5
    alpha[alpha < FIT_PULL_BLEND_FLOOR] = 0.0
    for _ in range(len(alpha)):
        left = np.r_[alpha[-1] if periodic else 1.0, alpha[:-1]]
        right = np.r_[alpha[1:], alpha[0] if periodic else 1.0]
        cap = np.minimum(left, right) + FIT_PULL_BLEND_STEP
        if (alpha <= cap).all():
            break
        alpha = np.minimum(alpha, cap)
    return alpha


def _calm(pb: _Problem, near: _Spline, u_n: np.ndarray, band: np.ndarray, r_min: float,
          inset: float) -> tuple[_Spline, np.ndarray]:
    """A calmer curve than the nearest, as far as the bands let it: the same pull, from the
    nearest curve, with a bending energy of smoothing length FIT_CALM_SIGMA * r_min, and
    with a point counting only by how far it lies beyond FIT_CALM_INSET of its band (more
    each round). Where the bands leave room the curve straightens; where they do not it stays
    at their edge; r_min is held by the same radius penalty."""
    return _pull(pb, near, u_n, r_min, band=band - inset, bending=_calm_bending(pb, r_min))


def _calm_bending(pb: _Problem, r_min: float) -> float:
    """The bending weight of a calm curve: a smoothing length of FIT_CALM_SIGMA * r_min."""
    return FIT_BEAM_FACTOR * (FIT_CALM_SIGMA * r_min) ** 4 / pb.h


def _calm_ladder(pb: _Problem, near: _Spline, u_n: np.ndarray, r_min: float) -> tuple[_Spline, np.ndarray]:
    """What tol decides where r_min has already shaped the curve: how calm it may be.

    The nearest curve (``_nearest``) hugs the points as closely as r_min lets it and is the
    same whatever tol. For a tolerance t each point has a band: t, or, where the nearest
    curve is farther (there r_min forces the curve away), that distance plus
    FIT_FORCED_SLACK * t. The bands of a smaller t lie inside those of a larger one.

    The calm curves are made on FIT_CALM_LADDER_MM, not at tol: rung tau is made calm within
    tau's bands (``_relax``) from the rung below it, the first from the nearest curve. The
    ladder is the same for every tol; tol only says how far up it goes: every rung up to tol
    keeps within tol's bands, and above tol the climb goes on while a rung still does. The
    curve returned is the last rung on the way that was calmer than the one taken before it
    and no nearer the points on the mean (the nearest curve is the first taken). A larger
    tol climbs at least as far, so it takes the same curve or a later one: no less calm and
    no nearer the points on the whole, whatever the data.

    The worst point is not held so: where r_min forces the curve far off, a calmer curve may
    cut across the deepest forced stretch and come nearer its worst point than the nearest
    curve does (the nearest curve is nearest on the whole, not at every point). Holding the
    max distance and the 95th percentile as well froze the ladder at its first rungs: on
    HDM LFHD every rung from 2.8 mm on comes nearer the worst point (by up to 1.7 mm of
    177), and 3 of bench_curves_tol's 12 quick curves got the same curve at tol 5, 10 and 25.
    """
    dev_n, u_n = _deviations(pb, near, u_n)
    tol_band = np.maximum(pb.tol, dev_n + FIT_FORCED_SLACK * pb.tol)
    best, u_best, taken = near, u_n, _ladder_measures(pb, near)
    cur, u_cur = near, u_n
    for tau in FIT_CALM_LADDER_MM:
        band = np.maximum(tau, dev_n + FIT_FORCED_SLACK * tau)
        sp, u = _relax(pb, cur, u_cur, band, r_min, FIT_CALM_INSET * tau)
        dev, u = _deviations(pb, sp, u)
        if tau > pb.tol and (dev > tol_band).any():
            break
        cur, u_cur = sp, u
        m = _ladder_measures(pb, sp)
        if m[1] <= taken[1] * (1.0 - FIT_LADDER_CALMER) and m[0] >= taken[0]:
            best, u_best, taken = sp, u, m
    return best, u_best


def _ladder_measures(pb: _Problem, sp: _Spline) -> tuple[float, float]:
    """(mean distance of the points to the curve (mm), each to the nearest place on the whole
    curve (_distances); total turning (rad))."""
    return (float(_distances(sp, pb.X).mean()), _turning(sp))


def _distances(sp: _Spline, X: np.ndarray, step: float = FIT_LADDER_SAMPLE_MM) -> np.ndarray:
    """Each point's distance to the nearest place on the whole curve: the nearest of samples
    ``step`` apart in the parameter (about arc length), then Newton steps within a sample
    spacing of it. (The projection in _deviations follows a point's own parameter, which in a
    tight rounded turn may settle on a farther branch: an upper bound, not the distance.)"""
    from scipy.spatial import cKDTree

    a, b = sp.breaks[0], sp.breaks[-1]
    us = np.linspace(a, b, max(int(np.ceil((b - a) / step)), 1) + 1)
    _, j = cKDTree(sp(us)).query(X)
    u = us[j]
    for _ in range(4):
        du, dist = _newton_foot(sp, X, u)
        un = sp.wrap(np.clip(u + du, us[j] - step, us[j] + step))
        u = np.where(np.linalg.norm(sp(un) - X, axis=1) <= dist, un, u)
    return np.linalg.norm(sp(u) - X, axis=1)


def _turning(sp: _Spline, per_span: int = 8) -> float:
    """Total turning of the curve (rad): the integral of curvature over arc length, by
    Gauss-Legendre on every span."""
    uq, wq = _span_gauss(sp.breaks, per_span)
    d1, d2 = sp(uq, 1), sp(uq, 2)
    speed2 = np.maximum(np.einsum("ij,ij->i", d1, d1), 1e-300)
    return float((np.linalg.norm(np.cross(d1, d2), axis=1) / speed2 * wq).sum())


def _relax(pb: _Problem, near: _Spline, u_n: np.ndarray, band: np.ndarray, r_min: float,
           inset: float) -> tuple[_Spline, np.ndarray]:
    """The curve ``near`` made as calm as ``band`` (mm, per point) lets it; ``near`` must
    keep r_min and lie within the bands.

    ``_calm`` straightens the curve inside the bands (counting a point from ``inset`` inside
    its band); then around every point outside its band, and every span tighter than r_min,
    the calm curve's poles go back towards ``near``'s (same knots; shares halved, faded from
    pole to pole) until neither is left. ``near`` itself is inside every band and keeps
    r_min, so this ends, and no point is ever farther from the result than its band.
    """
    calm, u_c = _calm(pb, near, u_n, band, r_min, inset)
    alpha = np.ones(near.n_poles)  # each pole's share of the calm curve
    for _ in range(FIT_RELAX_ROUNDS):
        sp = near.with_poles(near.P + alpha[:, None] * (calm.P - near.P))
        ua, ub = pb.correct(sp, u_n), pb.correct(sp, u_c)
        ra, rb = pb.residual(sp, ua), pb.residual(sp, ub)
        u = np.where(ra <= rb, ua, ub)
        over = np.minimum(ra, rb) > band
        viol = _rmin.violations(sp, r_min)
        if not over.any() and not viol.any():
            return sp, u
        if not alpha.any():
            break
        spans = np.union1d(sp.span_of(u[over]), np.flatnonzero(viol))
        alpha = _halve(alpha, _span_poles(sp, spans), near.periodic)
    return near, u_n


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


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


def _rounded_problem(pb: _Problem, r_min: float, margin: float, tol: float) -> tuple[_Problem, np.ndarray, np.ndarray]:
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
    return _Problem(T, pb.k, pb.periodic, FIT_ROUND_KEEP * tol), index, e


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
