"""Rotary-draw bending: line-arc-line centrelines fitted to a design curve, and their bend table.

A rotary-draw bender makes only two things: straights and arcs of the die's centreline radius
(CLR). :func:`line_arc_centreline` turns a design curve (a build123d Edge or dense points on it)
into such a centreline: a polyline of intersection points (IPs) whose corners are filleted with
the CLR, every straight between two bends at least a clamp length long, within ``tol_bend`` of
the design curve both ways, with few bends.

Algorithm (greedy on tangent lines, then local minimax reduction):

1. resample the design curve uniformly by arc length; tangents and principal normals by
   finite differences;
2. greedy: every straight lies on a line through a design point (a *station*, shifted about half the
   tolerance towards the centre of curvature, or not shifted) along the design's tangent there. From the
   current line, the farthest next station is taken for which the IP (the point of the current
   line closest to the station's tangent line), the CLR fillets and the straights keep all
   design points in the window within tolerance both ways, and every straight between bends at
   least a clamp long. A tight turn thus becomes one bend whose IP sits outside the curve where
   its tangent lines meet. When no next station works, it backtracks to spread-out earlier
   choices (and, at the start, to chords instead of the start tangent);
3. reduce (optional, ``reduce=True``): try deleting every bend, smallest first, moving its
   neighbouring IPs (Nelder-Mead on their coordinates, minimising the largest local deviation
   with penalties for short straights); keep the deletions that stay within tolerance;
4. verify the finished centreline against the design both ways (design to centreline exactly,
   centreline to design on 2 mm samples); where it is off, insert an IP and repeat;
5. merge small bends (``min_bend_deg``, by default the ``bend.min_angle`` rule of
   ``tables/rules.csv``): a rotary-draw bender cannot make a bend below its angle tolerance, so
   every bend smaller than that is deleted, smallest first (as it stands, else with its two
   neighbouring IPs re-optimised), wherever the centreline still passes step 4's check, and
   kept otherwise; the kept ones are :attr:`Centreline.small_bends`.

Modules: :mod:`._linearc_geom` (sampling, tolerances, distances, fillet geometry),
:mod:`._linearc_greedy` (step 2), :mod:`._linearc_fitter` (steps 3-4's local moves); this module
keeps the public types, construction from IPs, measurement and the driver.

Speed (10-15 m curves, tol 40 mm): the greedy evaluates the feasibility checks of many stations
at once and replays its one-by-one scan over the results (same decisions), and measures only
the design points that the unchanged part of the local centreline does not already cover; the
optimiser's objective computes the same distances with fewer array operations; reduce gives up
a deletion whose optimiser is far from tolerance early (:data:`._linearc_fitter.REDUCE_SCREEN`);
edges are sampled uniformly in parameter (then by arc length) instead of by exact abscissa.
None of this touches step 4: the result is measured on every design point and on 2 mm
centreline samples, exactly as before.

The bend table (:class:`BendTable`) gives per bend the LRA triple: length of straight before it,
rotation (plane change about the straight, signed, degrees) and bend angle; plus the cut length
with grip and tail allowances, and the die angles, straights to feed and cut length with the
material's springback and elongation (``tables/bending_allowances.csv``). :meth:`BendTable.to_ips`
turns the nominal LRA back into IP coordinates.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from fabkernel.curves._linearc_fitter import _Fitter
from fabkernel.curves._linearc_geom import (  # noqa: F401  (re-exported: biarc.py and callers use these)
    BACKTRACK_FRACTIONS,
    CENTRELINE_SAMPLE_MM,
    DESIGN_SPACING_MM,
    GRIP_FACTOR,
    MAX_BEND_DEG,
    MIN_BEND_DEG,
    MIN_LENGTH_MM,
    MIN_POINTS,
    OPT_MAX_POINTS,
    START_CHORDS_MM,
    TAIL_FACTOR,
    TOL_MARGIN,
    _check_positive,
    _dist_arcs,
    _dist_lines,
    _edge_points,
    _fillet,
    _Fillet,
    _fillet_dist,
    _fillet_samples,
    design_points,
    dist_to_polyline,
)
from fabkernel.curves._linearc_greedy import _Greedy, _closest_on_first, _tangent_frames  # noqa: F401
from fabkernel.curves.bend_table import BendRow, BendTable
from fabkernel.errors import FabError, GeometryError, InputError
from fabkernel import tables


# =========================================================================================
# public result types
# =========================================================================================


@dataclass(frozen=True)
class Bend:
    """One bend of a line-arc centreline. Lengths mm, angles degrees."""

    index: int
    ip: tuple[float, float, float]
    angle_deg: float
    radius: float
    tangent_length: float
    arc_length: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    centre: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class SmallBend:
    """A bend smaller than the minimum bend angle that could not be merged into the straights.

    ``index`` is its bend number (1-based) on the centreline, ``deviation_mm`` the largest
    deviation from the design the centreline would have without it (the best of the tries), and
    ``why`` what stopped the merge: ``"tolerance"`` (that deviation is above ``tol_bend``) or
    ``"clamp"`` (a straight would get shorter than the clamp, or a fillet would not fit).
    """

    index: int
    angle_deg: float
    ip: tuple[float, float, float]
    deviation_mm: float
    why: str


@dataclass(frozen=True)
class Deviation:
    """Largest distance (mm) design-to-centreline and centreline-to-design."""

    design_to_centreline: float
    centreline_to_design: float

    @property
    def max(self) -> float:
        return max(self.design_to_centreline, self.centreline_to_design)


@dataclass(frozen=True)
class Centreline:
    """A tangent-continuous line-arc-line centreline: IPs filleted at one CLR."""

    ips: np.ndarray  # (M,3): start, IP1..IPn, end
    clr: float
    clamp: float
    od: float | None
    section: tables.CHS | None
    bends: tuple[Bend, ...]
    straights: tuple[float, ...]  # len(bends)+1 straight lengths
    deviation: Deviation | None = None
    _fillet: _Fillet | None = field(default=None, repr=False, compare=False)
    #: the minimum bend angle the fit held it to (degrees; None: not checked, 0: the pass was off)
    min_bend_deg: float | None = None
    #: bends under ``min_bend_deg`` that stay because merging them would break the tolerance or
    #: the clamp length (a caller reports them, e.g. as Findings of rule ``bend.min_angle``)
    small_bends: tuple[SmallBend, ...] = ()

    @property
    def length(self) -> float:
        """Developed centreline length (mm)."""
        return float(sum(self.straights) + sum(b.arc_length for b in self.bends))

    @property
    def n_bends(self) -> int:
        return len(self.bends)

    @property
    def bends_per_m(self) -> float:
        return self.n_bends / (self.length / 1000.0)

    @property
    def min_inner_straight(self) -> float:
        """Shortest straight between two bends (inf with fewer than 2 bends)."""
        inner = self.straights[1:-1]
        return float(min(inner)) if inner else math.inf

    def edges(self):
        """The centreline as build123d Edges: lines and circular arcs, in order."""
        from build123d import Edge

        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        out = []
        for k in range(len(f.d)):
            a, b = f.line_a[k], f.line_b[k]
            if np.linalg.norm(b - a) > 1e-9:
                out.append(Edge.make_line(tuple(a), tuple(b)))
            if k < len(f.theta):
                th = f.theta[k]
                c = f.centre[k]
                mid = c + self.clr * (math.cos(th / 2) * f.u[k] + math.sin(th / 2) * f.v[k])
                out.append(Edge.make_three_point_arc(tuple(f.t_in[k]), tuple(mid), tuple(f.t_out[k])))
        return out

    @property
    def wire(self):
        """The centreline as one build123d Wire (G1: lines tangent to arcs)."""
        from build123d import Wire

        try:
            return Wire(self.edges())
        except Exception as exc:  # OCC refuses to connect the edges
            raise GeometryError(f"line-arc centreline with {self.n_bends} bends could not be joined into a wire: {exc}") from exc

    @property
    def digest(self) -> str:
        """A key of its geometry (IPs and CLR): equal for two centrelines that bend alike."""
        return hashlib.sha1(np.ascontiguousarray(self.ips, float).tobytes() + np.float64(self.clr).tobytes()).hexdigest()

    def with_ips(self, ips) -> "Centreline":
        """The centreline of the same die, clamp and tube on other IPs (a move or a cut of this
        one); no deviation is carried (it is measured against a design, which moved)."""
        return centreline_from_ips(ips, clr=self.clr, clamp=self.clamp, od=self.od, section=self.section)

    def sample(self, step: float = CENTRELINE_SAMPLE_MM) -> np.ndarray:
        """Points along the centreline about ``step`` apart."""
        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        return _fillet_samples(f, step)

    def bend_table(
        self,
        *,
        grip: float | None = None,
        tail: float | None = None,
        allowance: str | tables.BendingAllowance | None = "steel_chs",
    ) -> BendTable:
        """The LRA bend table. Default allowances: grip = 2 x OD, tail = 1 x OD (0 without OD).

        ``allowance``: the springback and elongation of the tube's material, a material id of
        ``tables/bending_allowances.csv`` (default ``steel_chs``, the S235JRH of the EN 10219
        sections) or a :class:`~fabkernel.tables.BendingAllowance`; None for none. The
        proportional springback is taken at this centreline's CLR / OD.
        """
        if isinstance(allowance, str):
            allowance = tables.bending_allowance(allowance)
        od = self.od or 0.0
        grip = GRIP_FACTOR * od if grip is None else float(grip)
        tail = TAIL_FACTOR * od if tail is None else float(tail)
        if not (math.isfinite(grip) and grip >= 0 and math.isfinite(tail) and tail >= 0):
            raise InputError(f"grip {grip!r} and tail {tail!r} allowances must be >= 0 mm")
        f = self._fillet if self._fillet is not None else _fillet(self.ips, self.clr)
        rows = []
        n_prev = None
        for i, b in enumerate(self.bends):
            d = f.d[i]
            n = np.asarray(b.normal)
            if n_prev is None:
                rot = 0.0
            else:
                rot = math.degrees(math.atan2(np.dot(np.cross(n_prev, n), d), np.dot(n_prev, n)))
            n_prev = n
            rows.append(
                BendRow(i + 1, self.straights[i], rot, b.angle_deg, self.clr, b.arc_length, *b.ip)
            )
        if self.bends:
            first_normal = tuple(self.bends[0].normal)
        else:
            first_normal = tuple(_any_perp(f.d[0]))
        extra = {}
        if allowance is not None:
            extra = dict(
                springback_factor=allowance.springback_at(self.clr, self.od),
                springback_deg=allowance.springback_deg,
                elongation_pct_of_arc=allowance.elongation_pct_of_arc,
                allowance_material=allowance.material,
            )
        return BendTable(
            tuple(rows),
            self.straights[-1],
            self.clr,
            grip,
            tail,
            tuple(self.ips[0]),
            tuple(self.ips[-1]),
            tuple(f.d[0]),
            first_normal,
            **extra,
        )


def _any_perp(d: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    p = np.cross(d, a)
    return p / np.linalg.norm(p)


def _resolve_die(od, section, clr, clamp) -> tuple[float, float, float, tables.CHS | None]:
    sec = None
    if section is not None:
        sec = tables.chs(section)
        if od is not None and abs(float(od) - sec.od) > 1e-9:
            raise InputError(f"od {od!r} disagrees with section {sec.name}; give one of them")
        od = sec.od
    if od is None:
        raise InputError("give the tube: od=<mm> or section='42.4x3.2'")
    od = _check_positive("od", od, "give the tube's outside diameter in mm")
    if clr is None:
        clr = tables.DEFAULT_CLR_FACTOR * od
    else:
        clr = _check_positive("clr", clr, "give the die's centreline radius in mm")
        clr = tables.check_clr(od, clr)
    if clamp is None:
        clamp = tables.CLAMP_FACTOR * od
    else:
        clamp = float(clamp)
        if not math.isfinite(clamp) or clamp < 0:
            raise InputError(f"clamp = {clamp!r} must be >= 0 mm; give the clamp die length")
    if clr <= od / 2.0:
        raise InputError(f"clr {clr:g} mm is not larger than the tube radius {od / 2:g} mm; use a larger die")
    return od, clr, clamp, sec


def centreline_from_ips(
    ips, *, clr: float, clamp: float = 0.0, od: float | None = None, section=None, design=None
) -> Centreline:
    """The line-arc centreline of a given IP polyline [start, IP1, ..., end], filleted at ``clr``.

    Raises :class:`GeometryError` when a fillet does not fit (a straight would be negative, or a
    bend >= 180°). Straights shorter than ``clamp`` are allowed here (see
    :attr:`Centreline.min_inner_straight`); the fitter never makes them. With ``design`` the
    deviation both ways is measured.
    """
    ips = np.asarray(ips, dtype=float)
    if ips.ndim != 2 or ips.shape[1] != 3 or len(ips) < 2 or not np.all(np.isfinite(ips)):
        raise InputError(f"IPs must be a finite (M>=2, 3) array, got shape {ips.shape}")
    sec = tables.chs(section) if section is not None else None
    if sec is not None:
        od = sec.od
    clr = _check_positive("clr", clr, "give the die's centreline radius in mm")
    # drop vertices that do not bend
    keep = [0]
    for i in range(1, len(ips) - 1):
        a, b, c = ips[keep[-1]], ips[i], ips[i + 1]
        u, w = b - a, c - b
        if np.linalg.norm(u) < 1e-9:
            continue
        cosang = np.dot(u, w) / max(np.linalg.norm(u) * np.linalg.norm(w), 1e-300)
        if math.degrees(math.acos(min(1.0, max(-1.0, cosang)))) >= MIN_BEND_DEG:
            keep.append(i)
    keep.append(len(ips) - 1)
    ips = ips[keep]
    f = _fillet(ips, clr)
    if np.any(f.seg < 1e-9):
        raise GeometryError("two IPs coincide; remove the duplicate")
    if np.any(np.degrees(f.theta) > MAX_BEND_DEG):
        k = int(np.argmax(f.theta))
        raise GeometryError(f"bend {k + 1} of {math.degrees(f.theta[k]):.1f}° is too sharp for one draw; split it")
    if np.any(f.straights < -1e-9):
        k = int(np.argmin(f.straights))
        raise GeometryError(
            f"fillets of CLR {clr:g} mm overlap on straight {k} ({f.straights[k]:.1f} mm); "
            "use a smaller CLR or IPs farther apart"
        )
    bends = []
    for i in range(len(f.theta)):
        n = np.cross(f.d[i], f.d[i + 1])
        n /= np.linalg.norm(n)
        bends.append(
            Bend(
                i + 1,
                tuple(ips[i + 1]),
                math.degrees(f.theta[i]),
                clr,
                float(f.t[i]),
                float(clr * f.theta[i]),
                tuple(f.t_in[i]),
                tuple(f.t_out[i]),
                tuple(f.centre[i]),
                tuple(n),
            )
        )
    cl = Centreline(ips, clr, float(clamp), od, sec, tuple(bends), tuple(float(s) for s in np.maximum(f.straights, 0.0)), None, f)
    if design is not None:
        D = design_points(design) if hasattr(design, "wrapped") else np.asarray(design, float)
        object.__setattr__(cl, "deviation", measure_deviation(D, cl))
    return cl


def measure_deviation(D: np.ndarray, cl: Centreline, step: float = CENTRELINE_SAMPLE_MM) -> Deviation:
    """Deviation both ways between dense design points D and a centreline.

    Design-to-centreline is exact (point to every line and arc); centreline-to-design uses
    centreline samples ``step`` apart against the design polyline.
    """
    f = cl._fillet if cl._fillet is not None else _fillet(cl.ips, cl.clr)
    d2c = 0.0
    for i in range(0, len(D), 512):
        d2c = max(d2c, float(_fillet_dist(D[i : i + 512], f).max()))
    S = _fillet_samples(f, step)
    c2d = float(dist_to_polyline(S, D).max())
    return Deviation(d2c, c2d)


def _default_min_bend(min_bend_deg) -> float:
    if min_bend_deg is None:
        return tables.rule_limit("bend.min_angle")
    value = float(min_bend_deg)
    if not math.isfinite(value) or not 0.0 <= value < MAX_BEND_DEG:
        raise InputError(f"min_bend_deg = {min_bend_deg!r} must be >= 0 degrees (0 keeps every bend)")
    return value


def _measured(fit: _Fitter, D: np.ndarray, od, sec) -> tuple[Centreline, np.ndarray, np.ndarray]:
    """The centreline of the fitter's IPs and its deviation both ways: every design point to the
    exact lines and arcs, and centreline samples :data:`CENTRELINE_SAMPLE_MM` apart to the
    design polyline (the check of step 4)."""
    cl = centreline_from_ips(np.asarray(fit.ips), clr=fit.r, clamp=fit.clamp, od=od, section=sec)
    f = cl._fillet
    d2c = np.concatenate([_fillet_dist(D[i : i + 1024], f) for i in range(0, len(D), 1024)])
    c2d = dist_to_polyline(_fillet_samples(f, CENTRELINE_SAMPLE_MM), D, fit.tree)
    return cl, d2c, c2d


def _merge_small_bends(fit: _Fitter, D: np.ndarray, min_bend_deg: float, od, sec) -> dict:
    """Step 5: delete every bend under ``min_bend_deg`` (smallest first) wherever the centreline
    still passes step 4's check and keeps its clamp lengths: first with the other IPs where they
    are, then with the two IPs beside it re-optimised. Returns {rounded IP: (deviation, why)}
    of the small bends that stay."""
    kept: dict = {}

    def passes() -> tuple[bool, float, str]:
        if fit.violating_segments():
            return False, math.inf, "clamp"
        try:
            _, d2c, c2d = _measured(fit, D, od, sec)
        except GeometryError:
            return False, math.inf, "clamp"
        dev = max(float(d2c.max()), float(c2d.max()))
        return dev <= fit.tol, dev, "tolerance"

    while True:
        f = _fillet(np.asarray(fit.ips), fit.r)
        angles = np.degrees(f.theta)
        todo = [int(j) + 1 for j in np.argsort(angles)
                if angles[j] < min_bend_deg and tuple(np.round(fit.ips[int(j) + 1], 6)) not in kept]
        if not todo:
            return kept
        i = todo[0]
        key = tuple(np.round(fit.ips[i], 6))
        snap = fit._snapshot()
        del fit.ips[i]
        del fit.anc[i]
        ok, dev, why = passes()
        if not ok and fit.n > 2:
            fit.optimise([i - 1, i])
            ok2, dev2, why2 = passes()
            ok = ok2
            if dev2 < dev or why == "clamp":
                dev, why = dev2, why2
        if not ok:
            fit._restore(snap)
            kept[key] = (dev, why)


def _small_bends(cl: Centreline, kept: dict, min_bend_deg: float) -> tuple[SmallBend, ...]:
    out = []
    for b in cl.bends:
        if b.angle_deg < min_bend_deg:
            dev, why = kept.get(tuple(np.round(cl.ips[b.index], 6)), (math.nan, "tolerance"))
            out.append(SmallBend(b.index, b.angle_deg, b.ip, float(dev), why))
    return tuple(out)


def merge_small_bends(cl: Centreline, design, *, tol_bend: float, min_bend_deg: float | None = None) -> Centreline:
    """``cl`` without its bends under ``min_bend_deg`` (default: the ``bend.min_angle`` rule)
    wherever it stays within ``tol_bend`` of ``design`` both ways and keeps its clamp lengths;
    the bends that stay are :attr:`Centreline.small_bends`. This is step 5 of
    :func:`line_arc_centreline`, for a centreline made another way (e.g. from IPs)."""
    tol = _check_positive("tol_bend", tol_bend, "give the allowed deviation in mm, e.g. tol_bend=10")
    min_bend = _default_min_bend(min_bend_deg)
    D = design_points(design, min(DESIGN_SPACING_MM, tol / 2.0)) if hasattr(design, "wrapped") else np.asarray(design, float)
    fit = _Fitter(D, cl.clr, cl.clamp, tol, ips=list(cl.ips))
    kept = _merge_small_bends(fit, D, min_bend, cl.od, cl.section) if min_bend > 0 else {}
    out, d2c, c2d = _measured(fit, D, cl.od, cl.section)
    object.__setattr__(out, "deviation", Deviation(float(d2c.max()), float(c2d.max())))
    object.__setattr__(out, "min_bend_deg", min_bend)
    object.__setattr__(out, "small_bends", _small_bends(out, kept, min_bend))
    return out


def line_arc_centreline(
    design,
    *,
    od: float | None = None,
    section=None,
    clr: float | None = None,
    clamp: float | None = None,
    tol_bend: float,
    reduce: bool = True,
    min_bend_deg: float | None = None,
) -> Centreline:
    """Fit a rotary-draw centreline (lines and arcs of radius ``clr``) to a design curve.

    ``design``: build123d Edge/Wire or (N,3) dense points (mm). Give the tube as ``od`` (mm) or
    ``section`` (``"42.4x3.2"`` or a :class:`~fabkernel.tables.CHS`). ``clr`` defaults to 3 x OD
    and must be one of the dies of :func:`fabkernel.tables.allowed_clrs`; ``clamp`` (shortest
    straight between bends) defaults to 2 x OD. The result is within ``tol_bend`` (mm) of the
    design curve both ways, verified after construction; otherwise :class:`GeometryError`.

    ``min_bend_deg``: bends smaller than this are merged into the straights where the result
    stays within ``tol_bend`` (step 5 of the module docstring); those that cannot be are
    :attr:`Centreline.small_bends`. Default: the limit of rule ``bend.min_angle``
    (``tables/rules.csv``); 0 switches the pass off.
    """
    tol = _check_positive("tol_bend", tol_bend, "give the allowed deviation in mm, e.g. tol_bend=10")
    min_bend = _default_min_bend(min_bend_deg)
    od, clr, clamp, sec = _resolve_die(od, section, clr, clamp)
    D = design_points(design, min(DESIGN_SPACING_MM, tol / 2.0))
    greedy = _Greedy(D, clr, clamp, tol, tol * TOL_MARGIN)
    length = float(np.linalg.norm(np.diff(D, axis=0), axis=1).sum())
    ips = greedy.run(budget=int(10 * length / max(clamp, 0.5 * clr)) + 200)
    fit = _Fitter(D, clr, clamp, tol, ips=ips)
    budget = 4 * fit.n + 50
    fit.repair(budget)
    if reduce:
        fit.reduce()
    for _ in range(10):
        fit.refine(budget)
        fit.repair(budget)
        bad = fit.violating_segments()
        if bad:
            k = bad[0]
            raise GeometryError(
                f"line-arc fit cannot keep straight {k} at least clamp {clamp:g} mm long with CLR {clr:g} mm "
                f"within tol {tol:g} mm (near design point {fit.anc[k]}); use a larger tol_bend, a smaller CLR or clamp, "
                "or a smoother design curve"
            )
        cl, fit.dev, c2d = _measured(fit, D, od, sec)
        d2c = float(fit.dev.max())
        if d2c <= tol and float(c2d.max()) <= tol:
            kept = {}
            if min_bend > 0 and any(b.angle_deg < min_bend for b in cl.bends):
                kept = _merge_small_bends(fit, D, min_bend, od, sec)
                cl, d2c_all, c2d = _measured(fit, D, od, sec)
                d2c = float(d2c_all.max())
            object.__setattr__(cl, "deviation", Deviation(d2c, float(c2d.max())))
            object.__setattr__(cl, "min_bend_deg", min_bend)
            object.__setattr__(cl, "small_bends", _small_bends(cl, kept, min_bend))
            return cl
        if float(c2d.max()) > tol:
            S = _fillet_samples(cl._fillet, CENTRELINE_SAMPLE_MM)
            _, w = fit.tree.query(S[int(np.argmax(c2d))])
            fit.dev[int(w)] = max(fit.dev[int(w)], 2 * tol)
    raise GeometryError(
        f"line-arc centreline could not be verified within tol {tol:g} mm; use a larger tol_bend or a smaller CLR"
    )


__all__ = [
    "Bend",
    "BendRow",
    "BendTable",
    "Centreline",
    "Deviation",
    "SmallBend",
    "centreline_from_ips",
    "design_points",
    "line_arc_centreline",
    "measure_deviation",
    "merge_small_bends",
]
