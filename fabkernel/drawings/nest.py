"""Nesting the flat parts onto sheets, and checking every layout independently.

The nester is u-nesting (MIT, pinned: it is marked alpha), with its adaptive large-neighbourhood
search (``alns``) over several sheets: it takes the sheets, their margin, the spacing, the
parts' holes and the allowed turns itself. ``benchmarks/bench_nesting.py`` measures it against
the second candidate, spyrrow (MIT, bundling the MPL-2.0 jagua-rs), a strip packer made into
sheets here sheet by sheet (:func:`spyrrow_layout`), and against bounding-box packing with
rectpack (Apache 2.0), the baseline. u-nesting needed no more sheets than spyrrow on the
example's panels and took a fraction of its time.

Every layout is checked by :func:`verify` with shapely on the parts' true outlines (arcs to
0.05 mm), not by the nester: no two parts closer than the spacing, nothing within the margin,
every part placed exactly once.

A sheet lies with its length along x and its width along y, from the origin. Lengths mm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import GeometryError, InputError
from .flat import FlatPart

__all__ = ["SheetRules", "Placement", "Layout", "nest", "verify", "rectpack_layout", "spyrrow_layout", "unesting_layout"]


@dataclass(frozen=True)
class SheetRules:
    width_mm: float = 1500.0
    length_mm: float = 3000.0
    margin_mm: float = 10.0
    spacing_mm: float = 5.0
    rotation_step_deg: float = 90.0
    time_limit_s: float = 20.0
    seed: int = 1

    def __post_init__(self):
        for name in ("width_mm", "length_mm", "spacing_mm", "rotation_step_deg", "time_limit_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"sheets: {name} = {v!r} must be a positive number")
        if not (math.isfinite(self.margin_mm) and self.margin_mm >= 0):
            raise InputError(f"sheets: margin_mm = {self.margin_mm!r} must be zero or more")
        if 2 * self.margin_mm >= min(self.width_mm, self.length_mm):
            raise InputError(f"sheets: a margin of {self.margin_mm:g} mm leaves nothing of a "
                             f"{self.length_mm:g} x {self.width_mm:g} mm sheet")

    @property
    def usable(self) -> tuple[float, float]:
        """(length, width) inside the margin."""
        return self.length_mm - 2 * self.margin_mm, self.width_mm - 2 * self.margin_mm

    @property
    def angles(self) -> list[float]:
        n = int(round(360.0 / self.rotation_step_deg))
        return [k * 360.0 / n for k in range(n)]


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
        """Per sheet, its parts placed on it."""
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
    """FabError (GeometryError) for the first part that fits the sheet in no allowed turn."""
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


def _nest_polygon(p: FlatPart) -> list[tuple[float, float]]:
    """The outline the nester sees: the true one within 0.2 mm (the spacing asked of the nester
    is widened by that much)."""
    from shapely.geometry import Polygon

    poly = Polygon(p.outline.sampled(0.2)).buffer(0)
    return [tuple(map(float, c)) for c in np.asarray(poly.exterior.coords)[:-1]]


#: what the nester is asked to keep beyond the spacing: the polygons it sees lie up to 0.2 mm
#: inside the arcs
_SLACK_MM = 0.5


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


def spyrrow_layout(parts: Sequence[FlatPart], rules: SheetRules, progress=None) -> Layout:
    """Parts nested with spyrrow's strip packer, sheet by sheet.

    For each sheet, the remaining parts are packed as one strip and the parts that lie wholly
    within the sheet's usable length are kept; then the gap the cut leaves is filled: the
    remaining parts, largest first, each joins the sheet if a strip of the sheet's parts and it
    still fits the sheet's length (``time_limit_s`` for the first strip, a fifth of it for each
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
        total, placed = _strip(shapes, remaining, rules, rules.time_limit_s, f"sheet-{sheet + 1}")
        kept = [p for p in placed if _extent(shapes[p[0]], p[1], p[2]) <= length + 1e-6] if total > length else placed
        if not kept:
            raise GeometryError(f"sheet {sheet + 1}: the nester placed none of {', '.join(remaining[:5])} within the sheet")
        if total > length:  # fill what the cut left free
            ids = {p[0] for p in kept}
            free = length * width - sum(area[i] for i in ids)
            for cand in [c for c in remaining if c not in ids]:
                if area[cand] > free:
                    continue
                try_len, try_placed = _strip(shapes, sorted(ids | {cand}), rules, rules.time_limit_s / 5.0, f"sheet-{sheet + 1}+")
                if try_len <= length + 1e-6:
                    ids.add(cand)
                    kept, free = try_placed, free - area[cand]
        placements.extend(Placement(pid, sheet, rot, dx + rules.margin_mm, dy + rules.margin_mm) for pid, rot, dx, dy in kept)
        done = {p[0] for p in kept}
        remaining = [pid for pid in remaining if pid not in done]
        sheet += 1
    version = getattr(spyrrow, "__version__", "")
    return Layout(rules, tuple(placements), f"spyrrow {version}".strip(), time.perf_counter() - t0, by_id)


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


