"""The B-spline behind a design curve: numpy evaluation and design matrices, OCC export.

Open curves are clamped (end knots of multiplicity k+1); periodic ones are truly periodic
(all multiplicities 1, poles stored once). The same poles, knots and multiplicities go into
OCC's ``Geom_BSplineCurve``, so the numpy curve and the OCC edge are the same curve.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
from numba import njit
from scipy.interpolate import BSpline

from fabkernel.errors import GeometryError


# ------------------------------------------------------------------------------
class _Spline:
    """Clamped open or periodic B-spline on distinct knots ``breaks``, poles ``P``."""

    def __init__(self, breaks: np.ndarray, k: int, periodic: bool, P: np.ndarray | None = None):
        self.breaks = np.asarray(breaks, float)
        self.k = k
        self.periodic = periodic
        b = self.breaks
        if periodic:
            m = len(b) - 1
            T = b[-1] - b[0]
            left = b[m - k : m] - T
            right = b[1 : k + 1] + T
            self.t = np.r_[left, b, right]
            self.n_poles = m
            self.fold = np.r_[np.arange(m), np.arange(k)]  # scipy coef j -> pole fold[j]
        else:
            self.t = np.r_[[b[0]] * k, b, [b[-1]] * k]
            self.n_poles = len(b) + k - 1
            self.fold = np.arange(self.n_poles)
        self.P = P
        self._bs = None if P is None else BSpline(self.t, P[self.fold], k, extrapolate=False)
        self._derivs: dict[int, BSpline] = {}  # nu -> the derivative spline, made when first asked

    @property
    def period(self) -> float:
        return float(self.breaks[-1] - self.breaks[0])

    def with_poles(self, P: np.ndarray) -> "_Spline":
        return _Spline(self.breaks, self.k, self.periodic, P)

    def wrap(self, u: np.ndarray) -> np.ndarray:
        a, b = self.breaks[0], self.breaks[-1]
        if self.periodic:
            return a + np.mod(u - a, b - a)
        return np.clip(u, a, b)

    def __call__(self, u: np.ndarray, nu: int = 0) -> np.ndarray:
        u = self.wrap(np.asarray(u, float))
        if nu == 0:
            return self._bs(u)
        if nu > self.k:
            return np.zeros((len(u), 3))
        if nu not in self._derivs:
            self._derivs[nu] = self._bs.derivative(nu)
        return self._derivs[nu](u)

    def _matrix(self, first: np.ndarray, vals: np.ndarray) -> sps.csr_matrix:
        """The sparse matrix of rows of k + 1 basis values from scipy coefficient ``first``,
        one column per stored pole (periodic coefficients folded)."""
        n, k1 = vals.shape
        cols = self.fold[first[:, None] + np.arange(k1)[None, :]]
        M = sps.csr_matrix((vals.ravel(), cols.ravel(), np.arange(0, n * k1 + 1, k1)), shape=(n, self.n_poles))
        if self.periodic:
            M.sum_duplicates()  # a row wrapping round the seam lists its columns out of order
        return M

    def design(self, u: np.ndarray) -> sps.csr_matrix:
        return self._matrix(*self.local_basis(u))

    def design_d2(self, u: np.ndarray) -> sps.csr_matrix:
        """Second-derivative basis values at ``u`` (sparse)."""
        return self.design_deriv(u, 2)

    def design_deriv(self, u: np.ndarray, nu: int) -> sps.csr_matrix:
        """Basis values of the ``nu``-th derivative (nu <= k) at ``u`` (sparse)."""
        return self._matrix(*self.local_basis(u, nu))

    def design_local(self, u: np.ndarray) -> tuple[sps.csr_matrix, np.ndarray, np.ndarray]:
        """:meth:`design` and :meth:`local_basis` at ``u`` from one evaluation of the basis."""
        first, vals = self.local_basis(u)
        return self._matrix(first, vals), first, vals

    def local_basis(self, u: np.ndarray, nu: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The k + 1 basis functions (or their ``nu``-th derivatives) that can be non-zero at
        each ``u``: (first (n,), values (n, k + 1)), value p belonging to scipy coefficient
        ``first + p``, that is pole ``fold[first + p]``. ``first`` is the knot span of ``u``
        (clamped and periodic knots alike have k knots before the first break). Computed
        by the recurrences of the basis and its derivatives on the span (compiled)."""
        u = self.wrap(np.asarray(u, float))
        first = self.span_of(u)
        if nu > self.k:
            return first, np.zeros((len(u), self.k + 1))
        return first, _span_basis(self.t, self.k, u, first + self.k, nu)

    def span_of(self, u: np.ndarray) -> np.ndarray:
        b = self.breaks
        return np.clip(np.searchsorted(b, self.wrap(u), side="right") - 1, 0, len(b) - 2)


