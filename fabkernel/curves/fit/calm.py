"""The nearest curve keeping r_min, sought in rounds, and the calm curves on the ladder of tolerances."""

from __future__ import annotations

import numpy as np

from fabkernel.curves import _rmin
from fabkernel.curves._bspline import _Spline
from .lsq import _Problem, _deviations, _newton_foot, _span_gauss
from . import cone
from .rounding import FIT_BEAM_FACTOR, FIT_ROUND_MARGINS, _fit_rounded, _reseat

#: The calm curves' bending energy has a smoothing length of this share of r_min: features
#: shorter than a bend radius are what a calmer curve leaves out.
FIT_CALM_SIGMA = 0.5
#: Where r_min forces the curve off the movement, it may lie this share of tol farther than
#: the nearest curve: room for the calm curve to pass (the nearest curve's own distance is
#: what no curve keeping r_min, as found by the cone program, improves on).
FIT_FORCED_SLACK = 0.2
#: The nearest curve is a sum of squares up to this share of r_min (2.5 mm at r_min 127) and
#: grows only linearly beyond (Huber, by reweighting): points a turn forces far away do not
#: drag the curve off the points it can still reach.
FIT_NEAREST_HUBER = 0.02
#: Bending weight of the nearest curve, as (share of the Huber length)^2 per mm of r_min: it
#: only decides the shape where neither a point nor the radius does (between the points).
FIT_NEAREST_FAIR = 0.1
#: The nearest curve is sought in rounds (_nearest): each a cone program from the parameters
#: and tangents of the curve before; a round is kept if it lowers the Huber sum, and the
#: rounds go on while one lowers it by at least FIT_NEAREST_GAIN, FIT_NEAREST_ROUNDS at most.
FIT_NEAREST_ROUNDS = 4
FIT_NEAREST_GAIN = 0.01
#: The rounded curve the nearest curve starts from is fitted to the walker's path as for this
#: tol (mm), whatever tol was asked, so that the nearest curve, and every rung of the ladder
#: made from it, is the same for every tol.
FIT_NEAREST_TOL_MM = 1.0
#: Knot spacing of the nearest curve, and so of every rung of the ladder, as a share of
#: r_min. (The rounded curve it starts from has knots a quarter of r_min apart, which a
#: least-squares cubic needs to follow the walker's curvature; the cone program holds the
#: radius itself and needs no such margin.) On the windows of bench_curves_fit a half kept
#: every test of the fit and halved the poles; a whole one lost tol 2 beside a rounded corner.
#: Where the walker turns at its full rate for long, no cubic on these knots keeps the
#: tangents the cone program is given (at r_min 350 on most of bench_curves_tol's HDM arm
#: curves): there the rounded curve's own knots are taken.
FIT_NEAREST_SPAN = 0.5
#: The cone program asks |c''| <= v^2 / (m r_min) (v FIT_CONE_SPEED, m FIT_CONE_RADIUS_MARGIN:
#: a radius of at least 1.14 r_min where the speed is v), tighter than the walker's own turns
#: at its first margin (1.05 r_min); where the walker turns at that rate for long no curve
#: near its tangents meets the condition. Then the walk is made again at this margin, whose
#: curve meets it.
FIT_NEAREST_WIDE_WALK = 1.2
#: What tol decides where r_min shapes the curve is how calm it may be, and the calm curves
#: are made on this ladder of tolerances (mm, doubling), each from the nearest curve,
#: whatever tol was asked: a tol takes the calmest rung that keeps within its bands. Every
#: tol then chooses from the same curves, and a smaller tol can never take a calmer or a
#: farther one (_calm_ladder). Above the top rung tol makes no calmer curve.
FIT_CALM_LADDER_MM = tuple(2.0**j for j in range(9))
#: A rung is taken only if it is calmer than the rung taken before it by this share of its
#: turning (less would be within what two ways of measuring turning differ by), and no
#: nearer the points on the mean.
FIT_LADDER_CALMER = 1e-3
#: A rung's residuals are held this share inside their bands: room for the solver's own
#: tolerance.
FIT_CALM_INSIDE = 1e-4
#: Inside its band a point still pulls the calm curve with this weight (against 1 for the
#: nearest curve): enough to make the optimum unique, too little to undo the calming.
FIT_CALM_PULL = 1e-2
#: Sample spacing (mm of parameter, about arc length) of the search for each point's nearest
#: place on a rung (_distances).
FIT_LADDER_SAMPLE_MM = 2.0


