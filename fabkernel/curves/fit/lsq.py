"""Least squares with adaptive knots: the tol fit, and the projections of the points on a curve."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
from scipy.sparse.linalg import spsolve

from fabkernel.curves._bspline import _Spline
from fabkernel.errors import GeometryError

#: Two points closer than this (mm) count as one place: lengths below it are "zero".
FIT_ZERO_LENGTH_MM = 1e-9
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
