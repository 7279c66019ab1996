"""The walker's rounded curve: its path as fit targets, fitted on even knots, stiffened locally as the last resort."""

from __future__ import annotations

import numpy as np
from numba import njit

from fabkernel.curves import _pursuit, _rmin
from fabkernel.curves._bspline import _Spline
from fabkernel.errors import GeometryError
from .lsq import FIT_ZERO_LENGTH_MM, _Problem, _fit_tol, _grow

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


def _fit_rounded(pb: _Problem, r_min: float, name: str, tol: float | None = None,
                 margins: tuple[float, ...] = FIT_ROUND_MARGINS, strict: bool = True) -> tuple[_Spline, np.ndarray]:
    """Fit the rounded path (within FIT_ROUND_KEEP of ``tol``, pb.tol if not given), walked at
    each of ``margins`` in turn while the spline's own overshoot still breaks r_min, and
    smoothed locally only as the last resort. Not ``strict``: the curve of the walk at the
    first margin, whatever its radius."""
    for walk in margins if strict else margins[:1]:
        pt, idx, e = _rounded_problem(pb, r_min, walk, pb.tol if tol is None else tol)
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
        if not strict or not _rmin.violations(sp, r_min).any():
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


def _nearest_in_window(S: np.ndarray, X: np.ndarray, start: np.ndarray, reach: int, lo: int, hi: int,
                       wrap: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For each point X[i], the index of the nearest of the samples S[start[i] - reach ..
    start[i] + reach] (clipped to [lo, hi], or wrapped round all of S) and its distance; of
    samples equally near, the first in the window. Every sample of every window is measured,
    in compiled code (:func:`_window_scan`)."""
    near, d2 = _window_scan(np.ascontiguousarray(S, float), np.ascontiguousarray(X, float),
                            np.asarray(start, np.int64), int(reach), int(lo), int(hi), bool(wrap))
    return near, np.sqrt(d2)


@njit(cache=True, nogil=True)
def _window_scan(S, X, start, reach, lo, hi, wrap):
    n = S.shape[0]
    near = np.empty(X.shape[0], np.int64)
    best = np.empty(X.shape[0])
    for i in range(X.shape[0]):
        bd, bc = np.inf, 0
        for o in range(-reach, reach + 1):
            c = start[i] + o
            c = c % n if wrap else min(max(c, lo), hi)
            dx, dy, dz = S[c, 0] - X[i, 0], S[c, 1] - X[i, 1], S[c, 2] - X[i, 2]
            d = dx * dx + dy * dy + dz * dz
            if d < bd:
                bd, bc = d, c
        near[i], best[i] = bc, bd
    return near, best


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