def _nearest(pb: _Problem, r_min: float, name: str) -> tuple[_Spline, np.ndarray]:
    """The curve nearest the points that keeps r_min (whatever tol), on the walker's rounded
    curve's knots: the cone program solved from the rounded curve's parameters and tangents,
    then again from each result's, while that lowers the Huber sum (FIT_NEAREST_GAIN).

    The cone program only needs the rounded curve's parameters and tangents, not its radius:
    the walker's first path is taken as it is. If no round comes nearer from it, the walk is
    made again at FIT_NEAREST_WIDE_WALK and the nearer of the two kept; if neither keeps
    r_min, the rounding walks again with wider radii until its own curve keeps r_min, the
    answer then if the rounds still fail."""
    def walked(margins, strict=False):
        return _nearest_rounds(pb, *_fit_rounded(pb, r_min, name, tol=FIT_NEAREST_TOL_MM, margins=margins,
                                                 strict=strict), r_min)

    best = walked(FIT_ROUND_MARGINS[:1])
    if not best[2]:
        # no round came nearer: the walker turned at its full rate for long, faster than the
        # cone's sufficient condition on |c''| allows; walk wide enough that its curve meets it
        wide = walked((FIT_NEAREST_WIDE_WALK,))
        if wide[2] is not None and wide[3] < best[3]:
            best = wide
    if best[2] is None:
        # both walks' curves broke r_min (kept None): the strict walk goes on from the margins
        # not walked yet
        best = walked(tuple(m for m in FIT_ROUND_MARGINS if m not in (FIT_ROUND_MARGINS[0], FIT_NEAREST_WIDE_WALK)),
                      strict=True)
    return best[0], best[1]


def _nearest_knots(rounded: _Spline, r_min: float) -> _Spline:
    """Even knots FIT_NEAREST_SPAN * r_min apart on the rounded curve's parameter (about its
    arc length)."""
    a, b = rounded.breaks[0], rounded.breaks[-1]
    n = max(int(np.ceil((b - a) / (FIT_NEAREST_SPAN * r_min))), rounded.k + 1 if rounded.periodic else 1)
    return _Spline(np.linspace(a, b, n + 1), rounded.k, rounded.periodic)


def _nearest_rounds(pb: _Problem, sp: _Spline, u: np.ndarray, r_min: float):
    """The rounds of _nearest from the rounded curve ``sp``: (curve, parameters, rounds kept,
    Huber sum), rounds kept None if ``sp`` breaks r_min and no round mended it."""
    knots = _nearest_knots(sp, r_min)
    dev, u = _deviations(pb, sp, u)
    kept = 0 if not _rmin.violations(sp, r_min).any() else None
    cost = _huber_sum(dev, r_min) if kept is not None else np.inf
    hub = FIT_NEAREST_HUBER * r_min
    fair = (FIT_NEAREST_FAIR * hub) ** 2 * r_min
    # the first round on the even knots, or where no curve on them follows the rounded curve's
    # tangents closely enough or comes nearer, on the rounded curve's own; the rounds after on
    # the knots taken
    spaced = (knots, sp)
    for _ in range(FIT_NEAREST_ROUNDS):
        # Huber by reweighting: a point beyond hub counts as hub * d, not d^2
        weight = np.where(dev > hub, hub / np.maximum(dev, 1e-12), 1.0)
        found = None
        for on in spaced:
            new = cone.solve(pb.X, on, u, r_min, cone.tangents(sp, on), weight, fair)
            if new is None or _rmin.violations(new, r_min).any():
                continue
            # the curve moved farther than a projection step follows a point's foot
            dev2, u2 = _deviations(pb, new, _reseat(pb, new, u, r_min))
            cost2 = _huber_sum(dev2, r_min)
            if cost2 < cost:
                found = new, u2, dev2, cost2
                break
        if found is None:
            break
        gain = 1.0 - found[3] / cost
        sp, u, dev, cost = found
        spaced = (sp,)
        kept = (kept or 0) + 1
        if gain < FIT_NEAREST_GAIN:
            break
    return sp, u, kept, cost


def _huber_sum(dev: np.ndarray, r_min: float) -> float:
    """What the nearest curve makes small: squares up to FIT_NEAREST_HUBER * r_min, linear beyond."""
    c = FIT_NEAREST_HUBER * r_min
    return float(np.where(dev <= c, dev * dev, c * (2.0 * dev - c)).sum())


def _calm_bending(pb: _Problem, r_min: float) -> float:
    """The bending weight of a calm curve: a smoothing length of FIT_CALM_SIGMA * r_min."""
    return FIT_BEAM_FACTOR * (FIT_CALM_SIGMA * r_min) ** 4 / pb.h


