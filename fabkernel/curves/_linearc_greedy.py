"""Tangent-station greedy of the line-arc fit (private to :mod:`fabkernel.curves.bending`)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from fabkernel.curves._linearc_geom import (
    BACKTRACK_FRACTIONS,
    MAX_BEND_DEG,
    MIN_BEND_DEG,
    START_CHORDS_MM,
    _fillet,
    _fillet_dist,
)
from fabkernel.errors import GeometryError


def _tangent_frames(D: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit tangents, unit principal normals and curvature of uniformly spaced points D."""
    h = float(np.linalg.norm(D[1] - D[0]))
    T = np.gradient(D, axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1), 1e-300)[:, None]
    dT = np.gradient(T, axis=0) / max(h, 1e-300)
    # smooth the curvature vector a little: second differences of 2 mm samples are noisy
    w = max(1, int(round(10.0 / max(h, 1e-9))))
    if len(D) > 2 * w + 1:
        ker = np.ones(2 * w + 1) / (2 * w + 1)
        dT = np.column_stack([np.convolve(np.pad(dT[:, j], w, mode="edge"), ker, mode="valid") for j in range(3)])
    dT -= np.einsum("ij,ij->i", dT, T)[:, None] * T
    kappa = np.linalg.norm(dT, axis=1)
    Nrm = dT / np.maximum(kappa, 1e-300)[:, None]
    return T, Nrm, kappa


def _closest_on_first(pa, da, pb, db):
    """Point of line (pa, da) closest to line (pb, db), or None if they are parallel."""
    b = float(da @ db)
    den = 1.0 - b * b
    if den < 1e-10:
        return None
    w = pa - pb
    d, e = float(da @ w), float(db @ w)
    return pa + ((b * e - d) / den) * da


