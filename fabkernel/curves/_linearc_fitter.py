"""Local minimax moves of the line-arc fit: repair, reduce, refine (private to :mod:`fabkernel.curves.bending`)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from fabkernel.curves._linearc_geom import (
    MAX_BEND_DEG,
    OPT_MAX_POINTS,
    TOL_MARGIN,
    _fillet,
    _fillet_dist,
)
from fabkernel.errors import GeometryError


#: Bounds on the reduce pass: a bend deletion whose optimiser has not brought the local objective
#: (deviation plus penalties) below factor x aim after that many evaluations is given up.
#: Measured on the 14 climber curves at both edge sizes (tol 40 mm; 616 attempts, 73 succeed)
#: and the 82 mocap benchmark curves (tol 10 mm; 679 attempts, 56 succeed): the slowest
#: successful deletion was at 7.3 x aim after 50 evaluations, 3.7 after 100 and 2.7 after 150,
#: each bound below leaves a factor of 1.3 or more above that. Failing deletions are the bulk of
#: the fit's time (nine of ten attempts fail, most after the optimiser's full budget); these
#: bounds stop 35-47 % of all their evaluations and lost no success on either set. Giving up
#: only loses a deletion (a bend stays): tolerance and clamp are unaffected.
REDUCE_SCREEN = ((50, 10.0), (100, 5.0), (150, 3.5))


class _Hopeless(Exception):
    """Raised inside the optimiser when a screened bend deletion cannot succeed."""


class _Fitter:
    """State of the line-arc fit: IPs, their anchor indices on the design, per-point deviation."""

    def __init__(self, D: np.ndarray, r: float, clamp: float, tol: float, ips: list):
        self.D = D
        self.r = r
        self.clamp = clamp
        self.tol = tol
        self.aim = tol * TOL_MARGIN
        self.h = float(np.linalg.norm(D[1] - D[0]))
        self.tree = cKDTree(D)
        self.stride = max(1, int(round(min(tol / 2.0, 4.0) / max(self.h, 1e-9))))
        self.ips = [np.asarray(p, float).copy() for p in ips]
        _, near = self.tree.query(np.asarray(self.ips))
        anc = [0]
        for j in near[1:-1]:
            anc.append(min(max(int(j), anc[-1] + 1), len(D) - 2))
        anc.append(len(D) - 1)
        self.anc = anc
        self.dev = np.zeros(len(D))
        self.update_dev(0, len(self.ips) - 1)

    @property
    def n(self) -> int:
        return len(self.ips)

    # local evaluation -------------------------------------------------------------------
    def update_dev(self, i0: int, i1: int) -> None:
        """Recompute the deviation of design points from anchor i0-1 to anchor i1+1."""
        lo, hi = max(i0 - 3, 0), min(i1 + 3, self.n - 1)
        f = _fillet(np.asarray(self.ips[lo : hi + 1]), self.r)
        a, b = self.anc[max(i0 - 1, 0)], self.anc[min(i1 + 1, self.n - 1)]
        for s in range(a, b + 1, 1024):
            e = min(s + 1024, b + 1)
            self.dev[s:e] = _fillet_dist(self.D[s:e], f)

    def evaluator(self, i0: int, i1: int, ips: list | None = None):
        """f(x) -> (objective, deviation, violation) when IPs i0..i1 take coordinates x.

        Measures design points from anchor i0-1 to anchor i1+1 (decimated) against the local
        centreline, centreline samples of the straights and arcs next to the moved IPs against
        the design, and the clamp / end straight and bend-angle constraints of those segments.
        """
        ips = self.ips if ips is None else ips
        n = len(ips)
        lo, hi = max(i0 - 2, 0), min(i1 + 2, n - 1)
        a, b = self.anc[max(i0 - 1, 0)], self.anc[min(i1 + 1, n - 1)]
        stride = max(self.stride, (b - a) // OPT_MAX_POINTS + 1)
        P = self.D[a : b + 1 : stride]
        base = np.asarray(ips[lo : hi + 1], dtype=float)
        segs = np.arange(max(i0 - 1, 0) - lo, min(i1, n - 2) - lo + 1)  # segments touching moved IPs
        need = np.where((segs + lo == 0) | (segs + lo == n - 2), 0.0, self.clamp)
        bends = np.array([j - lo - 1 for j in range(max(i0 - 1, 1), min(i1 + 1, n - 2) + 1)], dtype=int)
        half_h2 = (self.h / 2.0) ** 2
        r, aim, tree = self.r, self.aim, self.tree
        g_line = np.linspace(0.0, 1.0, 9)[:, None, None]
        g_arc = np.linspace(0.0, 1.0, 7)[None, :]
        max_deg = MAX_BEND_DEG

        m0, m1 = i0 - lo, i1 - lo + 1
        p_mean = P.mean(axis=0) if len(P) else np.zeros(3)
        Pc = P - p_mean
        p2 = np.einsum("ij,ij->i", Pc, Pc)[:, None]
        K = len(base) - 1
        tt = np.zeros(K + 1)
        lim = math.radians(179.9)
        big_deg = math.radians(max_deg)
        two_pi = 2.0 * math.pi
        g_l = g_line[:, 0, 0][None, :, None]  # (1,9,1)
        g_a = g_arc[0]

        def fun(x):
            # the same quantities as _fillet + _fillet_dist, with fewer array operations: the
            # arcs' end points are end points of the straights next to them, so an arc only
            # needs its inside (angle within [0, theta]); outside it the straights are nearer
            pts = base.copy()
            if x is not None and len(x):
                pts[m0:m1] = np.asarray(x).reshape(-1, 3)
            vec = pts[1:] - pts[:-1]
            seg = np.sqrt(np.einsum("ij,ij->i", vec, vec))
            d = vec / np.maximum(seg, 1e-300)[:, None]
            din, dout = d[:-1], d[1:]
            cos = np.clip(np.einsum("ij,ij->i", din, dout), -1.0, 1.0)
            theta = np.arccos(cos)
            t = r * np.tan(np.minimum(theta, lim) * 0.5)
            mid = pts[1:-1]
            t_in = mid - t[:, None] * din
            t_out = mid + t[:, None] * dout
            perp = dout - cos[:, None] * din
            u_dir = perp / np.maximum(np.sqrt(np.einsum("ij,ij->i", perp, perp)), 1e-300)[:, None]
            centre = t_in + r * u_dir
            tt[1:-1] = t
            straights = seg - tt[:-1] - tt[1:]
            viol = float(np.maximum(need - straights[segs], 0.0).sum())
            if K > 1:
                viol += float(np.maximum(theta - big_deg, 0.0).sum()) * (10.0 * 180.0 / math.pi)
            A = np.concatenate([pts[:1], t_out])
            AB = np.concatenate([t_in, pts[-1:]]) - A
            L2 = np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-300)
            dev = 0.0
            if len(P):
                # squared distances by dot products of P (centred on its mean: small numbers)
                Ac = A - p_mean
                PA = Pc @ Ac.T  # (n,K)
                PAB = Pc @ AB.T
                AAB = np.einsum("ij,ij->i", Ac, AB)
                q2 = p2 - 2.0 * PA + np.einsum("ij,ij->i", Ac, Ac)  # |P - A|^2
                proj = PAB - AAB  # (P - A).AB
                tl = np.clip(proj / L2, 0.0, 1.0)
                d2 = (q2 - tl * (2.0 * proj - tl * L2)).min(axis=1)
                if K > 1:
                    Cc = centre - p_mean
                    cu = np.einsum("ij,ij->i", Cc, u_dir)
                    cv = np.einsum("ij,ij->i", Cc, din)
                    xx = cu - Pc @ u_dir.T  # (P - C).(-u_dir)
                    yy = Pc @ din.T - cv
                    rho2 = xx * xx + yy * yy
                    z2 = np.maximum(p2 - 2.0 * (Pc @ Cc.T) + np.einsum("ij,ij->i", Cc, Cc) - rho2, 0.0)
                    inside = np.mod(np.arctan2(yy, xx), two_pi) <= theta
                    da = np.where(inside, z2 + (np.sqrt(rho2) - r) ** 2, np.inf).min(axis=1)
                    d2 = np.minimum(d2, da)
                dev = math.sqrt(max(float(d2.max()), 0.0))
            # centreline -> design on the moved part
            As, ABs = A[segs], AB[segs]
            samp = (As[:, None, :] + g_l * ABs[:, None, :]).reshape(-1, 3)
            if len(bends):
                al = theta[bends][:, None] * g_a  # (nb, 7)
                arc = centre[bends][:, None, :] + r * (
                    np.cos(al)[..., None] * (-u_dir[bends])[:, None, :] + np.sin(al)[..., None] * din[bends][:, None, :]
                )
                samp = np.concatenate([samp, arc.reshape(-1, 3)])
            dd, _ = tree.query(samp)
            dev = max(dev, float(np.sqrt(np.maximum(dd * dd - half_h2, 0.0)).max()))
            return dev + max(0.0, dev - aim) * 4.0 + 20.0 * viol, dev, viol

        return fun

    def optimise(self, movable: list[int], maxfev: int = 300, screen: tuple = ()) -> tuple[float, float]:
        """Move IPs ``movable`` (consecutive, interior) to minimise the local objective.

        ``screen``: ((evaluations, factor), ...): raise :class:`_Hopeless` (IPs unchanged) when
        after that many evaluations the best objective is still above factor x aim.
        """
        movable = [i for i in movable if 0 < i < self.n - 1]
        if not movable:
            fun = self.evaluator(1, 0)
            return fun(None)[1:]
        i0, i1 = movable[0], movable[-1]
        fun = self.evaluator(i0, i1)
        x0 = np.concatenate([self.ips[i] for i in movable])
        f0 = fun(x0)
        step = max(self.tol, 1.0) * 1.5
        simplex = np.vstack([x0] + [x0 + step * e for e in np.eye(len(x0))])
        marks = sorted((int(n), float(fac) * self.aim) for n, fac in screen)
        state = [0, math.inf]  # evaluations, best objective

        def objective(x):
            v = fun(x)[0]
            state[0] += 1
            state[1] = min(state[1], v)
            for n_ev, bound in marks:
                if state[0] == n_ev and state[1] > bound:
                    raise _Hopeless
            return v

        res = minimize(
            objective,
            x0,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "maxfev": maxfev * len(movable), "xatol": 0.05, "fatol": 0.02},
        )
        x = res.x if res.fun < f0[0] else x0
        for j, i in enumerate(movable):
            self.ips[i] = x[3 * j : 3 * j + 3].copy()
        self.fix_anchors(movable)
        return fun(x)[1:]

    def fix_anchors(self, movable: list[int]) -> None:
        for i in movable:
            a, b = self.anc[i - 1], self.anc[i + 1]
            if b - a < 2:
                continue
            seg = self.D[a + 1 : b]
            self.anc[i] = a + 1 + int(np.argmin(np.linalg.norm(seg - self.ips[i], axis=1)))

    def local_cost(self, i0: int, i1: int) -> tuple[float, float]:
        """(deviation, violation) around IPs i0..i1 as they stand."""
        return self.evaluator(max(i0, 1), min(i1, self.n - 2))(None)[1:]

    # edits ------------------------------------------------------------------------------
    def _snapshot(self):
        return [p.copy() for p in self.ips], list(self.anc)

    def _restore(self, snap):
        self.ips, self.anc = [p.copy() for p in snap[0]], list(snap[1])

    def try_delete(self, i: int, *, need_ok: bool) -> bool:
        """Delete IP i and re-optimise its neighbours.

        With ``need_ok`` the result must be within aim and without violations; otherwise it
        must merely not be worse (less violation, deviation within aim or not increased).
        """
        if not 0 < i < self.n - 1:
            return False
        snap = self._snapshot()
        dev0, viol0 = self.local_cost(i - 1, i + 1)
        del self.ips[i]
        del self.anc[i]
        try:
            dev1, viol1 = self.optimise([i - 1, i], screen=REDUCE_SCREEN if need_ok else ())
        except _Hopeless:
            self._restore(snap)
            return False
        # judge on the same neighbourhood, one IP wider
        dev1, viol1 = self.local_cost(i - 2, i + 1)
        if need_ok:
            ok = dev1 <= self.aim and viol1 <= 1e-6
        else:
            ok = viol1 < viol0 - 1e-6 and (dev1 <= self.aim or dev1 <= dev0 + 1e-9)
        if ok:
            self.update_dev(max(i - 2, 0), min(i + 1, self.n - 1))
            return True
        self._restore(snap)
        return False

    def insert(self, w: int) -> bool:
        """Add an IP at design point w (or next to it) and optimise it with its neighbours."""
        if w in self.anc:
            j = self.anc.index(w)
            left = w - self.anc[j - 1] if j > 0 else -1
            right = self.anc[j + 1] - w if j < self.n - 1 else -1
            w = w - left // 2 if left >= right else w + right // 2
        k = int(np.searchsorted(self.anc, w)) - 1
        k = min(max(k, 0), self.n - 2)
        if not self.anc[k] < w < self.anc[k + 1]:
            return False
        self.ips.insert(k + 1, self.D[w].copy())
        self.anc.insert(k + 1, w)
        i = k + 1
        dev, viol = self.optimise([i])
        if dev > self.aim or viol > 1e-6:
            self.optimise([i - 1, i, i + 1])
        self.update_dev(max(i - 2, 0), min(i + 2, self.n - 1))
        return True

    def violating_segments(self) -> list[int]:
        f = _fillet(np.asarray(self.ips), self.r)
        bad = []
        for k in range(len(f.seg)):
            real_end = k == 0 or k == len(f.seg) - 1
            need = 0.0 if real_end else self.clamp
            if f.straights[k] < need - 1e-6:
                bad.append(k)
            elif k < len(f.theta) and math.degrees(f.theta[k]) > MAX_BEND_DEG:
                bad.append(k)
        return bad

    # phases -----------------------------------------------------------------------------
    def repair(self, budget: int) -> None:
        """Remove clamp / fit violations by deleting IPs next to them (or moving them)."""
        stuck: set[int] = set()
        while budget > 0:
            bad = [k for k in self.violating_segments() if k not in stuck]
            if not bad:
                return
            budget -= 1
            k = bad[0]
            f = _fillet(np.asarray(self.ips), self.r)
            cands = [i for i in (k, k + 1) if 0 < i < self.n - 1]
            cands.sort(key=lambda i: f.theta[i - 1])
            if any(self.try_delete(i, need_ok=False) for i in cands):
                stuck.clear()
                continue
            dev, viol = self.optimise([i for i in (k - 1, k, k + 1, k + 2) if 0 < i < self.n - 1])
            self.update_dev(max(k - 2, 0), min(k + 3, self.n - 1))
            if viol > 1e-6:
                stuck.add(k)

    def reduce(self) -> None:
        """Delete bends, smallest angle first, while everything stays within tolerance."""
        failed: set[tuple] = set()
        while True:
            f = _fillet(np.asarray(self.ips), self.r)
            if not len(f.theta):
                return
            progress = False
            for j in np.argsort(f.theta):
                i = int(j) + 1
                key = tuple(np.round(self.ips[i], 3))
                if key in failed:
                    continue
                if self.try_delete(i, need_ok=True):
                    progress = True
                    break
                failed.add(key)
            if not progress:
                return

    def refine(self, budget: int) -> int:
        """Insert IPs where the design is farther than aim from the centreline."""
        while True:
            w = int(np.argmax(self.dev))
            if self.dev[w] <= self.aim:
                return budget
            if budget <= 0 or not self.insert(w):
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm cannot reach tol {self.tol:g} mm "
                    f"near design point {w} (deviation {self.dev[w]:.1f} mm); use a larger tol_bend, a smaller "
                    "CLR/clamp or a smoother design curve"
                )
            budget -= 1
