"""The two general polygon nesters the kernel's drop nester is measured against
(benchmarks/bench_nesting.py): u-nesting's adaptive large-neighbourhood search (``alns``), one
sheet at a time and then over the emptiest sheets again, and spyrrow's strip packer made into
sheets sheet by sheet. Both see each part through a polygon of few corners that holds its true
outline; their layouts are checked by fabkernel.drawings.nest.verify like the kernel's own.

Install them with ``pip install -e '.[bench]'``.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from fabkernel.drawings.flat import FlatPart
from fabkernel.drawings.nest import Layout, Placement, SeedSearch, _too_large, seeds_in_turn
from fabkernel.errors import GeometryError
from fabkernel.parts.sheet import SheetRules

__all__ = ["spyrrow_layout", "unesting_layout"]


#: the nester sees each part through a polygon of few corners that holds the true outline:
#: the outline widened by this (mm) and simplified by nine tenths of it. A holding polygon needs
#: no slack on the spacing, and the nester's time grows with the corners: on the second
#: recording's 38 panels, 783 corners against 2438 for a 0.2 mm sampling of the arcs, and the
#: first sheet's search 7.2 s against 38.5 s
_HULL_MM = 1.0


def _simplified(contour, widen: float) -> list[list[float]] | None:
    """A contour widened by ``widen`` mm (narrowed where negative) and simplified by nine tenths
    of it, as the corners of one polygon; None where nothing is left of it."""
    from shapely.geometry import Polygon

    g = Polygon(contour.sampled(0.05)).buffer(widen, quad_segs=4).simplify(0.9 * abs(widen))
    if g.geom_type != "Polygon" or g.is_empty or g.area <= 0:
        return None
    return [list(map(float, c)) for c in np.asarray(g.exterior.coords)[:-1]]


def _nest_polygon(p: FlatPart) -> list[tuple[float, float]]:
    """The outline the nester sees: a polygon of few corners that holds the true outline (see
    :data:`_HULL_MM`)."""
    return [tuple(c) for c in _simplified(p.outline, _HULL_MM)]


def _nest_holes(p: FlatPart) -> list[list[list[float]]]:
    """The inner cuts the nester may put parts into, each a polygon of few corners held by the
    true cut (narrowed as the outline is widened); cuts too small for that are left out."""
    return [h for h in (_simplified(c, -_HULL_MM) for c in p.cuts) if h is not None]


#: what the nester is asked to keep beyond the spacing and margin: the polygons it sees hold
#: the true outlines, so only a guard against its own rounding
_SLACK_MM = 0.01


def _strip(shapes, ids, rules: SheetRules, seconds: float, name: str):
    """spyrrow's strip of the usable width holding the parts ``ids``: (length, placements in the
    strip's frame as (id, rotation, dx, dy))."""
    import spyrrow

    items = [spyrrow.Item(pid, shapes[pid], demand=1, allowed_orientations=rules.angles) for pid in ids]
    inst = spyrrow.StripPackingInstance(name, strip_height=rules.usable[1], items=items)
    cfg = spyrrow.StripPackingConfig(total_computation_time=max(1, int(round(seconds))), num_workers=2,
                                     seed=rules.seed, min_items_separation=rules.spacing_mm + _SLACK_MM)
    sol = inst.solve(cfg)
    placed = [(it.id, float(it.rotation), float(it.translation[0]), float(it.translation[1])) for it in sol.placed_items]
    return float(sol.width), placed


def _extent(shape, rot: float, dx: float) -> float:
    a = math.radians(rot)
    pts = np.asarray(shape)
    return float((pts[:, 0] * math.cos(a) - pts[:, 1] * math.sin(a)).max() + dx)


