"""The panel stage a design shares: the climbing surfaces between symmetric pairs of bent tubes
(thesis 4.2.3-4.2.4) as sheet solids bolted to their tubes, with their flat patterns, and the
sheets they are nested on for the laser cutter.

Each pair's strip is developed once (cached by the two centrelines); the solids are made on the
workers, and a panel whose strip, outline, holes and sheet are those of one made before keeps
its solid.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .. import tables
from ..curves import dist_to_polyline, rail_stations
from ..findings import Finding
from ..forms.developable import developable_strip
from ..model import Joint, Part
from ..parts.sheet import SheetRules
from ..parts.panel import PanelRules, panel_findings, panel_solid, panels_between, sheet_material, tube_clearance
from .stages import BuildCache

__all__ = ["PanelsSpec", "PanelPlan", "plan_panels", "panel_parts", "solid_job", "solid_key", "make_solids", "validate", "PAIRS"]

#: the symmetric limbs the thesis joins with surfaces: heels, knees, pelvis, shoulders and two
#: points on the forehead (thesis 4.2.2)
PAIRS = (("LHEE", "RHEE"), ("LKNE", "RKNE"), ("LFWT", "RFWT"), ("LSHO", "RSHO"), ("LFHD", "RFHD"))


@dataclass(frozen=True)
class PanelsSpec(PanelRules):
    """``[panels]``: the figures of :class:`fabkernel.parts.panel.PanelRules` (gaps under 8 mm:
    EN 1176-1 finger entrapment) and the sheet."""

    #: the sheet, a row of tables/sheet_materials.csv
    material: str = "hdpe_recycled_12"


def validate(panels: PanelsSpec, sheets: SheetRules) -> list[str]:
    out = []
    if panels.material not in tables.sheet_materials():
        out.append(f"[panels] material = {panels.material!r} must be one of {', '.join(sorted(tables.sheet_materials()))} "
                   "(tables/sheet_materials.csv)")
    if panels.edge_distance_mm < 2.0 * panels.hole_diameter_mm:
        out.append(f"[panels] edge_distance_mm = {panels.edge_distance_mm:g} must be at least twice hole_diameter_mm "
                   f"({2 * panels.hole_diameter_mm:g} mm): a fixing tears out of a plastic sheet nearer its edge")
    return out + [f"[sheets] {p}" for p in sheets.problems()]


@dataclass
class PanelPlan:
    """The panels laid out (flat patterns, holes, findings), before their solids are made."""

    panels: list
    findings: list[Finding]
    thickness_mm: float
    material: object
    #: per panel, the digest of everything its solid is made from (:func:`solid_key`)
    keys: list = dataclasses.field(default_factory=list)

    def jobs(self) -> list:
        return [(p, self.thickness_mm) for p in self.panels]


def solid_key(panel, thickness: float, strip_key: str) -> str:
    """The digest of what a panel's solid is made from: its strip (by its two centrelines), the
    triangles it lies on, its outline, cut-outs and holes, its tubes' radii and the sheet's
    thickness. Two panels with the same key have the same solid."""
    h = hashlib.sha256()
    h.update(repr((strip_key, panel.id, tuple(panel.rulings), float(panel.hole_diameter_mm), tuple(panel.tube_radii),
                   float(thickness), len(panel.cuts))).encode())
    for a in (panel.outline, panel.holes, *panel.cuts):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return "panel-solid-" + h.hexdigest()


def make_solids(plan: PanelPlan, workers, cache: BuildCache):
    """The panels' solids on the workers (a Pending of one solid, or the reason OCC could not
    make it, per panel): those made before from the same inputs (:func:`solid_key`) are taken
    from the cache, not made again."""
    jobs = plan.jobs()
    todo = [i for i, k in enumerate(plan.keys) if cache.find(k) is None]

    def collect(made):
        for i, solid in zip(todo, made):
            cache.keep(plan.keys[i], solid)
        return [cache.find(k) for k in plan.keys]

    return workers.map_async(solid_job, [jobs[i] for i in todo]).then(collect)


def _strip_key(a, b) -> str:
    return f"strip-{a.digest}-{b.digest}"


#: the rails' bends are followed in steps of this: each chord then lies within 0.035 mm of its
#: arc on the tightest die (CLR 228 mm), so the cut edges can be drawn as arcs within 0.05 mm
RAIL_TURN_DEG = 2.0


def _strip(a, b):
    sa, pa, ta = rail_stations(a, max_turn_deg=RAIL_TURN_DEG)
    sb, pb, tb = rail_stations(b, max_turn_deg=RAIL_TURN_DEG)
    return developable_strip(sa, pa, ta, sb, pb, tb)


def _axis(cl, cache: BuildCache):
    """A tube's axis as points at most 20 mm apart (arcs within 0.03 mm)."""
    return cache.get("axis-" + cl.digest, lambda: cl.sample(20.0))[0]


