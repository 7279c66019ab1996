"""Nesting the flat parts onto sheets, and checking every layout independently.

The nester is the kernel's own drop nester (:mod:`fabkernel.drawings.drop`, run by
:func:`drop_layout`): parts laid sheet by sheet, each let fall across the sheet onto the parts
already there, at the turns the sheet rules allow. Its search is counted in orders tried, not in
time, so a project gives the same sheets on every machine. ``benchmarks/bench_nesting.py``
measures it against bounding-box packing with rectpack (Apache 2.0, :func:`rectpack_layout`),
the baseline, and against two general polygon nesters, u-nesting and spyrrow.

Every layout is checked by :func:`verify` with shapely on the parts' true outlines (arcs to
0.05 mm), not by the nester: no two parts closer than the spacing, nothing within the margin,
every part placed exactly once.

A sheet lies with its length along x and its width along y, from the origin. Lengths mm.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import GeometryError, InputError
from ..parts.sheet import SheetRules
from .flat import FlatPart

__all__ = ["SheetRules", "Placement", "Layout", "nest", "verify", "drop_layout", "rectpack_layout", "seeds_in_turn",
           "SeedSearch"]


@dataclass(frozen=True)
class Placement:
    part_id: str
    sheet: int  # 0-based
    rotation_deg: float  # about the part's own origin, counter-clockwise
    dx: float
    dy: float

    @property
    def matrix(self) -> np.ndarray:
        a = math.radians(self.rotation_deg)
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, self.dx], [s, c, self.dy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Layout:
    rules: SheetRules
    placements: tuple[Placement, ...]
    nester: str
    seconds: float
    parts: dict = field(repr=False, default_factory=dict)  # id -> FlatPart (own frame)

    @property
    def sheet_count(self) -> int:
        return 1 + max((p.sheet for p in self.placements), default=-1)

    def sheets(self) -> list[list[FlatPart]]:
        """Per sheet, its parts placed on it (placed once: the BOM, the check and the DXF writer
        all read them)."""
        return self._placed

    @functools.cached_property
    def _placed(self) -> list[list[FlatPart]]:
        out: list[list[FlatPart]] = [[] for _ in range(self.sheet_count)]
        for p in self.placements:
            out[p.sheet].append(self.parts[p.part_id].placed(p.matrix))
        return out

    @property
    def parts_area_mm2(self) -> float:
        return sum(self.parts[p.part_id].outline.area for p in self.placements)

    @property
    def utilisation(self) -> float:
        """Parts' outline area over the sheets' whole area."""
        n = self.sheet_count
        return self.parts_area_mm2 / (n * self.rules.width_mm * self.rules.length_mm) if n else 0.0


def _too_large(parts: Sequence[FlatPart], rules: SheetRules) -> None:
    """FabError (GeometryError) for the first part that fits the sheet in no allowed turn
    (InputError first if the rules themselves are unusable)."""
    rules.check()
    length, width = rules.usable
    for p in parts:
        pts = p.outline.sampled(0.2)
        fits = False
        for a in rules.angles:
            r = math.radians(a)
            q = pts @ np.array([[math.cos(r), math.sin(r)], [-math.sin(r), math.cos(r)]])
            ext = q.max(axis=0) - q.min(axis=0)
            if ext[0] <= length + 1e-6 and ext[1] <= width + 1e-6:
                fits = True
                break
        if not fits:
            w, h = p.size()
            raise GeometryError(f"part {p.id} ({w:.0f} x {h:.0f} mm) fits no {rules.length_mm:g} x {rules.width_mm:g} mm "
                                f"sheet inside its {rules.margin_mm:g} mm margin at any turn of {rules.rotation_step_deg:g} deg")


def rectpack_layout(parts: Sequence[FlatPart], rules: SheetRules) -> Layout:
    """Parts packed by their boxes (in their own frames, turned by 0 or 90 deg) with rectpack's
    MaxRects: the baseline."""
    import rectpack

    _too_large(parts, rules)
    t0 = time.perf_counter()
    length, width = rules.usable
    s = rules.spacing_mm
    packer = rectpack.newPacker(mode=rectpack.PackingMode.Offline, pack_algo=rectpack.MaxRectsBssf,
                                sort_algo=rectpack.SORT_AREA, rotation=True)
    boxes = {}
    for p in parts:
        pts = p.outline.sampled(0.05)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        boxes[p.id] = (lo, hi)
        packer.add_rect(float(hi[0] - lo[0] + s), float(hi[1] - lo[1] + s), p.id)
    packer.add_bin(length + s, width + s, count=float("inf"))
    packer.pack()
    placements = []
    for b, x, y, w, h, pid in packer.rect_list():
        lo, hi = boxes[pid]
        bw, bh = float(hi[0] - lo[0] + s), float(hi[1] - lo[1] + s)
        turned = abs(float(w) - bw) > 1e-3 and abs(float(w) - bh) <= 1e-3
        if turned:  # turned a quarter: the box's (lo.x, hi.y) corner comes to (x, y)
            placements.append(Placement(pid, b, 90.0, float(x) + float(hi[1]) + rules.margin_mm, float(y) - float(lo[0]) + rules.margin_mm))
        else:
            placements.append(Placement(pid, b, 0.0, float(x) - float(lo[0]) + rules.margin_mm, float(y) - float(lo[1]) + rules.margin_mm))
    return Layout(rules, tuple(placements), "rectpack (boxes)", time.perf_counter() - t0, {p.id: p for p in parts})


class SeedSearch:
    """A nester's search over ``parts`` as :func:`seeds_in_turn` reads it: ``search(seed)``
    (from the subclass), the parts' areas, the sheets their area needs at the least, the
    deadline and each sheet's share of its area. It holds only data, so it travels to the
    workers as a map's context."""

    def __init__(self, parts: Sequence[FlatPart], rules: SheetRules, deadline: float):
        self.rules = rules
        self.area = {p.id: p.outline.area for p in parts}
        length, width = rules.usable
        self.sheet_area = length * width
        self.fewest = math.ceil(sum(self.area.values()) / self.sheet_area - 1e-9)
        self.deadline = deadline  # time.time(), the same clock in every process

    def part_id(self, placed) -> str:
        """The id of the part of one of the search's placements."""
        return placed[0]

    def used(self, sheet) -> float:
        return sum(self.area[self.part_id(g)] for g in sheet) / self.sheet_area


