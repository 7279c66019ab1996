"""The drop nester: each part, at each turn the sheet rules allow, is let fall across the
sheet's width onto what lies there already, at every place along its length, and laid where
it leaves the least waste below it.

A sheet is held as its skyline: for each column of :data:`COLUMN_MM` along the sheet's length,
the highest point any part placed so far reaches in it. A part at one turn is held as its
profile: for each column it spans, the lowest and highest points of its outline there, measured
exactly with shapely (the outline clipped to the column), so a part that rests on the skyline
never reaches into what lies below. The skyline is widened by the spacing along the length
before a part falls, so two parts are the spacing apart both across and along the sheet. The
flat parts here are long strips (a panel between two tubes, unrolled): they lie along the sheet
and nest against each other's slanted and curved long edges, which is where a packing of their
boxes loses most.

The search is sheet by sheet, the way a nester fills a sheet before it starts the next: each
sheet takes the parts of the order, among ``search_iterations`` orders of the remaining parts
(the largest first, then that order shaken at random), that cover the most of it. The whole is
made from :data:`RESTARTS` seeds and the layout with the fewest sheets kept (then the one whose
last sheet is emptiest: the larger offcut). Random numbers come from the seed alone, so a
project gives the same sheets on every machine. The profile holds a part's whole outline: no
part is put into another's cut-out.

Every layout is checked again by :func:`fabkernel.drawings.nest.verify` on the parts' true
outlines, not by this module. Lengths mm.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..errors import GeometryError
from ..parts.sheet import SheetRules

__all__ = ["COLUMN_MM", "RESTARTS", "Profile", "profiles", "fill_sheet", "drop_sheets"]

#: the skyline's column along the sheet's length: a part is placed at a whole number of them,
#: and each column's lowest and highest points are exact, so it costs waste, never spacing
COLUMN_MM = 5.0
#: the whole search is made from this many seeds (``seed``, ``seed + 1``, ...); on the example's
#: 37 panels one seed in ten stops a sheet above the rest
RESTARTS = 3
#: each shaken order is the parts by area, each area times exp(N(0, this)): near the largest
#: first, with neighbours of like size swapped
SHAKE = 0.4
#: the outline the profiles are measured on holds the true outline, arcs included: it is the
#: outline sampled to 0.05 mm (its chords within that of the arcs) widened by this (mm)
WIDEN_MM = 0.1
#: kept beyond the spacing between two parts, against the rounding of the sums
SLACK_MM = 0.01


@dataclass(frozen=True)
class Profile:
    """One part at one turn, measured on its outline widened by :data:`WIDEN_MM`: placed at
    column ``i`` it is moved by (``margin - WIDEN_MM + i * column - x0``, dy), spans
    ``length`` from there, and in its column ``j`` reaches from ``lo[j] + dy`` to
    ``up[j] + dy``."""

    part_id: str
    angle_deg: float
    x0: float
    length: float
    lo: np.ndarray
    up: np.ndarray

    @property
    def columns(self) -> int:
        return len(self.lo)

    @property
    def height(self) -> float:
        return float(self.up.max() - self.lo.min())

    # what the search reads on every try, made once (the profile is frozen)
    @functools.cached_property
    def top(self) -> float:
        return float(self.up.max())

    @functools.cached_property
    def stands(self) -> np.ndarray:
        """1.0 in the columns where the part stands, 0.0 in those it only grazes."""
        return np.isfinite(self.lo).astype(float)

    @functools.cached_property
    def foot(self) -> float:
        """The sum of the part's lowest points over the columns where it stands."""
        return float(self.lo[np.isfinite(self.lo)].sum())


def _room(rules: SheetRules) -> tuple[float, float, float]:
    """(margin, length, width) the profiles may take: they hold the parts widened by
    WIDEN_MM, so they may come that much nearer the sheet's edge than the parts themselves (a
    part as long as the sheet inside its margin then touches the margin)."""
    m = rules.margin_mm - WIDEN_MM
    return m, rules.length_mm - 2.0 * m, rules.width_mm - 2.0 * m


def profiles(part, rules: SheetRules, column: float = COLUMN_MM) -> list[Profile]:
    """The part's profiles at the turns the rules allow, those that fit the usable sheet."""
    import shapely
    from shapely.geometry import Polygon

    _, length, width = _room(rules)
    # mitred, so that the widened outline stands WIDEN_MM off every edge, corners included
    outline = Polygon(part.outline.sampled(0.05)).buffer(WIDEN_MM, join_style="mitre")
    out = []
    for angle in rules.angles:
        g = shapely.affinity.rotate(outline, angle, origin=(0.0, 0.0))
        x0, y0, x1, y1 = g.bounds
        if x1 - x0 > length + 1e-9 or y1 - y0 > width + 1e-9:
            continue
        n = max(1, math.ceil((x1 - x0) / column - 1e-9))
        edges = x0 + column * np.arange(n + 1)
        bounds = shapely.bounds(shapely.intersection(g, shapely.box(edges[:-1], y0 - 1.0, edges[1:], y1 + 1.0)))
        lo, up = bounds[:, 1], bounds[:, 3]
        # a column the outline only grazes (its clip is empty): nothing of the part stands there
        lo, up = np.where(np.isnan(lo), np.inf, lo), np.where(np.isnan(up), -np.inf, up)
        out.append(Profile(part.id, float(angle), float(x0), float(x1 - x0), lo, up))
    return out


