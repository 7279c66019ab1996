"""The nearest curve keeping r_min, sought in rounds, and the calm curves on the ladder of tolerances."""

from __future__ import annotations

import numpy as np

from fabkernel.curves import _rmin
from fabkernel.curves._bspline import _Spline
from .lsq import _Problem, _deviations, _newton_foot, _span_gauss
from .rounding import FIT_BEAM_FACTOR, _fit_rounded
from .pull import _halve, _huber_sum, _pull, _pulled, _span_poles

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