class _Greedy:
    """Tangent-station greedy: every straight lies on a (slightly shifted) tangent line of the design.

    Station s_k gives the line l_k through D[s_k] + shift * N[s_k] along T[s_k]; IP_k is where
    l_(k-1) and l_k (nearly) meet. From each state the farthest next station is taken whose
    local centreline stays within tolerance with every straight long enough.
    """

    def __init__(self, D, r, clamp, tol, aim):
        self.D, self.r, self.clamp, self.tol, self.aim = D, r, clamp, tol, aim
        self.h = float(np.linalg.norm(D[1] - D[0]))
        self.T, self.N, self.kappa = _tangent_frames(D)
        self.tree = cKDTree(D)
        self.step = max(1, int(round(min(tol / 2.0, 5.0) / max(self.h, 1e-9))))
        self.stride = max(1, int(round(min(tol / 3.0, 3.0) / max(self.h, 1e-9))))
        self.half_h2 = (self.h / 2.0) ** 2
        self.g_line = np.linspace(0.0, 1.0, 9)[:, None, None]
        self.g_arc = np.linspace(0.0, 1.0, 9)[None, :]

    def line(self, s: int, shift_frac: float):
        k = self.kappa[s]
        shift = shift_frac * self.aim * min(1.0, k * 10.0 * self.r)
        return self.D[s] + shift * self.N[s], self.T[s]

    def _check(self, sub: np.ndarray, a: int, b: int, need: np.ndarray, segs: np.ndarray, bends: np.ndarray):
        """(ok, dev) for the sub polyline against design points a..b."""
        f = _fillet(sub, self.r)
        if np.any(f.seg < 1e-9) or (len(f.theta) and np.degrees(f.theta).max() > MAX_BEND_DEG):
            return False, math.inf
        if np.any(f.straights[segs] < need - 1e-9):
            return False, math.inf
        stride = max(self.stride, (b - a) // 400 + 1)
        P = self.D[a : b + 1 : stride]
        dev = float(_fillet_dist(P, f).max()) if len(P) else 0.0
        if dev > self.aim:
            return False, dev
        A, B = f.line_a[segs], f.line_b[segs]
        samp = [(A[None] + self.g_line * (B - A)[None]).reshape(-1, 3)]
        if len(bends):
            al = f.theta[bends][:, None] * self.g_arc
            c, u, v = f.centre[bends], f.u[bends], f.v[bends]
            samp.append((c[:, None, :] + self.r * (np.cos(al)[..., None] * u[:, None, :] + np.sin(al)[..., None] * v[:, None, :])).reshape(-1, 3))
        dd, _ = self.tree.query(np.vstack(samp))
        dev = max(dev, float(np.sqrt(np.maximum(dd * dd - self.half_h2, 0.0)).max()))
        return dev <= self.aim, dev

    def run(self, budget: int) -> list[np.ndarray]:
        """IPs [start, IP1, ..., end]; the first straight leaves along the start tangent, or
        along a chord from the start (10-80 mm long) if no centreline follows the tangent."""
        D = self.D
        dirs = [self.T[0].copy()]
        for mm in START_CHORDS_MM:
            j = min(int(round(mm / max(self.h, 1e-9))), len(D) - 1)
            v = D[j] - D[0]
            if j > 0 and np.linalg.norm(v) > 0:
                dirs.append(v / np.linalg.norm(v))
        for k, d0 in enumerate(dirs):
            try:
                return self._run(budget if k == 0 else max(budget // 2, 20), d0)
            except GeometryError:
                if k == len(dirs) - 1:
                    raise
        raise AssertionError("unreachable")

    def _run(self, budget: int, d0: np.ndarray) -> list[np.ndarray]:
        D = self.D
        ips = [D[0].copy()]
        stations = [0]
        lines = [(D[0].copy(), d0)]
        options: list[list] = [[]]  # untried alternatives for each chosen station
        while True:
            budget -= 1
            if budget < 0:
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm found no centreline within "
                    f"tol {self.tol:g} mm (stuck near design point {stations[-1]}); use a larger tol_bend, a smaller "
                    "CLR/clamp or a smoother design curve"
                )
            if self._can_finish(ips, stations):
                return ips + [D[-1].copy()]
            cands = self._candidates(ips, stations, lines)
            if cands:
                best = cands.pop()
                ips.append(best[1])
                stations.append(best[0])
                lines.append(best[2])
                # keep spread-out alternatives for backtracking (near-identical ones fail alike)
                alts = []
                span = best[0] - stations[-2]
                for frac in BACKTRACK_FRACTIONS:
                    lim = stations[-2] + frac * span
                    pick = [c for c in cands if c[0] <= lim]
                    if pick and all(pick[-1][0] != a[0] for a in alts):
                        alts.append(pick[-1])
                options.append(alts)
                continue
            # backtrack to the latest state that still has alternatives
            while len(ips) > 1 and not options[-1]:
                ips.pop()
                stations.pop()
                lines.pop()
                options.pop()
            if len(ips) == 1 and not options[-1]:
                raise GeometryError(
                    f"line-arc fit with CLR {self.r:g} mm, clamp {self.clamp:g} mm cannot follow the design within "
                    f"tol {self.tol:g} mm from its start; use a larger tol_bend, a smaller CLR/clamp or a smoother curve"
                )
            alt = options[-1].pop()
            ips[-1], stations[-1], lines[-1] = alt[1], alt[0], alt[2]

    def _sub(self, ips, extra):
        pts = ips[-3:] + extra
        return np.asarray(pts), len(ips[-3:])

    def _can_finish(self, ips, stations) -> bool:
        n = len(self.D)
        k = len(ips) - 1
        sub, m = self._sub(ips, [self.D[-1]])
        a = stations[k - 1] if k >= 1 else 0
        # segments of sub: last two straights (k-1 and k) -- or all when short
        K = len(sub) - 1
        segs = np.arange(max(K - 2, 0), K)
        need = np.array([0.0 if (j == K - 1 or k - (K - 1 - j) == 0) else self.clamp for j in segs])
        bends = np.arange(max(K - 3, 0), K - 1)
        ok, _ = self._check(sub, a, n - 1, need, segs, bends)
        return ok

    def _candidates(self, ips, stations, lines) -> list:
        """Feasible next stations as (station, IP, line), nearest first (the best is last).

        Stations are scanned in order, as one after the other: a station is feasible with the
        first shift (half, then none) whose local centreline passes :meth:`_check`; the scan
        stops after a run of infeasible stations. The checks themselves are evaluated for
        :data:`SCAN_CHUNK` stations at once (:func:`_check_batch`, the same tests as
        :meth:`_check`), and the decisions are then replayed in station order, so the result is
        that of the one-by-one scan.
        """
        D, n = self.D, len(self.D)
        k = len(ips) - 1
        s_k = stations[k]
        pk, dk = lines[k]
        a = stations[k - 1] if k >= 1 else 0
        head = ips[-3:]
        K = len(head) + 1  # segments of the sub polyline head + [ip, E]
        segs = np.arange(max(K - 3, 0), K - 1)
        need = np.array([0.0 if (k - (K - 2 - sg) == 0) else self.clamp for sg in segs])
        bends = np.arange(max(K - 4, 0), K - 1)
        cos_min_bend = math.cos(math.radians(MIN_BEND_DEG * 4))
        cos_max_bend = math.cos(math.radians(MAX_BEND_DEG))
        out = []
        worst_run = 0
        stations_all = range(s_k + self.step, n - 1, self.step)
        pos = 0
        while pos < len(stations_all):
            # prepare one chunk: per station its trials (index into subs, IP, line direction),
            # half shift first; a bend too sharp for one draw ends the scan (stop_at)
            chunk = []
            subs, bs = [], []
            stop_at = None
            while pos < len(stations_all) and len(chunk) < SCAN_CHUNK:
                s = stations_all[pos]
                pos += 1
                cos = float(dk @ self.T[s])
                if cos > cos_min_bend:
                    continue
                if cos < cos_max_bend:
                    stop_at = s
                    break
                f_t = self.r * math.tan(min(math.acos(max(-1.0, min(1.0, cos))), math.radians(179.0)) / 2.0)
                tries = []
                for frac in (0.5, 0.0):
                    pl, dl = self.line(s, frac)
                    meet = _closest_on_first(pk, dk, pl, dl)
                    if meet is None:
                        continue
                    ip = meet  # on the current line, so straight k lies on it exactly
                    if (ip - ips[-1]) @ dk <= 0:
                        continue
                    # the next line runs from the IP through the (shifted) station point
                    to = pl - ip
                    if np.linalg.norm(to) > 0.25 * self.r and float(to @ dl) > 0:
                        dl = to / np.linalg.norm(to)
                    ahead = max(float((D[s] - ip) @ dl), 0.0)
                    E = ip + dl * (max(ahead, f_t) + 1.0)
                    tries.append((len(subs), ip, dl))
                    subs.append(head + [ip, E])
                    bs.append(s)
                chunk.append((s, tries))
            ok = np.zeros(len(subs), dtype=bool)
            if subs:
                subs_a = np.asarray(subs).reshape(len(subs), K + 1, 3)
                bs_a = np.asarray(bs, dtype=int)
                first = np.array([t[0][0] for _, t in chunk if t], dtype=int)
                if len(first):
                    ok[first] = _check_batch(self, subs_a[first], a, bs_a[first], need, segs, bends)
                second = np.array([t[1][0] for _, t in chunk if len(t) > 1 and not ok[t[0][0]]], dtype=int)
                if len(second):
                    ok[second] = _check_batch(self, subs_a[second], a, bs_a[second], need, segs, bends)
            # replay the one-by-one scan over the chunk
            for s, tries in chunk:
                found = False
                for j, ip, dl in tries:
                    if ok[j]:
                        out.append((s, ip, (ip, dl)))
                        found = True
                        break
                if found:
                    worst_run = 0
                else:
                    worst_run += 1
                    run_mm = worst_run * self.step * self.h
                    if (out and run_mm > max(4 * self.r, 300.0)) or run_mm > max(8 * self.r, 800.0):
                        return out
            if stop_at is not None:
                break
        return out


#: Stations whose feasibility checks are evaluated together (the scan then replays them in order).
SCAN_CHUNK = 48


def _fillet_batch(ips: np.ndarray, r: float) -> dict:
    """:func:`_fillet` of C polylines at once: ips (C,M,3) -> arrays with a leading C axis."""
    vec = np.diff(ips, axis=1)
    seg = np.sqrt(np.einsum("ckj,ckj->ck", vec, vec))
    d = vec / np.maximum(seg, 1e-300)[..., None]
    din, dout = d[:, :-1], d[:, 1:]
    cos = np.clip(np.einsum("ckj,ckj->ck", din, dout), -1.0, 1.0)
    theta = np.arccos(cos)
    t = r * np.tan(np.minimum(theta, math.radians(179.9)) / 2.0)
    mid = ips[:, 1:-1]
    t_in = mid - t[..., None] * din
    t_out = mid + t[..., None] * dout
    perp = dout - cos[..., None] * din
    pn = np.sqrt(np.einsum("ckj,ckj->ck", perp, perp))
    u_dir = perp / np.maximum(pn, 1e-300)[..., None]
    zero = np.zeros((len(ips), 1))
    tt = np.concatenate([zero, t, zero], axis=1)
    return dict(
        seg=seg,
        theta=theta,
        centre=t_in + r * u_dir,
        u=-u_dir,
        v=din,
        straights=seg - tt[:, :-1] - tt[:, 1:],
        line_a=np.concatenate([ips[:, :1], t_out], axis=1),
        line_b=np.concatenate([t_in, ips[:, -1:]], axis=1),
    )


def _dist_batch(P: np.ndarray, f: dict, r: float) -> np.ndarray:
    """(C,n) distance of points P (n,3) to each of the C filleted polylines ``f``: nearest point
    on every straight, and on every arc where it lies within the arc's angle.

    Outside its angle an arc's nearest point is one of its end points, which are end points of
    the straights next to it; :func:`_check_batch` always measures those straights too (with
    the head, or, for the head's last arc, with the tail that the remaining points are measured
    against), so leaving the end points out changes no decision. Dot products are taken with the
    coordinates centred on the points' mean (small numbers: no cancellation to speak of).
    """
    c0 = P.mean(axis=0)
    Pc = P - c0
    p2 = np.einsum("nj,nj->n", Pc, Pc)[None, :, None]  # (1,n,1)
    A = f["line_a"] - c0
    AB = f["line_b"] - f["line_a"]  # (C,K,3)
    nC, K = AB.shape[:2]
    L2 = np.maximum(np.einsum("ckj,ckj->ck", AB, AB), 1e-300)[:, None, :]
    PA = (Pc @ A.reshape(-1, 3).T).reshape(len(P), nC, K).transpose(1, 0, 2)  # (C,n,K)
    proj = (Pc @ AB.reshape(-1, 3).T).reshape(len(P), nC, K).transpose(1, 0, 2) - np.einsum("ckj,ckj->ck", A, AB)[:, None, :]
    q2 = p2 - 2.0 * PA + np.einsum("ckj,ckj->ck", A, A)[:, None, :]
    t = np.clip(proj / L2, 0.0, 1.0)
    best = (q2 - t * (2.0 * proj - t * L2)).min(axis=2)
    th = f["theta"]
    if th.shape[1]:
        Kb = th.shape[1]
        C = f["centre"] - c0
        U, V = f["u"], f["v"]

        def dots(W):
            return (Pc @ W.reshape(-1, 3).T).reshape(len(P), nC, Kb).transpose(1, 0, 2)

        x = dots(U) - np.einsum("ckj,ckj->ck", C, U)[:, None, :]
        y = dots(V) - np.einsum("ckj,ckj->ck", C, V)[:, None, :]
        q2 = p2 - 2.0 * dots(C) + np.einsum("ckj,ckj->ck", C, C)[:, None, :]
        rho2 = x * x + y * y
        z2 = np.maximum(q2 - rho2, 0.0)
        ang = np.mod(np.arctan2(y, x), 2 * np.pi)
        d_in = z2 + (np.sqrt(rho2) - r) ** 2
        best = np.minimum(best, np.where(ang <= th[:, None, :], d_in, np.inf).min(axis=2))
    return np.sqrt(np.maximum(best, 0.0))


def _check_batch(g: _Greedy, subs: np.ndarray, a: int, bs: np.ndarray, need, segs, bends) -> np.ndarray:
    """(C,) bool: :meth:`_Greedy._check` of sub polylines subs (C,M,3) against design points a..bs[c]."""
    with np.errstate(invalid="ignore", divide="ignore"):
        f = _fillet_batch(subs, g.r)
        ok = ~np.any(f["seg"] < 1e-9, axis=1)
        if f["theta"].shape[1]:
            ok &= np.degrees(f["theta"]).max(axis=1) <= MAX_BEND_DEG
        if len(segs):
            ok &= ~np.any(f["straights"][:, segs] < need - 1e-9, axis=1)
        dev = np.full(len(subs), -np.inf)
        # The design points of each check are D[a : b + 1 : stride], stride set by the window
        # length. The lines and arcs before the IP's straight (the head) are the same for every
        # candidate (the IP lies on the current line, so the bend before it does not change);
        # a point within aim of the head is within aim of every candidate, so only the other
        # points are measured against the candidate's straight, arc and last line. The maximum
        # over all points is <= aim exactly when it is for those points.
        K = f["seg"].shape[1]
        nf = max(K - 2, 0)  # fixed lines 0..K-3 and arcs 0..K-3
        strides = np.maximum(g.stride, (bs - a) // 400 + 1)
        for st in np.unique(strides):
            sel = np.flatnonzero((strides == st) & ok)
            if not len(sel):
                continue
            bmax = int(bs[sel].max())
            idx = np.arange(a, bmax + 1, st)
            if nf:
                c0 = sel[0]
                head = {
                    "line_a": f["line_a"][c0 : c0 + 1, :nf],
                    "line_b": f["line_b"][c0 : c0 + 1, :nf],
                    "theta": f["theta"][c0 : c0 + 1, :nf],
                    "centre": f["centre"][c0 : c0 + 1, :nf],
                    "u": f["u"][c0 : c0 + 1, :nf],
                    "v": f["v"][c0 : c0 + 1, :nf],
                }
                idx = idx[_dist_batch(g.D[idx], head, g.r)[0] > g.aim]
            tail_keys = {"line_a": slice(nf, None), "line_b": slice(nf, None), "theta": slice(nf, None),
                         "centre": slice(nf, None), "u": slice(nf, None), "v": slice(nf, None)}
            for c0 in range(0, len(sel), 16):
                cs = sel[c0 : c0 + 16]
                sub_idx = idx[idx <= int(bs[cs].max())]
                if not len(sub_idx):
                    continue
                fc = {key: f[key][cs][:, sl] for key, sl in tail_keys.items()}
                d = _dist_batch(g.D[sub_idx], fc, g.r)
                d[sub_idx[None, :] > bs[cs][:, None]] = -np.inf
                dev[cs] = d.max(axis=1)
        ok &= dev <= g.aim
        sel = np.flatnonzero(ok)
        if len(sel) and (len(segs) or len(bends)):
            A, B = f["line_a"][sel][:, segs], f["line_b"][sel][:, segs]  # (c,ns,3)
            samp = [(A[:, None] + g.g_line[None] * (B - A)[:, None]).reshape(len(sel), -1, 3)]
            if len(bends):
                al = f["theta"][sel][:, bends][..., None] * g.g_arc[0]  # (c,nb,9)
                c, u, v = f["centre"][sel][:, bends], f["u"][sel][:, bends], f["v"][sel][:, bends]
                arc = c[:, :, None, :] + g.r * (np.cos(al)[..., None] * u[:, :, None, :] + np.sin(al)[..., None] * v[:, :, None, :])
                samp.append(arc.reshape(len(sel), -1, 3))
            S = np.concatenate(samp, axis=1)
            dd, _ = g.tree.query(S.reshape(-1, 3))
            c2d = np.sqrt(np.maximum(dd * dd - g.half_h2, 0.0)).reshape(len(sel), -1).max(axis=1)
            ok[sel] = np.maximum(dev[sel], c2d) <= g.aim
    return ok