def unesting_layout(parts: Sequence[FlatPart], rules: SheetRules, strategy: str = "alns") -> Layout:
    """Parts nested with u-nesting over as many sheets as they need."""
    import u_nesting

    _too_large(parts, rules)
    t0 = time.perf_counter()
    geoms = [{"id": p.id, "polygon": [list(c) for c in _nest_polygon(p)], "quantity": 1, "rotations": rules.angles,
              "holes": [[list(map(float, c)) for c in h.sampled(0.2)] for h in p.cuts]} for p in parts]
    cfg = {"strategy": strategy, "spacing": rules.spacing_mm + _SLACK_MM, "margin": rules.margin_mm + _SLACK_MM,
           "time_limit_ms": int(rules.time_limit_s * 1000), "multi_sheet": True}
    if strategy not in ("blf", "nfp"):
        cfg["seed"] = int(rules.seed)
    r = u_nesting.solve_2d(geoms, {"width": rules.length_mm, "height": rules.width_mm}, cfg)
    if not r["success"]:
        raise GeometryError(f"the nester refused the parts: {r.get('code')} {r.get('error')}")
    if not r["all_placed"]:
        left = ", ".join(str(u) for u in (r.get("unplaced") or [])[:5])
        raise GeometryError(f"the nester left {r['unplaced_count']} parts unplaced ({left}): each fits a sheet alone, "
                            "so raise [sheets] time_limit_s")
    sheets = sorted({int(pl["boundary_index"]) for pl in r["placements"]})
    index = {b: k for k, b in enumerate(sheets)}
    placements = tuple(Placement(str(pl["geometry_id"]), index[int(pl["boundary_index"])],
                                 math.degrees(pl["rotation"][0]) if pl["rotation"] else 0.0,  # radians out, degrees in
                                 float(pl["position"][0]), float(pl["position"][1])) for pl in r["placements"])
    return Layout(rules, placements, f"u-nesting {strategy}", time.perf_counter() - t0, {p.id: p for p in parts})


def nest(parts: Sequence[FlatPart], rules: SheetRules, progress=None) -> Layout:
    """All ``parts`` on sheets with u-nesting, checked by :func:`verify` (a layout that fails
    the check raises GeometryError rather than reaching the cutter)."""
    if not parts:
        return Layout(rules, (), "none", 0.0, {})
    ids = [p.id for p in parts]
    if len(set(ids)) != len(ids):
        raise InputError("flat parts need unique ids: " + ", ".join(sorted({i for i in ids if ids.count(i) > 1})))
    if progress:
        progress(f"nesting {len(parts)} parts on {rules.length_mm:g} x {rules.width_mm:g} mm sheets")
    layout = unesting_layout(parts, rules)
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