@njit(cache=True, nogil=True)
def _span_basis(t, k, u, span, nu):
    """The nu-th derivatives of the k + 1 basis functions non-zero on knot interval span[i]
    (t[span] <= u < t[span + 1], a non-empty interval) at each u[i]: the triangle of the
    basis's recurrence, then the differences of its coefficients (Piegl and Tiller's
    derivatives of the basis functions, A2.3), only the row nu kept."""
    n = u.shape[0]
    out = np.zeros((n, k + 1))
    ndu = np.zeros((k + 1, k + 1))
    a = np.zeros((2, k + 1))
    left = np.zeros(k + 1)
    right = np.zeros(k + 1)
    for q in range(n):
        x, i = u[q], span[q]
        ndu[0, 0] = 1.0
        for j in range(1, k + 1):
            left[j] = x - t[i + 1 - j]
            right[j] = t[i + j] - x
            saved = 0.0
            for r in range(j):
                ndu[j, r] = right[r + 1] + left[j - r]
                tmp = ndu[r, j - 1] / ndu[j, r]
                ndu[r, j] = saved + right[r + 1] * tmp
                saved = left[j - r] * tmp
            ndu[j, j] = saved
        if nu == 0:
            for j in range(k + 1):
                out[q, j] = ndu[j, k]
            continue
        for r in range(k + 1):
            s1, s2 = 0, 1
            a[0, 0] = 1.0
            d = 0.0
            for kk in range(1, nu + 1):
                d = 0.0
                rk, pk = r - kk, k - kk
                if r >= kk:
                    a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                    d = a[s2, 0] * ndu[rk, pk]
                j1 = 1 if rk >= -1 else -rk
                j2 = kk - 1 if r - 1 <= pk else k - r
                for j in range(j1, j2 + 1):
                    a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                    d += a[s2, j] * ndu[rk + j, pk]
                if r <= pk:
                    a[s2, kk] = -a[s1, kk - 1] / ndu[pk + 1, r]
                    d += a[s2, kk] * ndu[r, pk]
                s1, s2 = s2, s1
            out[q, r] = d
        f = 1.0
        for j in range(nu):
            f *= k - j
        for j in range(k + 1):
            out[q, j] *= f
    return out


def _to_edge(sp: _Spline, name: str):
    from build123d import Edge
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    m = len(sp.P)
    poles = TColgp_Array1OfPnt(1, m)
    for i, p in enumerate(sp.P):
        poles.SetValue(i + 1, gp_Pnt(float(p[0]), float(p[1]), float(p[2])))
    b = sp.breaks
    kn = TColStd_Array1OfReal(1, len(b))
    mu = TColStd_Array1OfInteger(1, len(b))
    for i, x in enumerate(b):
        kn.SetValue(i + 1, float(x))
        end = (i == 0 or i == len(b) - 1) and not sp.periodic
        mu.SetValue(i + 1, sp.k + 1 if end else 1)
    try:
        curve = Geom_BSplineCurve(poles, kn, mu, sp.k, sp.periodic)
        mk = BRepBuilderAPI_MakeEdge(curve)
        if not mk.IsDone():
            raise RuntimeError("BRepBuilderAPI_MakeEdge failed")
        return Edge(mk.Edge())
    except Exception as exc:
        raise GeometryError(f"fit {name!r}: OpenCascade refused the B-spline ({exc})") from None
