"""Geometric rounding of a movement to a minimum bend radius: a turn-limited pursuit.

A point walks along the movement in small steps ``h`` with a heading that may turn by at most
``h / r_min`` per step, so its path is a chain of arcs of radius >= ``r_min``, tangent
continuous: bendable by construction. At each step it aims at a point of the movement a
look-ahead distance past its own foot on the movement. Where the movement is gentler than
``r_min`` the walker keeps to it (the look-ahead is short, the lag error ``L^2 / 2 rho`` is a
fraction of a mm); before a turn tighter than ``r_min`` allows the look-ahead reaches past the
turn far enough that the walker starts turning early, which rounds the corner on its inside
(a fillet) rather than overshooting it. Everything is local: once past the turn the walker is
back on the movement within a few look-ahead lengths.

The path is where the curve fit starts when the movement turns tighter than ``r_min``: it
keeps the radius but not tol (its averaging alone moves it 5-15 mm off a gentle movement), so
the fit takes from it only the parameter and the tangents of the curve nearest the points
that keeps the radius (see :mod:`fabkernel.curves.fit.cone`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.interpolate import CubicSpline


def _njit(f):
    return njit(cache=True, nogil=True)(f)

#: Step of the walker as a share of r_min: each step turns at most this many radians.
PURSUIT_STEP_SHARE = 1.0 / 40.0
#: Upper bound of the step (mm): the walker must resolve the movement's own detail.
PURSUIT_STEP_MAX_MM = 3.0
#: Shortest look-ahead, as a share of r_min: its lag on a circle of radius r_min is
#: L^2 / (2 r_min) = 0.0032 r_min (0.4 mm at r_min 127 mm).
PURSUIT_LOOKAHEAD_SHARE = 0.08
#: The look-ahead grows by this many mm per mm the walker is off the movement, so that it
#: comes back at a shallow angle instead of overshooting (about 34 degrees at 1.5).
PURSUIT_RETURN_GAIN = 1.5
#: The walker turns no tighter than this multiple of r_min, a margin for the spline fitted
#: to its path.
PURSUIT_RADIUS_MARGIN = 1.05
#: Length (share of r_min) over which the walker's curvature may go from zero to the full
#: 1 / r_min: a curvature-continuous path.
PURSUIT_RAMP_SHARE = 0.01
#: The walker's path is averaged over this length (share of r_min), twice: its curvature
#: then ramps instead of jumping where the walker switches turns, which a cubic spline can
#: follow without overshooting the radius. Moves the path by about L^2 / (24 r) on an arc.
PURSUIT_SMOOTH_SHARE = 0.25
#: Per step the walker's foot on the movement advances at least this share of the step.
PURSUIT_MIN_PROGRESS = 0.5
#: How far ahead (share of r_min) the walker looks for turns it must start early.
PURSUIT_ANTICIPATE_SHARE = 2.0


@dataclass(frozen=True)
class Pursuit:
    """The rounded path and how it maps onto the movement."""

    path: np.ndarray  #: (M, 3) mm, the walker's positions, step h apart
    sigma: np.ndarray  #: (M,) arc length along the movement of each position's foot
    h: float  #: step (mm)
    movement_s: np.ndarray  #: (N,) arc length of each input point along the movement

    def foot_index(self, s: np.ndarray) -> np.ndarray:
        """Index on ``path`` of the first position whose foot reaches movement arc length s."""
        return np.clip(np.searchsorted(self.sigma, s), 0, len(self.path) - 1)


def _resample(P: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The movement as a smooth interpolating cubic through the points (chord-length
    parameter), sampled every ``step``; returns samples, their parameter, the points'.

    Interpolating rather than joining the points with straight lines matters: a walker that
    follows a smooth curve cuts every corner of the polyline by its sagitta (0.5-1 mm at
    30 samples a second), which alone would put every point outside a 1 mm tolerance.
    """
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    keep = np.r_[True, seg > 1e-9]
    Q = P[keep]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))]
    n = max(int(np.ceil(s[-1] / step)), 1)
    sd = np.linspace(0.0, s[-1], n + 1)
    if len(Q) >= 4:
        D = CubicSpline(s, Q, bc_type="not-a-knot")(sd)
    else:
        D = np.column_stack([np.interp(sd, s, Q[:, i]) for i in range(3)])
    s_pts = np.r_[0.0, np.cumsum(seg)]
    return D, sd, s_pts


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _box(Y: np.ndarray, half: int) -> np.ndarray:
    """Moving average over 2 half + 1 positions; the path is continued straight along its
    end tangents first, so the ends are averaged like the rest (a shrinking window would
    leave a kink there). A positive kernel never raises |c''| and barely lowers the speed,
    so the walker's radius survives while its curvature jumps become ramps."""
    n = len(Y)
    if half < 1 or n < 3:
        return Y
    t0 = Y[0] - Y[1]
    t1 = Y[-1] - Y[-2]
    k = np.arange(1, half + 1)[:, None]
    Z = np.vstack([Y[0] + k[::-1] * t0, Y, Y[-1] + k * t1])
    c = np.vstack([np.zeros((1, 3)), np.cumsum(Z, axis=0)])
    i = np.arange(n) + half
    return (c[i + half + 1] - c[i - half]) / (2 * half + 1)


