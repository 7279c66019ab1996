"""Splitting a bent tube into pieces that fit the stock: cuts on straights, each joined again by a
splice (an internal sleeve and a butt weld, :mod:`fabkernel.parts.splice`).

CHS comes in 6 m and 12 m lengths (``tables/stock_lengths.csv``). An edge tube whose cut length
(its bend table's: grip + developed length + tail) is longer is cut into consecutive pieces,
each bent on its own and spliced on site. :func:`split_centreline` chooses the cuts:

* **only on straights**, at a point that leaves on each side at least the *splice straight*
  (:func:`splice_straight_mm`): half the sleeve, plus a clamp length between the sleeve's end and
  the bend. In rotary-draw bending the clamp die holds the straight just before each bend (in
  feed order) over a clamp length, and marks or ovalises the bore there; the grip allowance of
  the bend table (counted in every piece's cut length) only gives the clamp something to hold
  when the first straight is short, and is cut off. A sleeve must go into a round bore, so it
  ends a clamp length short of the bend. The shop may load a piece from either end, so both
  sides of a cut get the same straight. The clamp is the centreline's (``Centreline.clamp``),
  else ``tables.CLAMP_FACTOR`` x OD, the figure the fitter keeps between bends.
* two cuts on one straight stand at least two splice straights apart (their sleeves do not meet);
* **fewest pieces**, then **as even as possible**: the longest piece is as short as any split
  into that many pieces allows (found by bisection), and each cut then lies as near the even
  share of what is left as the rest of the split allows.

Why even rather than "splices on the longest straights": once a cut has its splice straight on
both sides, more straight does not make the splice better; the even split leaves every piece
the most margin under its stock length (a piece that is bent wrong can be made again from the
same stock), and the longest piece as short as it can be for the galvanising bath, the truck and
the bender's table.

Every piece is a :class:`~fabkernel.curves.bending.Centreline` of the same die and tube; piece k
ends exactly where piece k+1 starts (the same coordinates), the developed lengths add up to the
original's, and each piece's bend table round-trips to its IPs. :func:`piece_at` tells a part that
lands on a split tube which piece it lands on.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from fabkernel import tables
from fabkernel.errors import GeometryError, InputError

from ._linearc_geom import _fillet, _fillet_dist
from .bending import Centreline

__all__ = ["piece_at", "splice_straight_mm", "split_centreline"]

#: Interval ends closer than this (mm) are the same point (float noise on arc lengths of 20 m).
_EPS_MM = 1e-7
#: The pieces may be this much (mm) longer than the shortest longest piece the bisection finds.
_SLACK_MM = 1e-6
#: two places for a cut this close in merit are a tie (mm)
_TIE_MM = 0.01
#: Bisection steps for the shortest longest piece: 60 halvings of a few metres is below 1e-12 mm.
_BISECTIONS = 60


def splice_straight_mm(od: float, clamp: float | None = None) -> float:
    """The straight (mm) a splice needs on each side of its cut on a tube of outside diameter
    ``od``: half the sleeve (``tables.figure("splice_sleeve_each_side_x_od")`` x OD) plus the
    clamp length (``clamp``, default ``tables.CLAMP_FACTOR`` x OD) between the sleeve's end and the
    bend, where the bender's clamp die holds the tube."""
    od = float(od)
    if not (math.isfinite(od) and od > 0):
        raise InputError(f"tube od {od!r} must be a positive number of mm")
    clamp = tables.CLAMP_FACTOR * od if clamp is None or clamp <= 0 else float(clamp)
    return tables.figure("splice_sleeve_each_side_x_od") * od + clamp


def _straight_spans(cl: Centreline):
    """Per straight k: (arc length where it starts, where it ends); and the developed length."""
    spans, s = [], 0.0
    for k, straight in enumerate(cl.straights):
        spans.append((s, s + straight))
        s += straight
        if k < len(cl.bends):
            s += cl.bends[k].arc_length
    return spans, s


def _merge(intervals):
    out = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + _EPS_MM:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [tuple(iv) for iv in out]