def _calm_ladder(pb: _Problem, near: _Spline, u_n: np.ndarray, r_min: float) -> tuple[_Spline, np.ndarray]:
    """What tol decides where r_min has already shaped the curve: how calm it may be.

    The nearest curve (``_nearest``) hugs the points as closely as r_min lets it and is the
    same whatever tol. For a tolerance t each point has a band: t, or, where the nearest
    curve is farther (there r_min forces the curve away), that distance plus
    FIT_FORCED_SLACK * t. The bands of a smaller t lie inside those of a larger one.

    The calm curves are made on FIT_CALM_LADDER_MM, not at tol: rung tau is the calmest curve
    within tau's bands, the cone program with a bending energy of smoothing length
    FIT_CALM_SIGMA * r_min, every residual held inside its band, on the nearest curve's knots,
    parameters and tangents. The nearest curve meets every rung's conditions, so every rung
    has a solution, and since the bands grow with tau a higher rung is never less calm by the
    program's own measure. The ladder is the same for every tol; tol only says how far up it
    goes: every rung up to tol keeps within tol's bands, and above tol the climb goes on while
    a rung still does. The curve returned is the last rung on the way that was calmer than the
    one taken before it and no nearer the points on the mean (the nearest curve is the first
    taken). A larger tol climbs at least as far, so it takes the same curve or a later one: no
    less calm and no nearer the points on the whole, whatever the data.

    The worst point is not held so: where r_min forces the curve far off, a calmer curve may
    cut across the deepest forced stretch and come nearer its worst point than the nearest
    curve does (the nearest curve is nearest on the whole, not at every point).
    """
    dev_n, u_n = _deviations(pb, near, u_n)
    # each point's band is measured from its nearest place on the whole curve, where the
    # projection near its own parameter may have settled on a farther branch
    u_f, d_f = _feet(near, pb.X)
    u_n = np.where(d_f < dev_n, u_f, u_n)
    dev_n = np.minimum(d_f, dev_n)
    tol_band = np.maximum(pb.tol, dev_n + FIT_FORCED_SLACK * pb.tol)
    best, u_best, taken = near, u_n, _ladder_measures(pb, near)
    program = cone.Cone(pb.X, near, u_n, r_min, cone.tangents(near), np.full(len(pb.X), FIT_CALM_PULL),
                        _calm_bending(pb, r_min), banded=True)
    for tau in FIT_CALM_LADDER_MM:
        # held a little inside, for the solver's own tolerance
        sp = program.solve(np.maximum(tau, dev_n + FIT_FORCED_SLACK * tau) * (1.0 - FIT_CALM_INSIDE))
        if sp is None or _rmin.violations(sp, r_min).any():
            break
        dev, u = _deviations(pb, sp, u_n)
        if tau > pb.tol and (dev > tol_band).any():
            break
        m = _ladder_measures(pb, sp)
        if m[1] <= taken[1] * (1.0 - FIT_LADDER_CALMER) and m[0] >= taken[0]:
            best, u_best, taken = sp, u, m
    return best, u_best


def _ladder_measures(pb: _Problem, sp: _Spline) -> tuple[float, float]:
    """(mean distance of the points to the curve (mm), each to the nearest place on the whole
    curve (_distances); total turning (rad))."""
    return (float(_distances(sp, pb.X).mean()), _turning(sp))


def _distances(sp: _Spline, X: np.ndarray, step: float = FIT_LADDER_SAMPLE_MM) -> np.ndarray:
    """Each point's distance to the nearest place on the whole curve (:func:`_feet`)."""
    return _feet(sp, X, step)[1]


def _feet(sp: _Spline, X: np.ndarray, step: float = FIT_LADDER_SAMPLE_MM) -> tuple[np.ndarray, np.ndarray]:
    """Each point's nearest place on the whole curve: (its parameter, its distance). The
    nearest of samples ``step`` apart in the parameter (about arc length), then Newton steps
    within a sample spacing of it. (The projection in _deviations follows a point's own
    parameter, which in a tight rounded turn may settle on a farther branch: an upper bound,
    not the distance.)"""
    from scipy.spatial import cKDTree

    a, b = sp.breaks[0], sp.breaks[-1]
    us = np.linspace(a, b, max(int(np.ceil((b - a) / step)), 1) + 1)
    _, j = cKDTree(sp(us)).query(X)
    u = us[j]
    for _ in range(4):
        du, dist = _newton_foot(sp, X, u)
        un = sp.wrap(np.clip(u + du, us[j] - step, us[j] + step))
        u = np.where(np.linalg.norm(sp(un) - X, axis=1) <= dist, un, u)
    return u, np.linalg.norm(sp(u) - X, axis=1)


def _turning(sp: _Spline, per_span: int = 8) -> float:
    """Total turning of the curve (rad): the integral of curvature over arc length, by
    Gauss-Legendre on every span."""
    uq, wq = _span_gauss(sp.breaks, per_span)
    d1, d2 = sp(uq, 1), sp(uq, 2)
    speed2 = np.maximum(np.einsum("ij,ij->i", d1, d1), 1e-300)
    return float((np.linalg.norm(np.cross(d1, d2), axis=1) / speed2 * wq).sum())
