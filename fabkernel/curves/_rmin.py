"""Radius of curvature of a polynomial B-spline, per knot span, with a certificate.

On one knot span a degree-k B-spline is a polynomial c(s), s in [0, 1]. Its radius is at
least r exactly where

    f(s) = |c'(s)|^6 - r^2 |c'(s) x c''(s)|^2 >= 0      (and |c'| > 0),

and f is a polynomial of degree 6k - 6. Written in the Bernstein basis of [0, 1], f lies
between its smallest and largest Bernstein coefficient, and de Casteljau halving tightens the
bound. "All coefficients >= 0" therefore proves r_min on the span, with no gap between
samples; a negative value of f at a point proves a violation. Spans the halving cannot decide
within the depth limit count as violations (conservative).
"""

from __future__ import annotations

from math import comb

import numpy as np

#: Samples per knot span for the sampled radius check and the reported minimum. The
#: certificate, not this number, is what proves r_min; 32 finds the worst spot of a
#: degree-12 polynomial well enough to start the refinement.
SAMPLES_PER_SPAN = 32
#: Halvings of a span before the certificate gives up and counts the span as violating.
CERT_MAX_DEPTH = 12
#: Golden-section steps refining the reported minimum radius inside the worst spans.
REFINE_STEPS = 40
#: Spans whose sampled minimum is refined for the reported radius.
REFINE_SPANS = 8


def _span_coeffs(sp) -> np.ndarray:
    """(S, 3, k+1) power-basis coefficients of each knot span in s in [0, 1], ascending."""
    k = sp.k
    b = sp.breaks
    h = np.diff(b)
    x0 = b[:-1]  # B-spline evaluation is right-continuous: these values belong to the span
    asc = []
    fact = 1.0
    for p in range(k + 1):
        fact *= max(p, 1)
        d = sp._bs if p == 0 else sp._bs.derivative(p)
        asc.append(d(x0) * (h**p / fact)[:, None])  # (S, 3)
    asc = np.stack(asc)  # (k+1, S, 3)
    return np.transpose(asc, (1, 2, 0))  # (S, 3, k+1)


def _pmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched polynomial product over the last axis (ascending coefficients)."""
    n = a.shape[-1] + b.shape[-1] - 1
    out = np.zeros(np.broadcast_shapes(a.shape[:-1], b.shape[:-1]) + (n,))
    for i in range(a.shape[-1]):
        out[..., i : i + b.shape[-1]] += a[..., i : i + 1] * b
    return out


def _pder(a: np.ndarray) -> np.ndarray:
    n = a.shape[-1]
    if n == 1:
        return np.zeros_like(a)
    return a[..., 1:] * np.arange(1, n)


def _derivs(C: np.ndarray):
    d1 = _pder(C)
    d2 = _pder(d1)
    return d1, d2


def _f_poly(C: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of f = |c'|^6 - r^2 |c' x c''|^2 and of |c'|^2, per span."""
    d1, d2 = _derivs(C)
    speed2 = sum(_pmul(d1[:, i], d1[:, i]) for i in range(3))
    cx = [
        _pmul(d1[:, 1], d2[:, 2]) - _pmul(d1[:, 2], d2[:, 1]),
        _pmul(d1[:, 2], d2[:, 0]) - _pmul(d1[:, 0], d2[:, 2]),
        _pmul(d1[:, 0], d2[:, 1]) - _pmul(d1[:, 1], d2[:, 0]),
    ]
    cross2 = sum(_pmul(x, x) for x in cx)
    s6 = _pmul(_pmul(speed2, speed2), speed2)
    n = s6.shape[-1]
    f = s6.copy()
    f[:, : cross2.shape[-1]] -= r * r * cross2
    return f[:, :n], speed2


def _bernstein(a: np.ndarray) -> np.ndarray:
    """Power basis on [0,1] (ascending, last axis) -> Bernstein coefficients."""
    n = a.shape[-1] - 1
    M = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for i in range(j + 1):
            M[j, i] = comb(j, i) / comb(n, i)
    return a @ M.T