def fill_sheet(order: Sequence[str], shapes: dict[str, list[Profile]], rules: SheetRules,
               column: float = COLUMN_MM) -> list[tuple[str, float, float, float]]:
    """One sheet filled from ``order``: each part in turn is laid where it leaves the least
    waste below it (then the lowest), at any column and turn; a part that fits nowhere is
    passed over. Returns [(part id, turn deg, dx, dy)]."""
    m, length, width = _room(rules)
    top_limit = m + width
    # widened, two parts may come twice the widening nearer each other than the spacing
    s = rules.spacing_mm - 2.0 * WIDEN_MM + SLACK_MM
    # the last column may be cut short by the sheet's end: a part placed there keeps its
    # length within the sheet's
    n_cols = int(math.ceil(length / column - 1e-9))
    starts = column * np.arange(n_cols)
    reach = int(math.ceil(s / column))  # columns within the spacing along the length
    # the skyline: the highest point in each column; an empty column rests a part on the margin
    sky = np.full(n_cols, m - s)
    placed = []
    # the skyline only rises, so a shape that fits nowhere now fits nowhere later on this
    # sheet: parts of the same shape (one list of profiles) are passed over without a look
    full = set()
    for pid in order:
        if id(shapes[pid]) in full:
            continue
        padded = np.pad(sky, reach, constant_values=-np.inf)
        near = sliding_window_view(padded, 2 * reach + 1).max(axis=1)
        floor = np.maximum(near, m)
        best = None
        for prof in shapes[pid]:
            n = prof.columns
            if n > n_cols:
                continue
            under = sliding_window_view(near, n)  # (places, n)
            dy = np.max(under - prof.lo, axis=1) + s
            fits = (dy + prof.top <= top_limit + 1e-9) & (starts[:len(dy)] + prof.length <= length + 1e-9)
            if not fits.any():
                continue
            # the waste below the part: over the columns it stands in, its foot above the
            # skyline (never negative: it rests the spacing above it, or on the margin)
            gap = dy * prof.stands.sum() + prof.foot - np.correlate(floor, prof.stands, "valid")
            score = np.where(fits, column * (gap + dy), np.inf)
            i = int(np.argmin(score))
            if best is None or score[i] < best[0]:
                best = (score[i], prof, i, float(dy[i]))
        if best is None:
            full.add(id(shapes[pid]))
            continue
        _, prof, i, dy = best
        sky[i:i + prof.columns] = np.maximum(sky[i:i + prof.columns], prof.up + dy)
        placed.append((pid, prof.angle_deg, m + i * column - prof.x0, dy))
    return placed


def _orders(ids: list[str], area: dict[str, float], tries: int, rng) -> list[list[str]]:
    largest = sorted(ids, key=lambda i: (-area[i], i))
    out = [largest]
    for _ in range(tries - 1):
        weight = np.array([area[i] for i in largest]) * np.exp(rng.normal(0.0, SHAKE, len(largest)))
        out.append([largest[k] for k in np.argsort(-weight, kind="stable")])
    return out


def drop_sheets(shapes: dict[str, list[Profile]], area: dict[str, float], rules: SheetRules, seed: int,
                deadline: float = math.inf) -> tuple[list[list[tuple[str, float, float, float]]], bool]:
    """(the sheets one seed fills, sheet by sheet, whether ``deadline`` (time.time()) cut the
    search short)."""
    rng = np.random.default_rng(seed)
    rest, sheets, cut = sorted(shapes, key=lambda i: (-area[i], i)), [], False
    while rest:
        best, best_area = None, -1.0
        for k, order in enumerate(_orders(rest, area, max(1, int(rules.search_iterations)), rng)):
            if k and time.time() > deadline:
                cut = True
                break
            got = fill_sheet(order, shapes, rules)
            covered = sum(area[g[0]] for g in got)
            if covered > best_area:
                best, best_area = got, covered
        if not best:
            raise GeometryError(f"no part of {', '.join(rest[:5])} could be laid on an empty sheet, though each fits one")
        sheets.append(best)
        done = {g[0] for g in best}
        rest = [i for i in rest if i not in done]
    return sheets, cut