def spyrrow_layout(parts: Sequence[FlatPart], rules: SheetRules, seconds: float = 20.0, progress=None) -> Layout:
    """Parts nested with spyrrow's strip packer, sheet by sheet.

    For each sheet, the remaining parts are packed as one strip and the parts that lie wholly
    within the sheet's usable length are kept; then the gap the cut leaves is filled: the
    remaining parts, largest first, each joins the sheet if a strip of the sheet's parts and it
    still fits the sheet's length (``seconds`` for the first strip, a fifth of it for each
    try)."""
    import spyrrow

    _too_large(parts, rules)
    t0 = time.perf_counter()
    length, width = rules.usable
    by_id = {p.id: p for p in parts}
    shapes = {p.id: _nest_polygon(p) for p in parts}
    area = {p.id: p.outline.area for p in parts}
    remaining = [p.id for p in sorted(parts, key=lambda q: -q.outline.area)]
    placements: list[Placement] = []
    sheet = 0
    while remaining:
        if progress:
            progress(f"sheet {sheet + 1}: nesting {len(remaining)} parts")
        total, placed = _strip(shapes, remaining, rules, seconds, f"sheet-{sheet + 1}")
        kept = [p for p in placed if _extent(shapes[p[0]], p[1], p[2]) <= length + 1e-6] if total > length else placed
        if not kept:
            raise GeometryError(f"sheet {sheet + 1}: the nester placed none of {', '.join(remaining[:5])} within the sheet")
        if total > length:  # fill what the cut left free
            ids = {p[0] for p in kept}
            free = length * width - sum(area[i] for i in ids)
            for cand in [c for c in remaining if c not in ids]:
                if area[cand] > free:
                    continue
                try_len, try_placed = _strip(shapes, sorted(ids | {cand}), rules, seconds / 5.0, f"sheet-{sheet + 1}+")
                if try_len <= length + 1e-6:
                    ids.add(cand)
                    kept, free = try_placed, free - area[cand]
        placements.extend(Placement(pid, sheet, rot, dx + rules.margin_mm, dy + rules.margin_mm) for pid, rot, dx, dy in kept)
        done = {p[0] for p in kept}
        remaining = [pid for pid in remaining if pid not in done]
        sheet += 1
    version = getattr(spyrrow, "__version__", "")
    return Layout(rules, tuple(placements), f"spyrrow {version}".strip(), time.perf_counter() - t0, by_id)




def _unesting_geometry(p: FlatPart, rules: SheetRules) -> dict:
    return {"id": p.id, "polygon": [list(c) for c in _nest_polygon(p)], "quantity": 1, "rotations": rules.angles,
            "holes": _nest_holes(p)}


#: the most sheets nested again at once (into one fewer); each more costs a search of every
#: sheet it holds
_RENEST_MOST = 4
#: the whole search is made from this many seeds and the best layout kept: the search is
#: chaotic, and on the example one seed in three stays a sheet above the other two
_RESTARTS = 3