#: a sheet keeps at least this much off its own tubes' outside, or it is not made
MIN_TUBE_CLEARANCE_MM = 1.0


def solid_job(job):
    """Worker job: (panel, thickness) -> the panel's solid, or the reason OCC could not make it."""
    from ..errors import GeometryError

    panel, thickness = job
    clear, at = tube_clearance(panel, thickness)
    if clear < MIN_TUBE_CLEARANCE_MM:
        return (f"panel {panel.id}: the sheet folds back into its own tube here ({clear:.1f} mm clear of it at "
                f"({at[0]:.0f}, {at[1]:.0f}, {at[2]:.0f}) mm): no sheet can be bent onto this stretch")
    try:
        return panel_solid(panel, thickness)
    except GeometryError as exc:
        return str(exc)


def _outline_points(p, step: float = 10.0) -> np.ndarray:
    """Points along a panel's outline about ``step`` apart (development frame)."""
    import shapely

    return np.asarray(shapely.segmentize(shapely.LinearRing(p.outline), step).coords)[:-1]


def _sheet_points(p, step: float = 8.0) -> np.ndarray:
    """Points over a panel's sheet about ``step`` apart, on the panel (3D): an obstacle for the
    panels of the pairs laid out after it."""
    import shapely
    from shapely.geometry import Polygon

    poly = Polygon(p.outline, p.cuts)
    x0, y0, x1, y1 = poly.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step))
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    grid = grid[shapely.contains_xy(poly, grid[:, 0], grid[:, 1])]
    pts = np.vstack([grid, _outline_points(p, step)])
    k, _ = p.strip.locate(pts, p.triangles)
    return p.to_3d(pts[k >= 0])


def _bar_axis(p0, p1) -> np.ndarray:
    n = max(2, int(np.ceil(np.linalg.norm(np.subtract(p1, p0)) / 20.0)) + 1)
    return np.linspace(np.asarray(p0, float), np.asarray(p1, float), n)


def footing_obstacles(footings) -> list:
    """The footings' parts as obstacles (id, axis points, radius): a ring is the sphere it is cut
    from, a post or sleeve its upright cylinder, as the footing made them (their
    ``fabrication``), not as OCC boxes their solids: a sphere's box follows its seam, and the
    panels beside it would move with the seam."""
    out = []
    for f in footings:
        if f.shape is None or f.family not in ("footing_ring", "footing_post", "footing_sleeve"):
            continue
        if f.family == "footing_ring":
            out.append((f.id, np.asarray(f.fabrication["centre"], float)[None, :], float(f.fabrication["radius"])))
        else:
            p0, p1 = f.fabrication["axis"]
            out.append((f.id, _bar_axis(p0, p1), float(f.fabrication["radius"])))
    return out


