"""The poles as a cone program: the curve keeping r_min nearest the points, or calmest within bands.

With the knots, the points' parameters ``u`` and a unit tangent ``t0`` at every sample held,
both questions the fit asks where r_min binds are convex in the poles Q:

- the radius: a curve whose speed |c'| is at least v and whose |c''| is at most v^2 / r has
  a radius of at least r (radius = |c'|^3 / |c' x c''| >= |c'|^2 / |c''|). The speed bound is
  met through the linear t0 . c' >= v (which implies it); |c''| <= v^2 / r is a second-order
  cone. Both are asked at FIT_CONE_SAMPLES samples per knot span, the knots included, a
  little tighter than r_min (FIT_CONE_RADIUS_MARGIN), and the certificate of
  :mod:`fabkernel.curves._rmin`, which sees between the samples, decides afterwards;
- the distance: a sum of weighted squares of the points' residuals c(u_i) - p_i, and where a
  band is given, every residual inside its band (one second-order cone per point);
- the shape between the points: a bending energy, the integral of |c''|^2.

So each is one convex problem, solved to its optimum by an interior-point method (Clarabel)
in a few tens of iterations whatever the start. The pull it replaced moved the poles by damped
Gauss-Newton steps against a penalty on the radius, and took 150 steps per penalty weight.
The caller updates ``u`` (projection) and ``t0`` (the new curve's tangents) and solves again
while that brings the curve nearer (:func:`.calm._nearest`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from fabkernel.curves._bspline import _Spline
from .lsq import _span_gauss

#: Samples of the radius conditions per knot span, the knots included: a cubic's radius is
#: often smallest at a knot, and between the samples the certificate decides.
FIT_CONE_SAMPLES = 4
#: ... asked this much tighter than r_min, so that the certificate passes between them.
FIT_CONE_RADIUS_MARGIN = 1.03
#: The solver stops once its duality gap is this small (relative and in the objective's own
#: units); its feasibility tolerance stays at its default, so the conditions hold tight.
FIT_CONE_GAP = 1e-6
#: The speed the tangent condition asks (the parameter is about arc length, speed about 1).
FIT_CONE_SPEED = 0.95


def _kron3(M: sps.spmatrix) -> sps.csc_matrix:
    """A scalar matrix acting on each coordinate of the poles (pole j's coordinate a at 3 j + a)."""
    return sps.kron(sps.csr_matrix(M), sps.identity(3), format="csc")


def _samples(sp: _Spline, per_span: int) -> np.ndarray:
    b = sp.breaks
    s = np.arange(per_span) / per_span
    uc = (b[:-1, None] + np.diff(b)[:, None] * s[None, :]).ravel()
    return uc if sp.periodic else np.r_[uc, b[-1]]


def tangents(sp: _Spline, on: _Spline | None = None, per_span: int = FIT_CONE_SAMPLES) -> np.ndarray:
    """The curve's unit tangents at the samples the cone program asks its conditions at, on
    the knots of ``on`` (its own if not given)."""
    d = sp(_samples(sp if on is None else on, per_span), 1)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return d / np.where(n > 0, n, 1.0)


class Cone:
    """One cone program on ``sp``'s knots: minimise sum weight_i |c(u_i) - X_i|^2 + bending *
    int |c''|^2 under the radius conditions at the samples (tangents ``t0`` from
    :func:`tangents`) and, with ``banded``, |c(u_i) - X_i| <= band_i for the bands given to
    :meth:`solve`. Made once and solved for as many bands as asked (the ladder's rungs)."""

    def __init__(self, X: np.ndarray, sp: _Spline, u: np.ndarray, r_min: float, t0: np.ndarray, weight: np.ndarray,
                 bending: float, banded: bool = False, per_span: int = FIT_CONE_SAMPLES):
        import clarabel

        self.sp = sp
        N = len(X)
        uc = _samples(sp, per_span)
        nc = len(uc)
        A = sp.design(u)
        D1, D2 = sp.design_deriv(uc, 1), sp.design_deriv(uc, 2)
        uq, wq = _span_gauss(sp.breaks, max(sp.k - 1, 1))
        F = sps.diags(np.sqrt(bending * wq)) @ sp.design_d2(uq)
        # objective 1/2 x^T H x + g^T x, the same scalar matrix on every coordinate
        self.H = sps.triu(_kron3(2.0 * (A.T @ sps.diags(weight) @ A + F.T @ F)), format="csc")
        self.g = -2.0 * (A.T @ (weight[:, None] * X)).ravel()
        # conic rows, s = b - G x in the cone: speed t0 . c' - v >= 0 ...
        v = FIT_CONE_SPEED
        T = sps.csr_matrix((t0.ravel(), (np.repeat(np.arange(nc), 3), np.arange(3 * nc))), shape=(nc, 3 * nc))
        G = [-(T @ _kron3(D1))]
        h = [np.full(nc, -v)]
        cones = [clarabel.NonnegativeConeT(nc)]
        # ... |c''| <= v^2 / r: (v^2 / r, -c'') in a cone of dimension 4 per sample ...
        G.append(_lift(nc) @ _kron3(D2))
        hc = np.zeros(4 * nc)
        hc[::4] = v * v / (FIT_CONE_RADIUS_MARGIN * r_min)
        h.append(hc)
        cones += [clarabel.SecondOrderConeT(4)] * nc
        # ... and |c(u_i) - X_i| <= band_i: (band_i, X_i - c(u_i)), the bands filled in by solve
        if banded:
            G.append(_lift(N) @ _kron3(A))
            hb = np.zeros((N, 4))
            hb[:, 1:] = X
            h.append(hb.ravel())
            cones += [clarabel.SecondOrderConeT(4)] * N
        self.G, self.h, self.cones = sps.vstack(G, format="csc"), np.concatenate(h), cones
        self._band_rows = len(self.h) - 4 * N + 4 * np.arange(N) if banded else None
        self._solver = None

    def solve(self, band: np.ndarray | None = None) -> _Spline | None:
        """The optimal curve (within ``band``, mm per point, if the program is banded), or None
        if the solver finds none (the conditions cannot all be met with these knots,
        parameters and tangents)."""
        import clarabel

        h = self.h
        if self._band_rows is not None:
            h = h.copy()
            h[self._band_rows] = band
        if self._solver is None or not self._solver.is_data_update_allowed():
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            settings.tol_gap_abs = settings.tol_gap_rel = FIT_CONE_GAP
            self._solver = clarabel.DefaultSolver(self.H, self.g, self.G, h, self.cones, settings)
        else:
            # another rung: only the bands change, and the solver keeps what it set up
            self._solver.update(b=h)
        sol = self._solver.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        Q = np.asarray(sol.x).reshape(-1, 3)
        if not np.isfinite(Q).all():
            return None
        return self.sp.with_poles(Q)


def _lift(n: int) -> sps.csr_matrix:
    """Rows 4 i + 1 .. 4 i + 3 of a cone of dimension 4 per item from 3 rows per item."""
    return sps.csr_matrix((np.ones(3 * n), ((np.arange(n)[:, None] * 4 + 1 + np.arange(3)).ravel(), np.arange(3 * n))),
                          shape=(4 * n, 3 * n))


def solve(X: np.ndarray, sp: _Spline, u: np.ndarray, r_min: float, t0: np.ndarray, weight: np.ndarray,
          bending: float) -> _Spline | None:
    """:class:`Cone` without bands, made and solved once."""
    return Cone(X, sp, u, r_min, t0, weight, bending).solve()