class _Search(SeedSearch):
    """The search of one seed over the parts (see :func:`unesting_layout`); the progress
    callback stays at home when it travels."""

    def __init__(self, parts: Sequence[FlatPart], rules: SheetRules, deadline: float, progress=None):
        super().__init__(parts, rules, deadline)
        self.geoms = {p.id: _unesting_geometry(p, rules) for p in parts}
        self.progress = progress

    def part_id(self, placed) -> str:
        return str(placed["geometry_id"])

    def __getstate__(self):
        return {**self.__dict__, "progress": None}

    def one_sheet(self, ids: list[str], iterations: int, seed: int) -> tuple[list[dict], bool]:
        """(placements on one sheet, whether the time limit cut the search short)."""
        import u_nesting

        rules = self.rules
        left_ms = int((self.deadline - time.time()) * 1000)
        cfg = {"strategy": "alns", "spacing": rules.spacing_mm + _SLACK_MM, "margin": rules.margin_mm + _SLACK_MM,
               "time_limit_ms": max(left_ms, 1000), "max_iterations": int(iterations), "seed": int(seed),
               "multi_sheet": False}
        r = u_nesting.solve_2d([self.geoms[i] for i in ids], {"width": rules.length_mm, "height": rules.width_mm}, cfg)
        if not r["success"]:
            raise GeometryError(f"the nester refused the parts: {r.get('code')} {r.get('error')}")
        return list(r["placements"]), r.get("stop_reason") == "time_limit"

    def fill(self, ids: list[str], iterations: int, seed: int, most: int | None = None):
        """(sheets holding all ``ids``, each as full as the search makes it, or None past
        ``most``; whether the time limit cut a search short)."""
        rest, out, capped = sorted(ids, key=lambda i: (-self.area[i], i)), [], False
        while rest:
            if most is not None and len(out) >= most:
                return None, capped
            placed, cut = self.one_sheet(rest, iterations, seed)
            capped = capped or cut
            if not placed:
                raise GeometryError(f"the nester placed none of {', '.join(rest[:5])} on an empty sheet, though each "
                                    "fits one alone: raise [sheets] search_iterations or time_limit_s")
            out.append(placed)
            done = {str(pl["geometry_id"]) for pl in placed}
            rest = [i for i in rest if i not in done]
            if self.progress and most is None:
                self.progress(f"seed {seed}, sheet {len(out)}: {len(placed)} parts, {len(rest)} left")
        return out, capped

    def search(self, seed: int) -> tuple[list[list[dict]], bool]:
        """(the sheets this seed finds, whether the time limit cut it short)."""
        used, iterations = self.used, self.rules.search_iterations
        sheets, capped = self.fill(list(self.geoms), iterations, seed)
        m = 2
        while len(sheets) > self.fewest and m <= min(len(sheets), _RENEST_MOST) and time.time() < self.deadline:
            emptiest = sorted(range(len(sheets)), key=lambda k: (used(sheets[k]), k))[:m]
            if sum(used(sheets[k]) for k in emptiest) > (m - 1) * max(used(s) for s in sheets):
                m += 1
                continue
            if self.progress:
                self.progress(f"seed {seed}: nesting the {m} emptiest sheets again into {m - 1}")
            again, cut = self.fill([str(pl["geometry_id"]) for k in emptiest for pl in sheets[k]], 2 * iterations,
                                   seed, most=m - 1)
            capped = capped or cut
            if again:
                sheets = [s for k, s in enumerate(sheets) if k not in emptiest] + again
                m = 2
            else:
                m += 1
        return sheets, capped


def unesting_layout(parts: Sequence[FlatPart], rules: SheetRules, progress=None, workers=None) -> Layout:
    """Parts nested with u-nesting's alns, one sheet at a time, then the emptiest sheets packed
    again into one sheet fewer where they can be.

    Each sheet takes the most of the remaining parts' area the search finds in
    ``search_iterations`` (the parts offered largest first). Then, while there are more sheets
    than the parts' area needs, the m emptiest sheets (m = 2, 3, 4) are nested again, at twice
    the iterations, into m - 1 sheets; this is only asked where their parts are no denser than
    the densest sheet so far. All of it is done from :data:`_RESTARTS` seeds and the layout with
    the fewest sheets kept. A search counted in iterations gives the same sheets on any machine;
    ``time_limit_s`` caps the whole, and a layout it cut short says so in its ``nester``.

    With ``workers`` (fabkernel.parallel.Workers) the seeds after the first are searched on
    them while the first is searched here; the layout chosen is the one the seeds give in turn,
    as without workers (which stop at the first seed that reaches the fewest sheets)."""
    import u_nesting

    _too_large(parts, rules)
    t0 = time.perf_counter()
    search = _Search(parts, rules, time.time() + rules.time_limit_s, progress)
    sheets, capped = seeds_in_turn(search, list(range(rules.seed, rules.seed + _RESTARTS)), workers)
    placements = tuple(Placement(str(pl["geometry_id"]), k, math.degrees(pl["rotation"][0]) if pl["rotation"] else 0.0,
                                 float(pl["position"][0]), float(pl["position"][1]))  # radians out, degrees in
                       for k, s in enumerate(sheets) for pl in s)
    name = f"u-nesting {u_nesting.version()} alns, sheet by sheet" + (" (cut short by time_limit_s)" if capped else "")
    return Layout(rules, placements, name, time.perf_counter() - t0, {p.id: p for p in parts})