class _Drop(SeedSearch):
    """The drop nester's search of one seed (fabkernel.drawings.drop)."""

    def __init__(self, parts: Sequence[FlatPart], rules: SheetRules, deadline: float):
        from .drop import profiles

        super().__init__(parts, rules, deadline)
        # parts of one outline (the ribs of a bowl are alike) share one list of profiles
        made: dict[bytes, list] = {}
        self.shapes = {}
        for p in parts:
            key = p.outline.points.tobytes() + p.outline.bulges.tobytes()
            if key not in made:
                made[key] = profiles(p, rules)
            self.shapes[p.id] = made[key]

    def search(self, seed: int):
        from .drop import drop_sheets

        return drop_sheets(self.shapes, self.area, self.rules, seed, self.deadline)


def _search_seed(seed: int, search: SeedSearch):
    return search.search(seed)


def seeds_in_turn(search: SeedSearch, seeds: list[int], workers=None, progress=None) -> tuple[list, bool]:
    """(the sheets of the best of ``seeds``, whether a time limit cut a search short), fullest
    sheet first. The best has the fewest sheets, then the emptiest last sheet (the larger
    offcut), then the earliest seed; the seeds are read in turn, stopping at the first that
    reaches ``fewest`` or at the deadline. With ``workers``, the seeds after the first are
    searched on them while the first is searched here: the layout is the same as without them."""
    found = None
    if workers is not None and workers.n > 1 and len(seeds) > 1:
        pending = workers.map_async(_search_seed, seeds[1:], context=search)
        found = [search.search(seeds[0])] + pending.result()
    used, best, capped = search.used, None, False
    for k, seed in enumerate(seeds):
        if best is not None and (len(best) <= search.fewest or time.time() >= search.deadline):
            break
        sheets, cut = found[k] if found is not None else search.search(seed)
        capped = capped or cut
        if progress:
            progress(f"seed {seed}: {len(sheets)} sheets")
        if best is None or (len(sheets), used(min(sheets, key=used))) < (len(best), used(min(best, key=used))):
            best = sheets
    best.sort(key=lambda s: -used(s))
    return best, capped


