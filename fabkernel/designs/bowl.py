"""The skate bowl of thesis section 4.3, from a project to a Build.

Stages (each reuses its cached result while its own inputs are unchanged):

1. motion   recordings -> cleaned movements, enlarged (each path's ``scale``), placed along
            their paths: the choreography of two dancers is two ``[[path]]`` s, each carrying
            its own ``[[motion]]`` s (thesis 4.3.2: the first path two movements, the second one)
2. curves   one design curve per repelling marker of every placed movement
3. form     the surface by repulsion under them (:mod:`fabkernel.forms.repulsion`), sliced
            ``slice_mm`` under its top: the lip, rebuilt as a periodic design curve no tighter
            than the coping's roll radius and the transition need
4. parts    the concrete shell (transition arcs lofted from frames round the lip, flat bottom),
            the deck round it with its rounded edge, the coping pipe rolled as arcs in stock
            pieces joined by rolled splice sleeves (:mod:`fabkernel.parts.shell`,
            :mod:`fabkernel.parts.coping`)

The grid's level is the slice depth, so the lip, the deck's top and the coping stand at z = 0
and the flat bottom at z = -radius. The findings say which loops of the slice were not built,
where the lip's radius kept it off the slice, the thesis's Fig. 150 measure (lip points nearer
the spine's path than half the radius) and the checks of :mod:`fabkernel.checks.bowl`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tables
from ..checks.bowl import bowl_checks
from ..choreography import ground_track
from ..errors import InputError
from ..findings import Finding
from ..forms.repulsion import Repulsion, lip_curve, lip_loops, repulsion_grid
from ..model import Model, Part, mesh_area, mesh_volume
from ..motion import trajectories
from ..parallel import Workers
from ..parts.sheet import SheetRules
from . import Build, Design
from . import bowl_formwork
from .spec import Project
from .stages import BuildCache, Progress, fit_job, motion_key, motion_stage

#: the lip is kept this much wider than the transition radius toward the bowl: the frames'
#: arcs of a lip exactly as tight as the radius meet at one line, and the fit certifies its
#: radius on the curve, the frames measure it between divisions
LIP_RADIUS_MARGIN = 1.1
#: design curves are sampled this many times per grid spacing for the plan distances
CURVE_SAMPLES_PER_SPACING = 4
#: the lip is divided this far apart (mm) for the thesis's Fig. 150 measure
FLAT_REACH_STEP_MM = 250.0


@dataclass(frozen=True)
class RepulsionSpec:
    #: the deformation width: plan distance from the curves within which the grid moves down
    width_mm: float = 1200.0
    depth_mm: float = 1500.0
    spacing_mm: float = 100.0
    #: the lip: the surface sliced this far under its top (thesis 4.3.2)
    slice_mm: float = 300.0
    #: how the depth falls off with the distance: step (the thesis), cosine, gaussian
    law: str = "cosine"
    #: 0 the thesis's even depth; up to 1 a body low to the ground digs deeper
    follow_height: float = 0.0
    #: the markers whose curves repel, separated by spaces
    markers: str = "LHEE RHEE LKNE RKNE LWRA RWRA"


@dataclass(frozen=True)
class BowlSpec:
    #: the transition's arc (EN 14974 wall ramp: 1000-3000 mm; the thesis keeps it at most 2500)
    radius_mm: float = 1500.0
    thickness_mm: float = 200.0
    #: the lip's divisions, where the frames stand
    frame_spacing_mm: float = 600.0
    loft_tol_mm: float = 2.0
    #: the rebuilt lip within this of the slice, where its radius allows
    lip_tol_mm: float = 50.0
    deck_width_mm: float = 1000.0
    deck_depth_mm: float = 150.0
    #: the deck's accessible outer edge (EN 14974: at least 3 mm)
    edge_round_mm: float = 10.0
    #: the ground round the deck, this far under the deck's top (0: the bowl sunk, its deck flush)
    ground_mm: float = 0.0


@dataclass(frozen=True)
class CopingSpec:
    #: an EN 10219 CHS of at least 40 mm (EN 14974)
    section: str = "60.3x4.0"
    forward_mm: float = 7.0
    upward_mm: float = 15.0
    #: the rolled arcs within this of the set-back lip
    tol_mm: float = 1.0
    stock_length_mm: float = 12000.0


def _markers(spec: RepulsionSpec) -> tuple[str, ...]:
    return tuple(spec.markers.split())


def _validate(project: Project) -> list[str]:
    problems = []
    rep, cop = project.section("repulsion"), project.section("coping")
    if not _markers(rep):
        problems.append("[repulsion] markers names no marker; give labels separated by spaces, e.g. \"LHEE RHEE\"")
    try:
        chs = tables.chs(cop.section)
        if chs.od < 40.0:
            problems.append(f"[coping] section = {cop.section!r}: EN 14974 asks a coping of at least 40 mm")
    except InputError as exc:
        problems.append(f"[coping] section = {cop.section!r}: {exc}")
    if cop.stock_length_mm not in tables.stock_lengths("chs"):
        problems.append(f"[coping] stock_length_mm = {cop.stock_length_mm:g} must be one of the stock lengths "
                        f"{', '.join(f'{x:g}' for x in tables.stock_lengths('chs'))} mm (tables/stock_lengths.csv)")
    if rep.slice_mm >= rep.depth_mm:
        problems.append(f"[repulsion] slice_mm = {rep.slice_mm:g} must be less than depth_mm = {rep.depth_mm:g}: "
                        "a slice under the deepest point cuts nothing")
    return problems + bowl_formwork.validate(project.section("ribs"), project.section("bowl").deck_width_mm)


def roll_radius(section: str) -> float:
    """The tightest radius the coping is rolled to (tables/fabrication.csv)."""
    return tables.figure("coping_roll_radius_min_x_od") * tables.chs(section).od


def _curves(project: Project, motion, workers) -> dict:
    """One design curve per repelling marker and continuous run of every placed movement,
    named ``p<path>m<movement>-<marker>[-<run>]``."""
    markers = _markers(project.section("repulsion"))
    jobs = []
    for p, ch in enumerate(motion.choreographies, 1):
        for m, placed in enumerate(ch.movements, 1):
            missing = [lb for lb in markers if lb not in placed.labels]
            if missing:
                raise InputError(f"[repulsion] markers {', '.join(missing)} are not in movement {m} of path {p}; "
                                 f"its markers: {', '.join(placed.labels)}")
            for label, runs in trajectories(placed, markers).items():
                for k, run in enumerate(runs, 1):
                    name = f"p{p}m{m}-{label}" + (f"-{k}" if len(runs) > 1 else "")
                    budget = project.curves.tol_mm - motion.filter_mm.get(label, 0.0)
                    jobs.append((name, run.points, max(budget, 0.1 * project.curves.tol_mm), project.curves.r_min_mm))
    order = sorted(range(len(jobs)), key=lambda i: -len(jobs[i][1]))
    fitted = workers.map(fit_job, [jobs[i] for i in order])
    by_name = {jobs[i][0]: dc for i, dc in zip(order, fitted)}
    return {j[0]: by_name[j[0]] for j in jobs}


def _form(project: Project, curves: dict):
    """The grid moved by repulsion, the lip loop and the other loops, the rebuilt lip."""
    rep, bowl, cop = project.section("repulsion"), project.section("bowl"), project.section("coping")
    params = Repulsion(width=rep.width_mm, depth=rep.depth_mm, spacing=rep.spacing_mm, level=rep.slice_mm,
                       law=rep.law, follow_height=rep.follow_height)
    polylines = []
    for dc in curves.values():
        n = max(int(np.ceil(dc.report.length / rep.spacing_mm * CURVE_SAMPLES_PER_SPACING)), 8)
        polylines.append(dc.sample(n))
    grid = repulsion_grid(polylines, params)
    lip, others = lip_loops(grid, rep.slice_mm)
    r_min = max(roll_radius(cop.section), LIP_RADIUS_MARGIN * bowl.radius_mm)
    rebuilt = lip_curve(lip, tol=bowl.lip_tol_mm, r_min=r_min)
    return grid, lip, others, rebuilt, r_min


def _flat_reach(lip_dc, tracks: list[np.ndarray], radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thesis Fig. 150: the lip divided about FLAT_REACH_STEP_MM apart, each division's closest
    point on the spines' paths in plan: (lip points, closest points, distances)."""
    from scipy.spatial import cKDTree

    n = max(int(np.ceil(lip_dc.report.length / FLAT_REACH_STEP_MM)), 16)
    P = lip_dc.sample(n)
    dense = []
    for T in tracks:  # each path sampled every 10 mm, so the closest point is within 5 mm
        seg = np.linalg.norm(np.diff(T, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        at = np.linspace(0.0, s[-1], max(int(s[-1] / 10.0), 2))
        dense.append(np.column_stack([np.interp(at, s, T[:, 0]), np.interp(at, s, T[:, 1])]))
    D = np.vstack(dense)
    d, j = cKDTree(D).query(P[:, :2])
    return P, D[j], d


def build(project: Project, *, cache: BuildCache | None = None, workers: Workers | None = None,
          progress: Progress | None = None) -> Build:
    from ..parts.coping import coping_splices, make_coping, roll_table
    from ..parts.shell import Seat, concrete_shell, deck_slab, shell_quantities

    cache = cache if cache is not None else BuildCache()
    workers = workers if workers is not None else Workers(1)
    progress = progress or Progress(enabled=False)
    rep, bowl, cop = project.section("repulsion"), project.section("bowl"), project.section("coping")
    mkey = motion_key(project)
    hit = mkey in cache.store
    motion = progress.stage("motion: load, clean, scale, place on the paths",
                            lambda: cache.get(mkey, lambda: motion_stage(project))[0], cached=hit)
    ckey = ("bowl-curves", mkey, project.curves.tol_mm, project.curves.r_min_mm, _markers(rep))
    hit = ckey in cache.store
    curves = progress.stage("curves: fit the repelling markers' design curves",
                            lambda: cache.get(ckey, lambda: _curves(project, motion, workers))[0], cached=hit)
    fkey = ("bowl-form", ckey, rep, bowl.radius_mm, bowl.lip_tol_mm, cop.section)
    hit = fkey in cache.store
    grid, lip, others, lip_dc, lip_r_min = progress.stage(
        "form: surface by repulsion, sliced, the lip rebuilt", lambda: cache.get(fkey, lambda: _form(project, curves))[0],
        cached=hit)
    shell = progress.stage("parts: concrete shell (transition lofted, flat bottom)", lambda: concrete_shell(
        lip_dc, radius=bowl.radius_mm, thickness=bowl.thickness_mm, spacing=bowl.frame_spacing_mm,
        loft_tol=bowl.loft_tol_mm, seat=Seat(tables.chs(cop.section).od, cop.forward_mm, cop.upward_mm,
                                            max(tables.figure("coping_bed_mm"), cop.tol_mm + bowl.loft_tol_mm))))
    deck = progress.stage("parts: deck round the lip", lambda: deck_slab(
        shell, width=bowl.deck_width_mm, depth=bowl.deck_depth_mm, edge_round=bowl.edge_round_mm))
    coping = progress.stage("parts: coping rolled as arcs, cut to stock, spliced", lambda: make_coping(
        lip_dc, section=cop.section, forward=cop.forward_mm, upward=cop.upward_mm, roll_r_min=roll_radius(cop.section),
        tol=cop.tol_mm, stock=cop.stock_length_mm))
    concrete = tables.material("concrete_reinforced")
    parts = []
    for pid, family, solid, area_key in (("shell", "concrete_shell", shell.solid, "riding_area_m2"),
                                         ("deck", "concrete_deck", deck, "top_area_m2")):
        vol = mesh_volume(solid)  # the shell's areas and its transition's and bottom's concrete from its faces
        q = shell_quantities(shell, vol) if solid is shell.solid else {area_key: _area(solid, family, shell)}
        parts.append(Part(pid, family, concrete.name, solid, quantities={
            "volume_m3": vol / 1e9, "mass_kg": vol / 1e9 * concrete.density_kg_m3, **q, "count": 1},
            colour=tables.colour(family)))
    ids = [f"coping-{i + 1:02d}" for i in range(len(coping.pieces))]
    steel = tables.material("steel_chs").name
    for pid, piece, solid in zip(ids, coping.pieces, coping.solids):
        rows = roll_table(piece)
        parts.append(Part(pid, "coping", steel, solid, coping.section.name, None, {
            "cut_length_mm": piece.length, "mass_kg": coping.section.mass_kg_per_m * piece.length / 1000.0,
            "arcs": len(piece.arcs), "min_radius_mm": piece.min_radius, "count": 1},
            colour=tables.colour("coping"), fabrication={"roll_table": rows, "chain": piece}))
    splices = coping_splices(coping, ids)
    parts += [s.sleeve for s in splices]
    forms, form_joints, form_meta, findings = progress.stage("parts: plywood ribs slotted for the battens, battens",
                                                   lambda: bowl_formwork.formwork(project, lip_dc, shell))
    parts += forms
    findings += [Finding.of("bowl.other_loop", measured=o.area, location=o.centroid,
                           advice=f"{'an island inside' if o.inner else 'a hollow beside'} the lip, not built")
                for o in others]
    findings += [Finding.of("bowl.lip_forced", measured=f.max_dev, limit=bowl.lip_tol_mm, parts=("shell",),
                            advice=f"{f.arc_range[0]:.0f}-{f.arc_range[1]:.0f} mm along the lip, kept at radius "
                                   f"{lip_r_min:.0f} mm")
                 for f in lip_dc.report.forced]
    tracks = [ground_track(m) for ch in motion.choreographies for m in ch.movements]
    reach = _flat_reach(lip_dc, tracks, bowl.radius_mm)
    short = reach[2] < bowl.radius_mm / 2.0
    findings += [Finding.of("bowl.flat_reach", measured=float(reach[2][i]), limit=bowl.radius_mm / 2.0, parts=("shell",),
                            location=tuple(reach[0][i]), advice="the lip comes this near the spine's path")
                 for i in np.flatnonzero(short)]
    findings += bowl_checks(shell, deck, coping.solids, ids, ground_mm=bowl.ground_mm)  # fabkernel.checks.bowl
    joints = [j for s in splices for j in s.joints] + form_joints
    model = Model(project.name, tuple(parts), {
        "design": "bowl",
        "recordings": ", ".join(motion.recordings),
        "paths": len(motion.choreographies),
        "movements": sum(len(ch.movements) for ch in motion.choreographies),
        "transition_radius_mm": bowl.radius_mm,
        "lip_length_mm": lip_dc.report.length,
        "lip_min_radius_mm": lip_dc.report.min_radius,
        "lip_r_min_mm": lip_r_min,
        "frames": len(shell.frames.s),
        "loft_deviation_mm": shell.loft_deviation_mm,
        "coping": coping.section.name,
        "coping_pieces": len(coping.pieces),
        "coping_ends": "sealed: a closed loop of spliced pieces",
        "flat_reach_short": int(short.sum()),
        "ribs": form_meta["ribs"],
        "battens_per_bay": form_meta["slots_per_rib"],
        "batten_askew_deg": form_meta["batten_askew_deg"],
        **{key: form_meta[key] for key in ("rib_pieces", "rib_clearance_mm", "rib_edge_gap_mm", "frames_without_rib", "slot_width_mm",
                                           "slot_depth_mm", "batten_set_down_mm")},
    }, joints)
    return Build(project, model, tuple(findings), dict(progress.times), {
        "curves": curves, "motion": motion, "grid": grid, "lip_loop": lip, "other_loops": tuple(others), "lip": lip_dc,
        "frames": shell.frames, "coping": coping, "flat_reach": reach, "tracks": tracks},
        # each solid passed BRepCheck as it was made (the shell and deck, every swept pipe and
        # sleeve, the rib made once and placed, every batten)
        checked=frozenset(p.id for p in parts))


def _area(solid, family: str, shell) -> float:
    """The shell's riding area or the deck's top, in m2."""
    from ..parts.shell import level_faces, riding_faces

    faces = level_faces(solid, shell.frames.level) if family == "concrete_deck" else riding_faces(shell, solid)
    return mesh_area(solid, faces) / 1e6


DESIGN = Design(
    "bowl", build,
    sections={"repulsion": RepulsionSpec, "bowl": BowlSpec, "coping": CopingSpec, "ribs": bowl_formwork.RibsSpec,
              "sheets": SheetRules},
    writers=("step", "preview", "bowl_plan", "coping", "bom", "dxf"),  # the first two on the workers, if any
    validate=_validate,
    max_paths=2,
    summary="the skate bowl of thesis 4.3: surface by repulsion, concrete shell and deck, rolled coping",
)
