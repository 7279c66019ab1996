"""The results of a fit: the design curve, its report, its forced stretches."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from fabkernel.curves._bspline import _Spline, _to_edge
from fabkernel.errors import InputError


@dataclass(frozen=True)
class ForcedStretch:
    """A stretch where ``r_min`` forced the curve farther than ``tol`` from the points."""

    first: int  #: index of the first point farther than tol
    last: int  #: index of the last one (inclusive)
    s_start: float  #: arc length along the curve (mm) at the first point's foot
    s_end: float  #: ... at the last point's foot
    max_dev: float  #: largest point-to-curve distance in the stretch (mm)

    @property
    def index_range(self) -> tuple[int, int]:
        return (self.first, self.last)

    @property
    def arc_range(self) -> tuple[float, float]:
        return (self.s_start, self.s_end)


@dataclass(frozen=True)
class FitReport:
    """What the fit achieved, measured on the final curve."""

    name: str
    poles: int
    max_dev: float  #: max distance points -> curve (mm)
    p95_dev: float  #: 95th percentile of the same distances (mm)
    min_radius: float  #: smallest radius of curvature along the curve (mm), inf for a line
    forced: tuple[ForcedStretch, ...]
    tol: float
    r_min: float | None
    length: float = 0.0  #: arc length of the curve (mm)

    @property
    def ok(self) -> bool:
        """Every point within tol and (if asked) the radius at least r_min: nothing forced."""
        r_ok = self.r_min is None or self.min_radius >= self.r_min
        return r_ok and self.max_dev <= self.tol and not self.forced

    def __str__(self) -> str:
        rad = "line" if not np.isfinite(self.min_radius) else f"{self.min_radius:.1f} mm"
        rmin = "" if self.r_min is None else f" (r_min {self.r_min:g})"
        s = (
            f"{self.name}: {self.poles} poles, dev max {self.max_dev:.3f} / p95 "
            f"{self.p95_dev:.3f} mm (tol {self.tol:g}), min radius {rad}{rmin}"
        )
        if self.forced:
            worst = max(f.max_dev for f in self.forced)
            s += f", {len(self.forced)} forced stretch(es) up to {worst:.1f} mm"
        return s


@dataclass(frozen=True)
class DesignCurve:
    """An exact design curve: one B-spline edge and the report of how it fits the data."""

    edge: object  # build123d.Edge
    report: FitReport
    _spline: "_Spline" = field(repr=False, compare=False, default=None)

    @property
    def degree(self) -> int:
        return self._spline.k

    @property
    def periodic(self) -> bool:
        return self._spline.periodic

    @property
    def poles(self) -> np.ndarray:
        """(m, 3) control points as stored in the Geom_BSplineCurve."""
        return self._spline.P.copy()

    @property
    def knots(self) -> np.ndarray:
        """Distinct knots as stored in the Geom_BSplineCurve (mults: ends k+1, else 1)."""
        return self._spline.breaks.copy()

    @property
    def domain(self) -> tuple[float, float]:
        return (float(self._spline.breaks[0]), float(self._spline.breaks[-1]))

    def sample(self, n: int) -> np.ndarray:
        """(n, 3) points evenly spaced in the curve parameter (about arc length).

        A periodic curve is sampled on [start, end): the first point is not repeated.
        """
        n = int(n)
        if n < 2:
            raise InputError(f"sample: n={n}; ask for at least 2 points")
        a, b = self.domain
        u = np.linspace(a, b, n, endpoint=not self.periodic)
        return self._spline(u)

    def derivative(self, u: np.ndarray, nu: int = 1) -> np.ndarray:
        """Derivative of order ``nu`` at parameters ``u``."""
        return self._spline(np.asarray(u, float), nu)

    def translated(self, offset) -> "DesignCurve":
        """The same curve moved by ``offset`` (mm): its poles moved, so it is exact, and its
        report holds (the movement it fits is taken to move with it)."""
        v = np.asarray(offset, float).reshape(3)
        if not np.isfinite(v).all():
            raise InputError(f"translated: offset {offset!r} must be three finite numbers of mm")
        sp = self._spline.with_poles(self._spline.P + v)
        return DesignCurve(_to_edge(sp, self.report.name), self.report, sp)

    def on_level(self, z: float) -> "DesignCurve":
        """The same curve with every pole at height ``z``: exactly in that horizontal plane. For
        a curve fitted to points of one height, whose poles the solver left a few nanometres off
        it; each point of the curve moves by at most the largest pole's move (the basis sums to
        one), which the report's deviations take in."""
        z = float(z)
        if not np.isfinite(z):
            raise InputError(f"on_level: z={z!r} must be a finite height in mm")
        P = self._spline.P.copy()
        moved = float(np.abs(P[:, 2] - z).max())
        P[:, 2] = z
        sp = self._spline.with_poles(P)
        r = self.report
        report = dataclasses.replace(r, max_dev=r.max_dev + moved, p95_dev=r.p95_dev + moved)
        return DesignCurve(_to_edge(sp, r.name), report, sp)