def drop_layout(parts: Sequence[FlatPart], rules: SheetRules, progress=None, workers=None) -> Layout:
    """Parts nested by the drop nester (:mod:`fabkernel.drawings.drop`): sheet by sheet, each
    taking the parts of the best of ``search_iterations`` orders, from ``RESTARTS`` seeds; the
    layout with the fewest sheets is kept, then the one with the emptiest last sheet, then the
    first seed's. ``time_limit_s`` caps the whole, and a layout it cut short says so.

    With ``workers`` the seeds after the first are searched on them while the first is searched
    here; the seeds are read in turn as one process would (stopping at the first that reaches
    the fewest sheets the parts' area allows), so the layout is the same with or without them."""
    from .drop import RESTARTS

    _too_large(parts, rules)
    t0 = time.perf_counter()
    search = _Drop(parts, rules, time.time() + rules.time_limit_s)
    best, capped = seeds_in_turn(search, list(range(rules.seed, rules.seed + RESTARTS)), workers, progress)
    placements = tuple(Placement(pid, k, angle, dx, dy) for k, s in enumerate(best) for pid, angle, dx, dy in s)
    name = "drop, sheet by sheet" + (" (cut short by time_limit_s)" if capped else "")
    return Layout(rules, placements, name, time.perf_counter() - t0, {p.id: p for p in parts})


def nest(parts: Sequence[FlatPart], rules: SheetRules, progress=None, workers=None) -> Layout:
    """All ``parts`` on sheets with the drop nester (its seeds searched on ``workers`` when given),
    checked by :func:`verify` (a layout that fails the check raises GeometryError rather than
    reaching the cutter)."""
    rules.check()
    if not parts:
        return Layout(rules, (), "none", 0.0, {})
    ids = [p.id for p in parts]
    if len(set(ids)) != len(ids):
        raise InputError("flat parts need unique ids: " + ", ".join(sorted({i for i in ids if ids.count(i) > 1})))
    if progress:
        progress(f"nesting {len(parts)} parts on {rules.length_mm:g} x {rules.width_mm:g} mm sheets")
    layout = drop_layout(parts, rules, progress, workers)
    problems = verify(layout)
    if problems:
        raise GeometryError(f"the nested layout fails its check: {problems[0]} (and {len(problems) - 1} more)")
    return layout


def verify(layout: Layout) -> list[str]:
    """Problems of a layout, measured with shapely on the parts' true outlines: a part placed
    twice or never, a part within the margin or off its sheet, two parts closer than the
    spacing. Empty when the layout can be cut."""
    from shapely.geometry import Polygon, box
    from shapely.strtree import STRtree

    r = layout.rules
    problems = []
    seen: dict[str, int] = {}
    for p in layout.placements:
        seen[p.part_id] = seen.get(p.part_id, 0) + 1
    problems += [f"part {k} is placed {n} times" for k, n in seen.items() if n != 1]
    problems += [f"part {k} is not placed" for k in layout.parts if k not in seen]
    inside = box(r.margin_mm, r.margin_mm, r.length_mm - r.margin_mm, r.width_mm - r.margin_mm).buffer(1e-6)
    for k, sheet in enumerate(layout.sheets()):
        polys = [Polygon(p.outline.sampled(0.05)) for p in sheet]
        for p, g in zip(sheet, polys):
            if not inside.contains(g):
                problems.append(f"sheet {k + 1}: part {p.id} reaches into the margin or off the sheet")
        tree = STRtree(polys)
        for a, g in enumerate(polys):
            for b in tree.query(g.buffer(r.spacing_mm)):
                if b > a:
                    d = g.distance(polys[b])
                    if d < r.spacing_mm - 1e-6:
                        problems.append(f"sheet {k + 1}: parts {sheet[a].id} and {sheet[b].id} are {d:.2f} mm apart "
                                        f"(spacing {r.spacing_mm:g} mm)")
    return problems
