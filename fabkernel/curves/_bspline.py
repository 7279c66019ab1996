"""The B-spline behind a design curve: numpy evaluation and design matrices, OCC export.

Open curves are clamped (end knots of multiplicity k+1); periodic ones are truly periodic
(all multiplicities 1, poles stored once). The same poles, knots and multiplicities go into
OCC's ``Geom_BSplineCurve``, so the numpy curve and the OCC edge are the same curve.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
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

    def _fold_cols(self, M: sps.spmatrix) -> sps.csr_matrix:
        """Columns of scipy's coefficients -> columns of the stored poles."""
        if not self.periodic:
            return M.tocsr()
        W = sps.csr_matrix(
            (np.ones(len(self.fold)), (np.arange(len(self.fold)), self.fold)),
            shape=(len(self.fold), self.n_poles),
        )
        return (M @ W).tocsr()

    def design(self, u: np.ndarray) -> sps.csr_matrix:
        u = self.wrap(u)
        # design_matrix wants x inside [t[k], t[-k-1]]: the base interval in both cases.
        M = BSpline.design_matrix(u, self.t, self.k)
        return self._fold_cols(M)

    def design_d2(self, u: np.ndarray) -> sps.csr_matrix:
        """Second-derivative basis values at ``u`` (sparse), via the derivative's knots."""
        return self.design_deriv(u, 2)

    def design_deriv(self, u: np.ndarray, nu: int) -> sps.csr_matrix:
        """Basis values of the ``nu``-th derivative (nu <= k) at ``u`` (sparse)."""
        return self._fold_cols(self._design_coef(u, nu))

    def design_local(self, u: np.ndarray) -> tuple[sps.csr_matrix, np.ndarray, np.ndarray]:
        """:meth:`design` and :meth:`local_basis` at ``u`` from one evaluation of the basis:
        scipy's design matrix holds exactly the k + 1 values of each row's span, in order."""
        u = self.wrap(np.asarray(u, float))
        M = BSpline.design_matrix(u, self.t, self.k).tocsr()
        k1 = self.k + 1
        if M.nnz != k1 * len(u) or not np.array_equal(M.indptr, np.arange(0, M.nnz + 1, k1)):
            first, vals = self.local_basis(u)  # pragma: no cover - another layout of scipy's
            return self._fold_cols(M), first, vals
        return self._fold_cols(M), M.indices[::k1].copy(), M.data.reshape(-1, k1).copy()

    def local_basis(self, u: np.ndarray, nu: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The k + 1 basis functions (or their ``nu``-th derivatives) that can be non-zero at
        each ``u``: (first (n,), values (n, k + 1)), value p belonging to scipy coefficient
        ``first + p``, that is pole ``fold[first + p]``. ``first`` is the knot span of ``u``
        (clamped and periodic knots alike have k knots before the first break)."""
        u = self.wrap(np.asarray(u, float))
        first = self.span_of(u)
        M = self._design_coef(u, nu).tocsr()
        rows = np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))
        p = M.indices - first[rows]
        inside = (p >= 0) & (p <= self.k)
        if np.any(M.data[~inside] != 0.0):  # pragma: no cover - a basis outside its span
            raise GeometryError("B-spline basis has support outside its knot span")
        vals = np.zeros((len(u), self.k + 1))
        np.add.at(vals, (rows[inside], p[inside]), M.data[inside])
        return first, vals

    def _design_coef(self, u: np.ndarray, nu: int) -> sps.csr_matrix:
        """Basis values of the ``nu``-th derivative at ``u``, one column per scipy coefficient
        (before the periodic fold)."""
        k, t = self.k, self.t
        if nu == 0:
            return BSpline.design_matrix(self.wrap(u), t, k).tocsr()
        n = len(t) - k - 1
        D = sps.identity(n, format="csr")
        tk, kk = t, k
        for _ in range(nu):
            nn = len(tk) - kk - 1
            den = tk[kk + 1 : kk + nn] - tk[1:nn]
            f = np.where(den > 0, kk / np.where(den > 0, den, 1.0), 0.0)
            Dk = sps.diags([-f, f], [0, 1], shape=(nn - 1, nn), format="csr")
            D = Dk @ D
            tk, kk = tk[1:-1], kk - 1
        # (design_matrix takes the piecewise constant basis, kk = 0, as well)
        return (BSpline.design_matrix(self.wrap(u), tk, kk) @ D).tocsr()

    def span_of(self, u: np.ndarray) -> np.ndarray:
        b = self.breaks
        return np.clip(np.searchsorted(b, self.wrap(u), side="right") - 1, 0, len(b) - 2)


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