def _halve(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """de Casteljau at 1/2: Bernstein coefficients of the two halves."""
    n = b.shape[-1]
    left = np.empty_like(b)
    right = np.empty_like(b)
    w = b.copy()
    for j in range(n):
        left[..., j] = w[..., 0]
        right[..., n - 1 - j] = w[..., -1]
        w = 0.5 * (w[..., :-1] + w[..., 1:])
    return left, right


def _certify(b: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """For each row of Bernstein coefficients, True if the polynomial is >= 0 on [0, 1].

    ``scale`` is a per-row magnitude; values within 1e-12 * scale below zero count as zero.
    Rows still undecided after CERT_MAX_DEPTH halvings are reported False (conservative).
    """
    bad = np.zeros(len(b), dtype=bool)
    pieces, owner = b, np.arange(len(b))
    for depth in range(CERT_MAX_DEPTH + 1):
        eps = 1e-12 * scale[owner]
        neg_end = (pieces[:, 0] < -eps) | (pieces[:, -1] < -eps)  # f < 0 there: proven
        bad[owner[neg_end]] = True
        undecided = (pieces.min(axis=1) < -eps) & ~bad[owner]
        if not undecided.any():
            break
        if depth == CERT_MAX_DEPTH:
            bad[owner[undecided]] = True
            break
        left, right = _halve(pieces[undecided])
        pieces = np.concatenate([left, right])
        owner = np.concatenate([owner[undecided], owner[undecided]])
    return ~bad


def _radius_grid(C: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Radius of curvature (S, len(s)) from span coefficients C (S, 3, k+1)."""
    d1, d2 = _derivs(C)
    v1 = np.polynomial.polynomial.polyval(s, np.moveaxis(d1, -1, 0))  # (S, 3, ns)
    v2 = np.polynomial.polynomial.polyval(s, np.moveaxis(d2, -1, 0))
    cr = np.linalg.norm(np.cross(v1, v2, axis=1), axis=1)
    sp3 = np.linalg.norm(v1, axis=1) ** 3
    with np.errstate(divide="ignore", invalid="ignore"):
        rad = np.where(cr > 0, sp3 / np.where(cr > 0, cr, 1.0), np.inf)
    rad = np.where(sp3 <= 0, 0.0, rad)  # a standstill: a cusp, radius 0
    return rad


def violations(sp, r: float, sampled_only: bool = False) -> np.ndarray:
    """Bool per knot span: True where the radius of curvature drops below ``r``."""
    C = _span_coeffs(sp)
    s = np.linspace(0.0, 1.0, SAMPLES_PER_SPAN + 1)
    rad = _radius_grid(C, s)
    bad = rad.min(axis=1) < r
    if sampled_only:
        return bad
    f, speed2 = _f_poly(C, r)
    scale_f = np.abs(f).max(axis=1) + 1e-300
    fb = _bernstein(f)
    ok_f = _certify(fb, scale_f)
    sb = _bernstein(speed2)
    # |c'|^2 > 0: certify |c'|^2 - tiny >= 0
    smag = np.abs(speed2).max(axis=1) + 1e-300
    sb_shift = sb - 1e-9 * smag[:, None]
    ok_s = _certify(sb_shift, smag)
    return bad | ~ok_f | ~ok_s


def span_min_radius(sp, spans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Refined minimum radius and its parameter for each of the given spans."""
    C = _span_coeffs(sp)[spans]
    s = np.linspace(0.0, 1.0, SAMPLES_PER_SPAN + 1)
    rad = _radius_grid(C, s)
    j = rad.argmin(axis=1)
    ds = 1.0 / SAMPLES_PER_SPAN
    lo = np.clip(s[j] - ds, 0.0, 1.0)
    hi = np.clip(s[j] + ds, 0.0, 1.0)
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(REFINE_STEPS):
        a = hi - g * (hi - lo)
        b = lo + g * (hi - lo)
        ra = _radius_at(C, a)
        rb = _radius_at(C, b)
        left = ra < rb
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
    sm = 0.5 * (lo + hi)
    best = np.minimum(_radius_at(C, sm), rad.min(axis=1))
    sbest = np.where(_radius_at(C, sm) <= rad.min(axis=1), sm, s[j])
    b0 = sp.breaks[spans]
    h = np.diff(sp.breaks)[spans]
    return best, b0 + sbest * h


def _radius_at(C: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Radius at one local parameter per span."""
    d1, d2 = _derivs(C)
    v1 = np.stack([np.polynomial.polynomial.polyval(s, d1[:, i].T, tensor=False) for i in range(3)], axis=1)
    v2 = np.stack([np.polynomial.polynomial.polyval(s, d2[:, i].T, tensor=False) for i in range(3)], axis=1)
    cr = np.linalg.norm(np.cross(v1, v2), axis=1)
    sp3 = np.linalg.norm(v1, axis=1) ** 3
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(cr > 0, sp3 / np.where(cr > 0, cr, 1.0), np.where(sp3 > 0, np.inf, 0.0))


def min_radius(sp) -> tuple[float, float]:
    """(smallest radius of curvature, its parameter) by dense sampling plus refinement."""
    C = _span_coeffs(sp)
    s = np.linspace(0.0, 1.0, SAMPLES_PER_SPAN + 1)
    rad = _radius_grid(C, s).min(axis=1)
    order = np.argsort(rad)[:REFINE_SPANS]
    r, u = span_min_radius(sp, order)
    i = int(np.argmin(r))
    return float(r[i]), float(u[i])