def plan_panels(centrelines, *, grid_m: int, spec: PanelsSpec, sheets: SheetRules, cache: BuildCache,
                bars=(), footings=()) -> PanelPlan:
    """The panels between every pair of :data:`PAIRS` whose two tubes were made, and the
    findings of their making, clear of the other tubes, of the planned ``bars`` (id, axis
    end, axis end, radius) and of the ``footings`` (Parts); the solids are made from
    :meth:`PanelPlan.jobs` by
    :func:`solid_job` (on the workers) and put together by :func:`panel_parts`."""
    material = sheet_material(spec.material)
    rules = PanelRules(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(PanelRules)})
    usable = sheets.usable[::-1]  # (width, length) inside the margin
    joints_at = np.arange(2, grid_m, 2) / grid_m  # every second line of the grids
    made, notes, keys = [], [], []
    laid: list = []  # the sheets of the pairs before: a later pair's sheet is cut clear of them
    for a, b in PAIRS:
        if a not in centrelines or b not in centrelines:
            continue
        ca, cb = centrelines[a], centrelines[b]
        strip = cache.get(_strip_key(ca, cb), lambda: _strip(ca, cb))[0]
        others = ([(f"tube-{n}", _axis(centrelines[n], cache), centrelines[n].od / 2.0) for n in centrelines if n not in (a, b)]
                  + [(bid, _bar_axis(p0, p1), r) for bid, p0, p1, r in bars] + footing_obstacles(footings) + laid)
        panels, found = panels_between((a, b), strip, (ca.od / 2.0, cb.od / 2.0), joints_at=joints_at, rules=rules,
                                       sheet_size=usable, min_cold_bend_mm=material.min_cold_bend_mm, others=others,
                                       thickness_mm=material.thickness_mm)
        made.extend(panels)
        keys.extend(solid_key(p, material.thickness_mm, _strip_key(ca, cb)) for p in panels)
        notes.extend(found)
        laid.extend((p.id, _sheet_points(p), material.thickness_mm / 2.0) for p in panels)  # two sheets: both halves
        for p in panels:
            notes.extend(panel_findings(p, material))
    return PanelPlan(made, notes, material.thickness_mm, material, keys)


def panel_parts(plan: PanelPlan, solids, piece_id) -> tuple[list[Part], list[Joint]]:
    """The panels as Parts, each bolted to the tube pieces along both its long edges
    (``piece_id(tube id, point)`` names the piece of a tube at a point)."""
    material = plan.material
    colour = tables.colour("panel")
    parts, joints = [], []
    for p, solid in zip(plan.panels, solids):
        if isinstance(solid, str):  # a sheet OCC could not close: no part, a failing finding
            plan.findings.append(Finding.of("panel.not_made", parts=(p.id,), location=p.twist_at, advice=solid))
            continue
        area = p.area_mm2()
        quantities = {
            "area_m2": area / 1e6,
            "thickness_mm": material.thickness_mm,
            "mass_kg": area * material.thickness_mm * 1e-9 * material.density_kg_m3,
            "holes": int(len(p.holes)),
            "twist_deg": p.twist_deg,
            "min_bend_radius_mm": p.bend_radius_mm if math.isfinite(p.bend_radius_mm) else 0.0,
        }
        parts.append(Part(p.id, "panel", material.name, solid, None, None, quantities, colour,
                          fabrication={"panel": p, "material": material.id, "pair": p.pair,
                                       "gaussian_curvature_per_m2": p.gaussian_range}))
        # bolted to every piece of its two tubes that its long edges run along
        edge = p.to_3d(_outline_points(p))
        for tube, rail, r, gap in ((p.pair[0], p.strip.a, p.tube_radii[0], p.edge_gaps[0]),
                                   (p.pair[1], p.strip.b, p.tube_radii[1], p.edge_gaps[1])):
            near = edge[dist_to_polyline(edge, rail) <= r + gap + 2.0]
            pieces: dict[str, tuple] = {}
            for q in near:
                pieces.setdefault(piece_id(f"tube-{tube}", q), tuple(float(c) for c in q))
            joints.extend(Joint(p.id, piece, "bolt", at) for piece, at in pieces.items())
    return parts, joints
