"""Fit cleaned motion trajectories with exact, bendable B-spline design curves.

:func:`fit` turns an (N, 3) polyline in mm into a :class:`DesignCurve`: ONE
``Geom_BSplineCurve`` wrapped in a build123d ``Edge``, plus a :class:`FitReport`.

Algorithm (all numerics in numpy/scipy, OCC only stores the result), one module a step:
:mod:`.lsq` (steps 1-2), :mod:`.rounding` (the walker's rounded curve of step 3),
:mod:`.cone` (the cone program of steps 3-4), :mod:`.calm` (the nearest curve in rounds and
the ladder of step 4), :mod:`.results` (what is returned); this module checks the input and
verifies (step 5).

1. Chord-length parameter ``u`` (mm), so ``|c''|`` is about the curvature.
2. Least-squares B-spline with adaptive knots: start coarse, solve, correct the point
   parameters by projection, and halve every knot span holding a point farther than ``tol``;
   repeat until every point is within ``tol``. Few poles, where the movement needs them.
3. ``r_min``: if the certificate finds a knot span tighter than ``r_min``, the movement is
   rounded geometrically (:mod:`fabkernel.curves._pursuit`): a walker whose heading turns no
   faster than 1 / r_min follows the cleaned points, starts tight turns early enough to round
   them on their inside, and is back on the movement soon after. Its path lags the movement
   by 5-15 mm even where it is gentle, so it only gives the parameter (its arc length), the
   points' places on it and its tangents. With those held, the curve nearest the points
   (Huber least squares) that keeps ``r_min`` is a convex problem in the poles
   (:mod:`.cone`: the speed bound along the tangents is linear, the bound on ``|c''|`` a
   second-order cone), solved to its optimum on even knots ``r_min / 2`` apart; the
   parameters and tangents are then taken from the result and the problem solved again,
   while that brings the curve nearer. All of it is the same whatever ``tol``.
4. What ``tol`` decides there (:func:`.calm._calm_ladder`): how calm the curve may be. For a
   tolerance t each point may lie within t, or, where the nearest curve is farther (what
   ``r_min`` forces), within that distance plus a fifth of t. The calm curves are the
   calmest within those bands (the cone program again: least bending at a smoothing length
   of ``r_min / 2``, every point held inside its band), on a fixed ladder of t (1 to 256
   mm, doubling), whatever ``tol`` was asked; ``tol`` says how far up the ladder the curve
   may go. So every ``tol`` chooses among the same curves, and a smaller ``tol`` never gives
   a calmer curve nor one farther from the points on the mean. No point is ever farther than
   its band. The points beyond ``tol`` are reported as :class:`ForcedStretch` es: there no
   curve keeping ``r_min`` (that the cone program finds) comes within ``tol``.
5. Both guarantees are verified on the final curve: deviation by projecting every point
   (the parametric residual is an upper bound on the distance), radius by the polynomial
   certificate (Bernstein bounds, no sampling gap) plus dense sampling for the reported value.
   If ``r_min`` cannot be reached, :class:`~fabkernel.errors.GeometryError` names the curve,
   the place and the radius reached.
"""

from __future__ import annotations

import numpy as np

from fabkernel.curves import _rmin
from fabkernel.curves._bspline import _Spline, _to_edge
from fabkernel.errors import GeometryError, InputError

from .calm import FIT_FORCED_SLACK, _calm_ladder, _distances, _nearest
from .lsq import FIT_ZERO_LENGTH_MM, _arc_length_table, _deviations, _fit_tol, _Problem
from .results import DesignCurve, FitReport, ForcedStretch
from .rounding import _fit_rounded

__all__ = ["DesignCurve", "FitReport", "ForcedStretch", "fit"]
# (_Problem, _Spline, _fit_rounded, _nearest and FIT_FORCED_SLACK are imported here for the
# tests and benchmarks that measure the fit's own stages)

#: Closed input whose last point is within this distance (mm) of the first repeats the first.
FIT_CLOSE_REPEAT_MM = 1e-6
#: Forced stretches separated by at most this many points within tol are reported as one.
FIT_STRETCH_GAP = 2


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