def _meet(a, b):
    """Intersection of two sorted unions of closed intervals."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo <= hi + _EPS_MM:
            out.append((lo, max(lo, hi)))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


class _Plan:
    """Where cuts may go (``allowed``: a sorted union of intervals of arc length) and how far
    apart consecutive cuts may be, as reach sets over that union."""

    def __init__(self, allowed, length: float, gap: float):
        self.allowed, self.length, self.gap = allowed, length, gap

    def _forward(self, reach, span: float, first: bool):
        lo_off = 0.0 if first else self.gap  # the tube's own end needs no splice straight
        grown = _merge([(lo + lo_off, hi + span) for lo, hi in reach if hi + span >= lo + lo_off])
        return _meet(self.allowed, grown)

    def pieces(self, span: float, limit: int) -> int | None:
        """Fewest pieces none longer than ``span`` (developed mm), or None within ``limit``."""
        reach, first = [(0.0, 0.0)], True
        for m in range(1, limit + 1):
            if reach and reach[-1][1] + span >= self.length - _EPS_MM:
                return m
            reach = self._forward(reach, span, first)
            first = False
            if not reach:
                return None
        return None

    def backward(self, span: float, m: int):
        """``back[j]``: the cut positions from which the tube's end is reached in j more pieces
        none longer than ``span`` (j = 1 .. m-1)."""
        back = {1: _meet(self.allowed, [(self.length - span, self.length)])}
        for j in range(2, m):
            grown = _merge([(lo - span, hi - self.gap) for lo, hi in back[j - 1] if hi - self.gap >= lo - span])
            back[j] = _meet(self.allowed, grown)
        return back


def _nearest_in(intervals, target: float) -> float:
    """The point of ``intervals`` nearest ``target``; of points as near within :data:`_TIE_MM`,
    the first along the tube. Ties are common by construction (a cut kept clear of a bar that
    lands on the middle has as good a place on either side), and a tie broken by float noise
    gives other pieces on another machine."""
    near = [(abs(x - target), x) for x in (min(max(target, lo), hi) for lo, hi in intervals)]
    if not near:
        return None
    best = min(d for d, _ in near)
    return min(x for d, x in near if d <= best + _TIE_MM)


def _label(name: str | None) -> str:
    return f"tube {name}" if name else "tube"


def split_centreline(
    cl: Centreline,
    max_cut_mm: float,
    *,
    grip: float | None = None,
    tail: float | None = None,
    min_straight_each_side: float | None = None,
    name: str | None = None,
    avoid: Sequence[tuple[float, float]] = (),
) -> list[Centreline]:
    """``cl`` cut on its straights into the fewest consecutive pieces whose cut lengths (their bend
    tables' with the allowances ``grip`` and ``tail``, defaults as :meth:`Centreline.bend_table`)
    are at most ``max_cut_mm``, as even as possible (see the module docstring).

    Every cut leaves at least ``min_straight_each_side`` (mm; default :func:`splice_straight_mm`
    of the tube's OD and the centreline's clamp) of straight on both sides. A centreline that fits
    the stock comes back as the one piece ``[cl]``. The pieces carry no ``deviation`` (each lies on
    the original, so its distance to the design is no more than the original's). ``avoid``: arc
    intervals (mm from the start) where no cut may go, e.g. where bars will be welded on: a
    saddle weld over a butt weld needs the butt ground flush. Raises :class:`InputError` naming the tube
    (``name``), the stretch (arc lengths from the start) with no place for a cut that is longer
    than a piece may be, and the stock length.
    """
    who = _label(name)
    try:
        max_cut = float(max_cut_mm)
    except (TypeError, ValueError):
        raise InputError(f"{who}: max_cut_mm {max_cut_mm!r} is not a length in mm") from None
    if not (math.isfinite(max_cut) and max_cut > 0):
        raise InputError(f"{who}: max_cut_mm {max_cut_mm!r} must be a positive length in mm (the stock length)")
    table = cl.bend_table(grip=grip, tail=tail)  # validates the allowances as the shop's table does
    grip, tail = table.grip_mm, table.tail_mm
    if table.cut_length_mm <= max_cut:
        return [cl]
    if min_straight_each_side is None:
        if not cl.od:
            raise InputError(f"{who}: the centreline has no tube OD; give min_straight_each_side (mm)")
        need = splice_straight_mm(cl.od, cl.clamp)
    else:
        need = float(min_straight_each_side)
        if not (math.isfinite(need) and need >= 0):
            raise InputError(f"{who}: min_straight_each_side {min_straight_each_side!r} must be >= 0 mm")
    span = max_cut - grip - tail  # the longest developed length a piece may have
    if span <= 2 * need:
        raise InputError(
            f"{who}: stock {max_cut:g} mm less grip {grip:g} and tail {tail:g} mm leaves {span:g} mm per piece, "
            f"no more than the {2 * need:g} mm of straight one splice takes; use longer stock"
        )
    spans, length = _straight_spans(cl)
    allowed = [(a + need, b - need) for a, b in spans if b - a >= 2 * need - _EPS_MM]
    allowed = [(lo, max(lo, hi)) for lo, hi in allowed]
    for a, b in avoid:
        allowed = [piece for lo, hi in allowed
                   for piece in ((lo, min(hi, a)), (max(lo, b), hi)) if piece[1] >= piece[0] and not (a <= lo and hi <= b)]
    # the stretches between places a cut may go (the tube's ends count as such places)
    marks = [(0.0, 0.0)] + allowed + [(length, length)]
    for (_, e), (g, _) in zip(marks, marks[1:]):
        if g - e > span + _EPS_MM:
            raise InputError(
                f"{who}: cannot be split for {max_cut:g} mm stock: from s={e:.0f} to s={g:.0f} mm "
                f"({g - e:.0f} mm developed, plus grip {grip:g} and tail {tail:g} mm) no straight has the "
                f"{2 * need:.0f} mm a splice needs ({need:.0f} mm each side of the cut), and a piece may be at most "
                f"{span:.0f} mm; refit the tube with longer straights there (a larger bend tolerance), or use longer stock"
            )
    plan = _Plan(allowed, length, 2 * need)
    limit = len(allowed) + int(length // max(span - 2 * need, 1e-9)) + 2
    m = plan.pieces(span, limit)
    if m is None:  # cannot happen when every stretch above fits; kept as a guard
        raise InputError(f"{who}: found no split for {max_cut:g} mm stock")
    # the shortest longest piece with m pieces
    lo, hi = length / m, span
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if plan.pieces(mid, m) is not None:
            hi = mid
        else:
            lo = mid
    # a micrometre over the bisection's bound: the sets below are built by float interval
    # arithmetic, and the bound itself is feasible only to the tolerance of that arithmetic
    best = min(span, hi + _SLACK_MM)
    back = plan.backward(best, m)
    cuts, prev = [], 0.0
    for k in range(1, m):
        window = [(prev + (0.0 if k == 1 else 2 * need), prev + best)]
        choice = _meet(_meet(plan.allowed, window), back[m - k])
        if not choice:  # float noise at the bisection's bound: the window a hair wider
            window = [(window[0][0], min(window[0][1] + _SLACK_MM, prev + span))]
            choice = _meet(_meet(plan.allowed, window), back[m - k])
        if not choice:
            raise GeometryError(f"{who}: the split into {m} pieces found no place for cut {k}; report this tube")
        target = prev + (length - prev) / (m - k + 1)
        prev = _nearest_in(choice, target)
        cuts.append(prev)
    return _pieces(cl, spans, cuts)


def _pieces(cl: Centreline, spans, cuts: Sequence[float]) -> list[Centreline]:
    f = cl._fillet if cl._fillet is not None else _fillet(cl.ips, cl.clr)
    points = []
    for c in cuts:
        k = next(i for i, (a, b) in enumerate(spans) if a - _EPS_MM <= c <= b + _EPS_MM)
        a = spans[k][0]
        points.append((k, f.line_a[k] + (c - a) * f.d[k]))
    ends = [(0, cl.ips[0])] + points + [(len(spans) - 1, cl.ips[-1])]
    out = []
    for (k0, p0), (k1, p1) in zip(ends, ends[1:]):
        ips = np.vstack([p0, cl.ips[k0 + 1 : k1 + 1], p1])
        out.append(cl.with_ips(ips))
    return out


def piece_at(pieces: Sequence[Centreline], point) -> int:
    """The index of the piece whose centreline is nearest ``point`` (x, y, z mm), by the exact
    distance to its lines and arcs. At a cut both neighbours are at distance 0: the earlier
    piece is named."""
    p = np.asarray(point, dtype=float).reshape(1, 3)
    if not np.all(np.isfinite(p)):
        raise InputError(f"point {point!r} must be finite (x, y, z) in mm")
    if not pieces:
        raise InputError("no pieces to look in")
    dist = [float(_fillet_dist(p, c._fillet if c._fillet is not None else _fillet(c.ips, c.clr))[0]) for c in pieces]
    return int(np.argmin(dist))