def _walk(D, T, sd, d, h, hd, L0, gain, n_ant, r_walk, turn, dturn, win, min_adv, max_steps):
    """The walk itself, compiled (:func:`numba.njit`; a step in numpy cost 0.1-0.2 ms, most of
    a fit's time): the positions, step ``h`` apart, and the movement arc length of each one's
    foot. Arguments as :func:`pursue` derives them."""
    nD = D.shape[0]
    out = np.empty((max_steps + 1, 3))
    feet = np.empty(max_steps + 1)
    y = D[0].copy()
    d = d.copy()
    omega = np.zeros(3)  # rotation of the heading per step (axis * angle)
    out[0] = y
    feet[0] = 0.0
    m = 1
    j = 0  # foot index on D
    cos_turn, cos_cap, tan_cap = math.cos(turn), math.cos(0.95 * math.pi), math.tan(0.475 * math.pi)
    for _ in range(max_steps):
        # foot: nearest movement sample in a short forward window (never backwards)
        hi = min(j + win + 1, nD)
        k = _nearest_ahead(D, y, j, hi)
        # keep advancing while the foot sits at the window's end
        while k == hi - 1 and hi < nD:
            j, hi = k, min(k + win + 1, nD)
            k = _nearest_ahead(D, y, j, hi)
        # the foot moves on at least PURSUIT_MIN_PROGRESS of a step, so the walker cannot
        # stall beside the movement
        j = min(max(k, j + min_adv), nD - 1)
        if j >= nD - 1:
            # at the end: stop on reaching the last point or once it is behind the walker
            rest = D[nD - 1] - y
            if _norm3(rest) <= h or _dot3(rest, d) <= 0.0:
                break
        e = _norm3(D[j] - y)
        L = L0 + gain * e
        # anticipate: the movement's tangent x ahead meets the heading line at a corner c
        # ahead with angle phi; a fillet of radius r_min must start r tan(phi/2) before it
        for i in range(j + 1, min(j + 1 + n_ant, nD)):
            ca = min(max(T[i, 0] * d[0] + T[i, 1] * d[1] + T[i, 2] * d[2], -1.0), 1.0)
            r0, r1, r2 = D[i, 0] - y[0], D[i, 1] - y[1], D[i, 2] - y[2]
            if ca >= cos_turn:
                continue  # the tangent there turns less than a step does
            sin2 = max(1.0 - ca * ca, 1e-12)
            corner = (r0 * d[0] + r1 * d[1] + r2 * d[2] - ca * (r0 * T[i, 0] + r1 * T[i, 1] + r2 * T[i, 2])) / sin2
            # r tan(phi / 2), phi at most 0.95 pi
            lead = r_walk * (math.sqrt(sin2) / (1.0 + ca) if ca > cos_cap else tan_cap)
            if lead >= corner:
                L = max(L, (i - j) * hd + L0)
        t_idx = min(j + int(math.ceil(L / hd)), nD - 1)
        # a target inside the walker's turning circle cannot be reached (it would orbit it):
        # slide it along the movement until it can, |g|^2 >= 2 r_min * (lateral offset)
        while t_idx < nD - 1:
            g = D[t_idx] - y
            f = _dot3(g, d)
            gg = _dot3(g, g)
            lat2 = max(gg - f * f, 0.0)
            if gg >= 2.0 * r_walk * math.sqrt(lat2) or f > r_walk:
                break
            t_idx = min(t_idx + win, nD - 1)
        g = D[t_idx] - y
        gn = _norm3(g)
        if gn > 1e-12:
            g = g / gn
            c = min(max(_dot3(d, g), -1.0), 1.0)
            axis = _cross3(d, g)
            an = _norm3(axis)
            if an < 1e-12:  # straight ahead or straight behind
                axis = omega.copy() if _norm3(omega) > 0 else _any_perp(d)
                an = _norm3(axis)
            want = axis / an * min(math.acos(c), turn)
            # the steering itself moves at a limited rate: curvature ramps up and down over
            # PURSUIT_RAMP_SHARE * r_min, so the path is curvature-continuous and a cubic
            # spline can follow it without overshooting the radius
            dw = want - omega
            dn = _norm3(dw)
            if dn > dturn:
                dw = dw * (dturn / dn)
            omega = omega + dw
        d = _rotate(d, omega)
        y = y + h * d
        out[m] = y
        feet[m] = sd[j]
        m += 1
    return out[:m], feet[:m]


