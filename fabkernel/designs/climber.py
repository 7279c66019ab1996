"""The climbing structure of thesis section 4.2 ("The playscape"), from a project to a Build.

Stages (each reuses its cached result while its own inputs are unchanged):

1. motion   recordings -> cleaned, placed movements along the designer's path
2. curves   one design curve per design marker (tolerance + minimum radius)
3. parts    edge tubes bent on line-arc centrelines with the die's CLR, caps on every open
            end, climbing grids of drilled bars with ropes, loosely spaced supports, telescopic
            footings under the lowest points, the protective surface with its layers, the
            climbing panels between the symmetric tubes (:mod:`fabkernel.designs.panels`).

This module composes; the rules live below it: sections from the ratio table
(:mod:`fabkernel.parts.sizing`), bars and their passage (:mod:`fabkernel.details.bars`), footing
places (:mod:`fabkernel.parts.footing_layout`), tube overlaps (:mod:`fabkernel.checks`), limits,
materials and colours (``tables/``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tables
from ..details.bars import BarJob, bar_ends, bars_key, crowded, make_bar
from ..errors import InputError
from ..findings import Finding
from ..forms import Rail, grid_stations, ladder_grid, support_stations, supports
from ..checks import ground_clearance, load_path, stock_lengths, tube_overlaps
from ..model import Model, Part, check_parts_valid, joined, valid_shapes
from ..parallel import Pending, Workers
from ..parts.footing_layout import ground_groups, place_footings
from ..parts.sheet import SheetRules
from ..parts.sizing import Sizes, sizes_for
from ..parts.surface import SurfaceLayer, default_layers, protective_surface
from ..parts.tube_index import TubeIndex
from . import Build, Design
from .spec import Project
from .tubes import CrossingsSpec, tube_stage
from . import panels as panel_stage
from .stages import BuildCache, Progress, curve_key, curve_stage, motion_key, motion_stage

#: rails of the two climbing grids and the two sides with supports only (thesis 4.2.2)
GRID_LOWER = ("RHEE", "RKNE", "RFWT", "RSHO")  # right lower body
GRID_UPPER = ("LWRA", "LELB", "LSHO", "LFHD")  # left upper body
SUPPORT_LOWER = ("LHEE", "LKNE", "LFWT", "LSHO")  # left lower body
SUPPORT_UPPER = ("RWRA", "RELB", "RSHO", "RFHD")  # right upper body
LOWER_BODY = frozenset({"LHEE", "RHEE", "LKNE", "RKNE", "LFWT", "RFWT"})


@dataclass(frozen=True)
class StructureSpec:
    #: outer radius of the lower-body edge tubes; the rest follow the thesis ratio table
    edge_radius_mm: float = 40.0
    #: hand-gripping grid bars (ASTM F1487 / EN 1176: 24-39 mm)
    grip_diameter_mm: float = 32.0
    #: vertical subdivisions of the grids (even: the panels take every second)
    grid_m: int = 8
    #: horizontal subdivisions of the grids: ropes per bay, holes per bar
    grid_n: int = 3
    #: loosely spaced supports on the sides without a grid
    support_divisions: int = 4
    #: stock length the edge tubes are cut from (one of tables/stock_lengths.csv)
    stock_length_mm: float = 12000.0


@dataclass(frozen=True)
class FootingsSpec:
    #: one support per division of the path
    count: int = 6


@dataclass(frozen=True)
class SurfaceSpec:
    #: protective surface beyond the equipment (ASTM F1487 / EN 1176: at least 1830 mm)
    margin_mm: float = 1830.0
    #: layers from the top: engineered wood fibre, geotextile, drainage gravel
    ewf_mm: float = 300.0
    geotextile_mm: float = 2.0
    gravel_mm: float = 100.0
    #: every tube keeps this much clear above the top of the surfacing
    tube_clearance_mm: float = 100.0


def _validate(project: Project) -> list[str]:
    s = project.section("structure")
    problems = [f"[structure] grid_m = {s.grid_m} must be even (the panels take every second subdivision)"] if s.grid_m % 2 else []
    stock = tables.stock_lengths("chs")
    if s.stock_length_mm not in stock:
        problems.append(f"[structure] stock_length_mm = {s.stock_length_mm:g} must be one of the stock lengths "
                        f"{', '.join(f'{x:g}' for x in stock)} mm (tables/stock_lengths.csv)")
    return problems + panel_stage.validate(project.section("panels"), project.section("sheets"))


def _edge_section(sizes: Sizes, curve_name: str) -> tables.CHS:
    return sizes.edge_lower if curve_name.split("-")[0] in LOWER_BODY else sizes.edge_upper


def _lifted(curves, clearance: float, radius: float, bend_tol: float):
    """The design curves lifted as one, so that the lowest tube keeps ``clearance`` above the
    surfacing (z = 0), and the lift (mm). The bent tube may lie up to ``bend_tol`` below its
    design curve, so the lift counts that in; the ground check measures the solids afterwards."""
    low = min(float(dc.sample(4000)[:, 2].min()) for dc in curves.values())
    lift = max(0.0, clearance + radius + bend_tol - low)
    if lift == 0.0:
        return curves, 0.0
    return {name: dc.translated((0.0, 0.0, lift)) for name, dc in curves.items()}, lift


def _joined_groups(names, joints) -> list[frozenset[str]]:
    """The tubes (names without ``tube-``) that welded joints join into one piece of steel."""
    pieces = joined(joints, [f"tube-{n}" for n in names])
    groups = [frozenset(p[5:] for p in piece if p.startswith("tube-") and p[5:] in names) for piece in pieces]
    return [g for g in groups if g]


def _landings(st: StructureSpec, curves) -> dict[str, tuple[float, ...]]:
    """Per tube, the arc fractions where the grids' and supports' bars will land on it: the cuts
    to stock keep clear of them."""
    grid_u = grid_stations("grid", st.grid_m)
    support_u = support_stations("supports", st.support_divisions, grid_u)
    out: dict[str, set[float]] = {}
    for rails, u in ((GRID_LOWER, grid_u), (GRID_UPPER, grid_u), (SUPPORT_LOWER, support_u), (SUPPORT_UPPER, support_u)):
        for r in rails:
            if r in curves:
                out.setdefault(r, set()).update(float(x) for x in u)
    return {r: tuple(sorted(v)) for r, v in out.items()}


def _rails(samples, labels) -> list[Rail]:
    missing = [lb for lb in labels if lb not in samples]
    if missing:
        raise InputError(
            f"the grid needs one continuous curve per marker, but {', '.join(missing)} is split by open gaps; "
            "raise [clean] max_gap_s or choose a time range where the marker is seen"
        )
    return [Rail.from_points(lb, samples[lb]) for lb in labels]


def _bar_jobs(samples, st: StructureSpec, sizes: Sizes):
    """The planned bars (grids drilled for the rope rings, supports plain) and the ropes."""
    g_lo = ladder_grid("grid-lower", _rails(samples, GRID_LOWER), m=st.grid_m, n=st.grid_n, body="lower")
    g_up = ladder_grid("grid-upper", _rails(samples, GRID_UPPER), m=st.grid_m, n=st.grid_n, body="upper")
    # a support chain shares a rail with the other side's grid (the shoulders): its bars land
    # between the grid's, not on them
    grid_u = grid_stations("grid", st.grid_m)
    s_lo = supports("support-lower", _rails(samples, SUPPORT_LOWER), divisions=st.support_divisions, body="lower", avoid=grid_u)
    s_up = supports("support-upper", _rails(samples, SUPPORT_UPPER), divisions=st.support_divisions, body="upper", avoid=grid_u)
    jobs = ([BarJob(b, sizes.grid_lower, "grid_bar", True) for b in g_lo.bars]
            + [BarJob(b, sizes.grid_upper, "grid_bar", True) for b in g_up.bars]
            + [BarJob(b, sizes.bar_lower, "vertical_bar") for b in s_lo]
            + [BarJob(b, sizes.bar_upper, "vertical_bar") for b in s_up])
    return jobs, [r for g in (g_lo, g_up) for r in g.ropes]


def _hung_ropes(planned, bars) -> tuple[list[Part], list[Finding]]:
    """The ropes as they hang: through the holes of the bars that were made (a planned rope
    point on a bar left out, or inside a tube a bar was split at, is not there). A rope that
    finds fewer than two holes is not hung, and a finding says so."""
    holes = {}  # where each planned rope ring is drilled (a bar whose ends were slid moved its holes)
    for b in bars:
        made = b.fabrication.get("holes", ())
        holes.update(zip(b.fabrication.get("planned_holes", made), made))
    material = tables.material("rope").name
    parts, notes = [], []
    for r in planned:
        pts = [holes[p] for p in r.points if p in holes]
        if len(pts) < 2:
            notes.append(Finding.of("rope.not_hung", measured=len(pts), parts=(r.id,), location=r.points[0],
                                    advice=f"{len(pts)} of its {len(r.points)} rope rings are on bars that were made"))
            continue
        length = float(np.linalg.norm(np.diff(np.asarray(pts), axis=0), axis=1).sum())
        parts.append(Part(r.id, "rope", material, None, None, None, {"length_mm": length, "rope_rings": len(pts)},
                          fabrication={"points": tuple(pts)}))
    return parts, notes


def _surface(s: SurfaceSpec, ground, combined_points: np.ndarray):
    defaults = {layer.key: layer for layer in default_layers()}
    thick = {"ewf": s.ewf_mm, "geotextile": s.geotextile_mm, "gravel": s.gravel_mm}
    layers = [SurfaceLayer(k, defaults[k].material if k in defaults else k, t) for k, t in thick.items()]
    return protective_surface(ground.samples(), combined_points, margin=s.margin_mm, layers=layers, ground_z=0.0)


def build(project: Project, *, cache: BuildCache | None = None, workers: Workers | None = None,
          progress: Progress | None = None) -> Build:
    cache = cache if cache is not None else BuildCache()
    workers = workers if workers is not None else Workers(1)
    progress = progress or Progress(enabled=False)
    mkey, ckey = motion_key(project), curve_key(project)
    hit = mkey in cache.store
    motion = progress.stage("motion: load, clean, place", lambda: cache.get(mkey, lambda: motion_stage(project))[0], cached=hit)
    hit = ckey in cache.store
    curves = progress.stage("curves: fit design curves", lambda: cache.get(ckey, lambda: curve_stage(project, motion, workers))[0], cached=hit)
    st, surf = project.section("structure"), project.section("surface")
    sizes = sizes_for(st.edge_radius_mm, st.grip_diameter_mm)
    # nothing but the footings below the surfacing: the whole placed movement is lifted
    radius = max(sizes.edge_lower.radius, sizes.edge_upper.radius)
    lkey = ("lifted", ckey, surf.tube_clearance_mm, radius, project.curves.bend_tol_mm)
    curves, lift = cache.get(lkey, lambda: _lifted(curves, surf.tube_clearance_mm, radius, project.curves.bend_tol_mm))[0]
    sections = {name: _edge_section(sizes, name) for name in curves}
    landings = _landings(st, curves)
    steel = progress.stage("parts: edge tubes bent, crossings resolved, cut to stock, spliced, capped", lambda: tube_stage(
        curves, sections, bend_tol=project.curves.bend_tol_mm, stock=st.stock_length_mm, spec=project.section("crossings"),
        cache=cache, key=lkey, workers=workers, clearance=(0.0, surf.tube_clearance_mm), landings=landings))
    edges = steel.edges
    if steel.rise:  # the moves brought a tube too low: everything stood up by the shortfall
        curves, lift = {n: dc.translated((0.0, 0.0, steel.rise)) for n, dc in curves.items()}, lift + steel.rise
    lifted = [Finding.of("ground.lift", measured=lift,
                         advice=f"the movement and its curves stand {lift:.0f} mm higher than placed")] if lift else []
    tubes, caps = edges.tubes + edges.sleeves, edges.caps
    centrelines = edges.centrelines
    index = TubeIndex(centrelines, sections)
    jobs, planned_ropes = progress.stage("parts: grids, supports, ropes", lambda: _bar_jobs(index.axes, st, sizes))
    # the bars (most of the kernel work after the tubes) are cut on the workers while this process
    # checks the clearances and makes the footings and the surface (kept if cut onto the same tubes)
    kept_bars = cache.find(bkey := bars_key(index, jobs))
    pending = Pending(compute=lambda: kept_bars) if kept_bars is not None else workers.map_async(make_bar, jobs, context=index)
    pending_panels = None
    try:
        overlaps = progress.stage("check: clearance between edge tubes", lambda: tube_overlaps(index.axes, index.radii, nodes=steel.nodes))
        depth = surf.ewf_mm + surf.geotextile_mm + surf.gravel_mm
        ground = motion.choreography.path
        combined = motion.choreography.combined
        pts = np.concatenate(list(index.axes.values()) + [combined.positions[combined.valid]])
        surface = progress.stage("parts: protective surface", lambda: _surface(surf, ground, pts))
        count = project.section("footings").count
        stations = ground.at((np.arange(count) + 0.5) / count * ground.length)
        sleeve_top = tables.figure("sleeve_above_surfacing_mm")
        footings, fdesign, footing_joints = progress.stage(
            "parts: footings along the path", lambda: place_footings(index, stations, sizes.edge_lower, -depth, cache.store,
                                                                   sleeve_top_z=sleeve_top))
        plan = progress.stage("parts: panels developed between the symmetric tubes", lambda: panel_stage.plan_panels(
            centrelines, grid_m=st.grid_m, spec=project.section("panels"), sheets=project.section("sheets"), cache=cache,
            bars=[(j.bar.id, *bar_ends(j.bar, index), j.section.radius) for j in jobs], footings=footings))
        pending_panels = panel_stage.make_solids(plan, workers, cache)
        early = tubes + caps + [surface] + footings
        progress.stage("check: every solid valid (all but the bars)", lambda: check_parts_valid(early, valid_shapes(cache.store)))
        made = cache.keep(bkey, progress.stage("parts: bars, saddle-cut and drilled (waiting for the workers)", pending.result, cached=kept_bars is not None))
        panels, panel_joints = panel_stage.panel_parts(plan, progress.stage("parts: panels (waiting for the workers)",
                                                                            pending_panels.result), edges.piece_id)
    except BaseException:
        for p in (pending, pending_panels):  # a failed build does not keep the workers busy
            if p is not None:
                p.cancel()
        raise
    # a bar folded onto its neighbour or standing in a footing's ring is left out with a finding
    bars, crowd = progress.stage("check: bars clear of each other and of the footings",
                                 lambda: crowded([p for r in made for p in r.parts], footings))
    kept = {b.id for b in bars}
    bar_joints = [j for r in made for j in r.joints if j.a in kept]
    ropes, rope_notes = _hung_ropes(planned_ropes, bars)
    # one more footing under every piece of steel the bars leave standing on nothing: every
    # tube gets a load path to the ground
    groups = _joined_groups(centrelines, bar_joints)
    more, more_designs, more_joints = progress.stage(
        "parts: footings where the load path needs them", lambda: ground_groups(
            index, groups, footing_joints, fdesign, sizes.edge_lower, -depth, cache.store, sleeve_top_z=sleeve_top))
    footings, fdesign, footing_joints = footings + more, fdesign + more_designs, footing_joints + more_joints
    # what was planned on whole tubes lands on the piece at its place
    joints, planned = edges.rename(bar_joints + footing_joints, [f for r in made for f in r.findings] + crowd + overlaps)
    joints, on_splices = progress.stage("joints: bars that land on a splice", lambda: edges.at_splices(joints, bars))
    joints += edges.joints + panel_joints
    model = Model(project.name, tuple(tubes + caps + bars + ropes + panels + footings + [surface]), {
        "design": "climber",
        "recordings": ", ".join(motion.recordings),
        "mode": project.path_spec.mode,
        "edge_radius_mm": st.edge_radius_mm,
        "lift_mm": lift,
        "edge_lower": sizes.edge_lower.name,
        "edge_upper": sizes.edge_upper.name,
        "footing_height_range_mm": "%.0f-%.0f" % (min(d.height_range()[0] for d in fdesign),
                                                   max(d.height_range()[1] for d in fdesign)),
        "footing_designs": len(set(fdesign)),
        "planned_bars": len(jobs),
        "omitted_bars": sum(not r.parts for r in made) + len(crowd),  # one bar.crowded finding per bar left out
        "tube_overlaps": len(overlaps),
        "crossings_separated": len(steel.resolution.separated),
        "crossings_joined": len(steel.resolution.nodes),
        "crossings_unresolved": len(steel.resolution.unresolved),
        "panels": len(panels),
    }, joints)
    return Build(project, model, tuple(lifted) + tuple(steel.findings) + tuple(edges.findings) + tuple(sizes.findings) + tuple(planned) + tuple(on_splices) + tuple(rope_notes) + tuple(plan.findings),
                 dict(progress.times),
                 {"curves": curves, "centrelines": centrelines, "pieces": edges.pieces, "motion": motion, "sizes": sizes, "footing_designs": fdesign,
                  "ground_path": ground.samples(), "surfacing_base_z": -depth,
                  "limits": {"stock_length_mm": st.stock_length_mm, "surfacing_top_z": 0.0,
                             "tube_clearance_mm": surf.tube_clearance_mm}},
                 checked=frozenset(p.id for p in early))


DESIGN = Design(
    "climber", build,
    sections={"structure": StructureSpec, "crossings": CrossingsSpec, "footings": FootingsSpec, "surface": SurfaceSpec,
              "panels": panel_stage.PanelsSpec, "sheets": SheetRules},
    writers=("step", "preview", "plan", "bender", "bom", "dxf"),  # the first two on the workers, if any
    checks=(load_path, stock_lengths, ground_clearance),
    validate=_validate,
    summary="the playscape climber of thesis 4.2: bent edge tubes, climbing grids, footings, surfacing",
)
