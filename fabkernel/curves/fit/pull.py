"""The pull: the poles moved to the curve nearest the points that keeps r_min (damped Gauss-Newton on a band)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
from scipy.sparse.linalg import spsolve

from fabkernel.curves import _rmin
from fabkernel.curves._bspline import _Spline
from .lsq import _Problem, _span_gauss
from .rounding import _reseat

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
#: The calm curve's weights, of the radius penalty and of the distance beyond the bands
#: alike: one more than the pull's, for the bands.
FIT_CALM_WEIGHTS = FIT_PULL_WEIGHTS + (1000.0,)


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


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)