def _nearest_ahead(D, y, lo, hi):
    best, k = np.inf, lo
    for i in range(lo, hi):
        v = (D[i, 0] - y[0]) ** 2 + (D[i, 1] - y[1]) ** 2 + (D[i, 2] - y[2]) ** 2
        if v < best:
            best, k = v, i
    return k


def _any_perp(d):
    w = _cross3(d, np.array([0.0, 0.0, 1.0]))
    if _norm3(w) < 1e-9:
        w = _cross3(d, np.array([1.0, 0.0, 0.0]))
    return w / _norm3(w)


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross3(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _norm3(v):
    return math.sqrt(_dot3(v, v))


def _rotate(v, omega):
    """v rotated by the rotation vector omega (Rodrigues), renormalised."""
    a = _norm3(omega)
    if a < 1e-15:
        return v
    k = omega / a
    out = v * math.cos(a) + _cross3(k, v) * math.sin(a) + k * _dot3(k, v) * (1.0 - math.cos(a))
    return out / _norm3(out)


# compiled on first use and kept in numba's cache beside the module (numba comes with cadquery)
_nearest_ahead, _any_perp, _dot3, _cross3, _norm3, _rotate = (
    _njit(f) for f in (_nearest_ahead, _any_perp, _dot3, _cross3, _norm3, _rotate))
_walk = _njit(_walk)


def pursue(points: np.ndarray, r_min: float, margin: float = PURSUIT_RADIUS_MARGIN) -> Pursuit:
    """Walk the movement ``points`` (N, 3) with turns no tighter than ``margin * r_min``."""
    P = np.asarray(points, float)
    h = min(PURSUIT_STEP_MAX_MM, PURSUIT_STEP_SHARE * r_min)
    hd = 0.5 * h  # the movement, resampled finer than the step
    D, sd, s_pts = _resample(P, hd)
    nD = len(D)
    T = _unit(np.gradient(D, axis=0))  # movement tangents
    L0 = PURSUIT_LOOKAHEAD_SHARE * r_min
    n_ant = max(int(PURSUIT_ANTICIPATE_SHARE * r_min / hd), 2)
    r_walk = margin * r_min
    turn = h / r_walk
    dturn = turn * h / (PURSUIT_RAMP_SHARE * r_min)
    # first heading: towards the movement one look-ahead on (its tangent if that is no chord)
    first = D[min(int(L0 / hd), nD - 1)] - D[0]
    d0 = _unit(first) if np.linalg.norm(first) > 0 else T[0]
    max_steps = int(4 * sd[-1] / h) + 1000
    win = max(int(3 * h / hd), 4)
    min_adv = max(int(round(PURSUIT_MIN_PROGRESS * h / hd)), 1)
    out, feet = _walk(D, T, sd, np.asarray(d0, float), h, hd, L0, PURSUIT_RETURN_GAIN, n_ant, r_walk, turn, dturn,
                      win, min_adv, max_steps)
    path = _box(_box(out, int(PURSUIT_SMOOTH_SHARE * r_min / h)), int(PURSUIT_SMOOTH_SHARE * r_min / h))
    return Pursuit(path=path, sigma=np.maximum.accumulate(feet), h=h, movement_s=s_pts)
