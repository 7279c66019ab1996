"""The climbing structure of thesis section 4.2 ("The playscape"), from a project to a Model.

Stages (each reuses its cached result while its own inputs are unchanged):

1. motion   recordings -> cleaned, placed movements along the designer's path
2. curves   one design curve per design marker (tolerance + minimum radius)
3. parts    edge tubes bent on line-arc centrelines with the die's CLR, caps on every open
            end, climbing grids of drilled bars with ropes, loosely spaced supports, telescopic
            footings under the lowest points, the protective surface with its layers.

Edge tube sizes follow the thesis ratio table (``parts/data/climber_ratios.csv``) applied to
the edge radius, each snapped to a real EN 10219 section. The grid bars are hand-gripping
components: where the ratio table gives a diameter outside the 24-39 mm the standards allow,
they take the project's grip diameter instead (and the BOM says so).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from ..datafiles import package_csv
from .. import tables
from ..choreography import GroundPath
from ..curves.bending import Centreline, line_arc_centreline
from ..curves._linearc_geom import dist_to_polyline
from ..curves.clearance import find_clashes
from ..curves.fit import DesignCurve
from ..details.holes import drill_part
from ..details.saddle import bar_between
from ..errors import FabError, InputError
from ..forms import Rail, ladder_grid, supports
from ..model import Model, Part, check_parts_valid
from ..parts import mass_kg
from ..parts.cap import make_cap
from ..parts.footing import FootingDesign, make_footing
from ..parts.surface import SurfaceLayer, default_layers, protective_surface
from ..parts.tube import sweep_envelope, sweep_tube
from ..project import Project
from ..project import parameter_ranges
from .stages import (
    BuildCache,
    MotionStage,
    Progress,
    curve_key,
    curve_stage,
    motion_key,
    motion_stage,
)
from ..parallel import Pending, parallel_map, parallel_map_async, start_workers

#: rails of the two climbing grids and the two sides with supports only (thesis 4.2.2)
GRID_LOWER = ("RHEE", "RKNE", "RFWT", "RSHO")  # right lower body
GRID_UPPER = ("LWRA", "LELB", "LSHO", "LFHD")  # left upper body
SUPPORT_LOWER = ("LHEE", "LKNE", "LFWT", "LSHO")  # left lower body
SUPPORT_UPPER = ("RWRA", "RELB", "RSHO", "RFHD")  # right upper body
LOWER_BODY = frozenset({"LHEE", "RHEE", "LKNE", "RKNE", "LFWT", "RFWT"})

MATERIAL_TUBE = "steel S235JRH (EN 10219)"
MATERIAL_ROPE = "polyester rope 16 mm, rope rings"
#: holes drilled through the grid bars for the rope rings (a 6 mm ring wire with play)
ROPE_RING_HOLE_MM = 10.0
#: two footings on one tube stand at least this far apart along it (mm)
FOOTING_MIN_SPACING_MM = 600.0

COLOUR_EDGE = (0.12, 0.12, 0.14)
COLOUR_BAR = (0.45, 0.45, 0.5)
COLOUR_CAP = (0.8, 0.1, 0.1)


@lru_cache(maxsize=1)
def ratio_table() -> Mapping[str, float]:
    rows = package_csv("fabkernel.parts", "data/climber_ratios.csv")
    return MappingProxyType({r["element"]: float(r["ratio"]) for r in rows})


@dataclass(frozen=True)
class Sizes:
    edge_lower: tables.CHS
    edge_upper: tables.CHS
    bar_lower: tables.CHS  # vertical supports
    bar_upper: tables.CHS
    grid_lower: tables.CHS
    grid_upper: tables.CHS
    notes: tuple[str, ...] = ()


def sizes_for(edge_radius: float, grip_diameter: float) -> Sizes:
    """Sections from the ratio table; grid bars kept inside the hand-gripping range."""
    r = ratio_table()
    grip = parameter_ranges()["structure.grip_diameter_mm"]
    notes = []

    def pick(element: str) -> tables.CHS:
        return tables.snap(2.0 * r[element] * edge_radius)

    def grip_bar(element: str) -> tables.CHS:
        s = pick(element)
        if grip.min <= s.od <= grip.max:
            return s
        inside = [c for c in tables.sections() if grip.min <= c.od <= grip.max]
        g = min(inside, key=lambda c: (abs(c.od - grip_diameter), -c.wall))
        notes.append(f"{element}: ratio table gives {s.name}, outside the {grip.min:g}-{grip.max:g} mm hand grip; "
                     f"{g.name} used ({grip.source})")
        return g

    return Sizes(pick("lower_edges"), pick("upper_edges"), pick("lower_vertical_bars"), pick("upper_vertical_bars"),
                 grip_bar("lower_grid"), grip_bar("upper_grid"), tuple(notes))


@dataclass(frozen=True, eq=False)
class ClimberBuild:
    project: Project
    model: Model
    curves: Mapping[str, DesignCurve]
    centrelines: Mapping[str, Centreline]
    motion: MotionStage
    sizes: Sizes
    #: bars left out, each with the reason (too flat on its tube, too short, or not makeable)
    omitted: tuple[str, ...] = ()
    #: places where two edge tubes (or one tube and itself) overlap, closest first
    clashes: tuple[str, ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)


def _edge_section(sizes: Sizes, curve_name: str) -> tables.CHS:
    return sizes.edge_lower if curve_name.split("-")[0] in LOWER_BODY else sizes.edge_upper


def _bend_and_sweep(job):
    """One edge tube: its line-arc centreline and swept solid (runs in a worker process)."""
    name, edge, sec, bend_tol = job
    pid = f"tube-{name}"
    try:
        cl = line_arc_centreline(edge, section=sec, tol_bend=bend_tol)
        return cl, sweep_tube(cl, sec, name=pid)
    except FabError as exc:
        return type(exc)(f"edge tube {pid} ({sec.name}): {exc}")


def _tube_parts(curves, sizes: Sizes, bend_tol: float, cache: BuildCache | None = None, curves_key=None):
    """Edge tubes and their caps. A tube depends only on its design curve, its section and the
    bending tolerance: with a cache, tubes whose section did not change are reused."""
    cache = cache if cache is not None else BuildCache()
    tubes, caps, centrelines = [], [], {}
    # a tube of another size is fitted afresh, not moved from the old tube's bends: a part
    # depends on its inputs only, never on what was built before (a rebuild equals a build)
    jobs = [(name, dc.edge, _edge_section(sizes, name), bend_tol) for name, dc in curves.items()]
    keys = [("tube", curves_key, name, sec.name, bend_tol) for name, _, sec, _ in jobs]
    todo = [(job, key) for job, key in zip(jobs, keys) if key not in cache.store]
    # longest design curves first (their fits take longest): the workers finish together
    todo.sort(key=lambda item: -item[0][1].length)
    for (_, key), result in zip(todo, parallel_map(_bend_and_sweep, [job for job, _ in todo])):
        if isinstance(result, Exception):
            raise result
        cache.store[key] = result
    for (name, _, sec, _), key in zip(jobs, keys):
        result = cache.store[key]
        cl, solid = result
        pid = f"tube-{name}"
        table = cl.bend_table()
        centrelines[name] = cl
        tubes.append(Part(
            pid, "edge_tube", MATERIAL_TUBE, solid, sec.name, cl.wire,
            {"cut_length_mm": table.cut_length_mm, "developed_length_mm": cl.length, "bends": cl.n_bends,
             "clr_mm": cl.clr, "mass_kg": sec.mass_kg_per_m * cl.length / 1000.0,
             "max_deviation_mm": cl.deviation.max if cl.deviation else float("nan")},
            COLOUR_EDGE,
            {"bend_table": table},
        ))
        pts = cl.sample()
        for end, (p, q) in (("start", (pts[0], pts[1])), ("end", (pts[-1], pts[-2]))):
            d = p - q
            caps.append(make_cap(sec, tuple(p), tuple(d / np.linalg.norm(d)), id=f"cap-{name}-{end}"))
    return tubes, caps, centrelines


#: a bar meets a tube at no less than this angle to its axis: flatter, the saddle cut runs
#: along the tube and the weld has nothing to hold
MIN_BAR_ANGLE_DEG = 25.0
#: a bar is at least this many of its diameters long between the tube surfaces; shorter, the
#: two tubes are welded to each other, not joined by a bar
MIN_BAR_CLEAR_OF_OD = 2.0


#: a bar is at most this share of the diameter of the tube it lands on (branch-to-chord ratio):
#: wider, the saddle cut has no flank left to weld
MAX_BRANCH_RATIO = 0.8


class _LocalTubes:
    """The edge tubes as the bars and footings need them: their axes (dense samples, with a
    search tree made where needed) and short pieces of their envelopes around a point, for the
    saddle cuts and the footing rings. A boolean with a few edges of rod is a hundred times
    faster than with the whole bent tube, and the cut surface is the same (the bar only ever
    touches the tube where it runs inside it, the ring only inside its sphere)."""

    def __init__(self, centrelines: Mapping[str, Centreline], sections: Mapping[str, tables.CHS]):
        self.sections = sections
        self.axes = {name: cl.sample() for name, cl in centrelines.items()}
        self.edges = {name: cl.edges() for name, cl in centrelines.items()}
        self.samples = {
            name: [np.array([tuple(e.position_at(t)) for t in np.linspace(0.0, 1.0, 9)]) for e in edges]
            for name, edges in self.edges.items()
        }
        # what a piece's solid depends on: the centreline's bend points and die, and the OD
        self.geometry = {name: (hashlib.sha1(np.ascontiguousarray(cl.ips, float).tobytes()).hexdigest(), cl.clr,
                                sections[name].od) for name, cl in centrelines.items()}
        self.cache: dict[tuple[str, int, int], object] = {}
        self.trees: dict[str, cKDTree] = {}  # of the tube axes' samples, made where needed

    def axis_tree(self, name: str) -> cKDTree:
        if name not in self.trees:
            self.trees[name] = cKDTree(self.axes[name])
        return self.trees[name]

    def piece(self, name: str, p, reach: float = 0.0, neighbours: int = 1) -> tuple[str, int, int]:
        """(tube, first edge, last edge + 1) of the piece around point ``p``: the nearest edge of
        its centreline and ``neighbours`` on each side, and more until both ends lie at least
        ``reach`` from ``p``."""
        p = np.asarray(p, float)
        smp = self.samples[name]
        d = [float(np.linalg.norm(x - p, axis=1).min()) for x in smp]
        k = int(np.argmin(d))
        lo, hi = max(k - neighbours, 0), min(k + 1 + neighbours, len(smp))
        while lo > 0 and np.linalg.norm(smp[lo][0] - p) < reach:
            lo -= 1
        while hi < len(smp) and np.linalg.norm(smp[hi - 1][-1] - p) < reach:
            hi += 1
        return name, lo, hi

    def key(self, piece: tuple[str, int, int]) -> tuple:
        """A key that changes whenever the piece's solid would."""
        return piece + self.geometry[piece[0]]

    def envelope(self, piece: tuple[str, int, int]) -> object:
        """The solid envelope of a :meth:`piece` (made once per piece)."""
        from build123d import Wire

        if piece not in self.cache:
            name, lo, hi = piece
            self.cache[piece] = sweep_envelope(Wire(self.edges[name][lo:hi]), self.sections[name].od, name=f"tube-{name}")
        return self.cache[piece]

    def near(self, name: str, p, reach: float = 0.0, neighbours: int = 1) -> object:
        """The solid envelope of the piece of tube ``name`` around ``p`` (see :meth:`piece`)."""
        return self.envelope(self.piece(name, p, reach, neighbours))


def _tangent(rail: np.ndarray, p) -> np.ndarray:
    i = int(np.argmin(np.linalg.norm(rail - np.asarray(p), axis=1)))
    a, b = rail[max(i - 1, 0)], rail[min(i + 1, len(rail) - 1)]
    return (b - a) / np.linalg.norm(b - a)


def _branch_section(section: tables.CHS, tube_ods: tuple[float, float]) -> tables.CHS:
    """``section``, or the largest real section not wider than MAX_BRANCH_RATIO of the tubes."""
    limit = MAX_BRANCH_RATIO * min(tube_ods)
    if section.od <= limit:
        return section
    fits = [c for c in tables.sections() if c.od <= limit]
    if not fits:
        raise InputError(f"no EN 10219 section is narrow enough ({limit:.1f} mm) to land on a {min(tube_ods):g} mm tube; "
                         "raise [structure] edge_radius_mm")
    return max(fits, key=lambda c: (c.od, -abs(c.wall - section.wall)))


def _make_bar(job, local: _LocalTubes):
    """One bar (runs in a worker process): ('bar', Part, note) or ('omit', reason), ``local``
    being the tubes the bars land on."""
    b, wanted, family, drill = job
    rails = local.axes
    radii = {name: sec.radius for name, sec in local.sections.items()}
    section = _branch_section(wanted, (2 * radii[b.rails[0]], 2 * radii[b.rails[1]]))
    note = None
    if section is not wanted:
        note = (f"{family} on {b.rails[0]}-{b.rails[1]}: {wanted.name} narrowed to {section.name} "
                f"(at most {MAX_BRANCH_RATIO:g} of the tube it lands on)")
    axis = np.subtract(b.p1, b.p0)
    length = float(np.linalg.norm(axis))
    clear = length - radii[b.rails[0]] - radii[b.rails[1]]
    if clear < MIN_BAR_CLEAR_OF_OD * section.od:
        return ("omit", f"{b.id}: only {clear:.0f} mm between the tubes {b.rails[0]} and {b.rails[1]}")
    angles = [np.degrees(np.arccos(min(1.0, abs(float(np.dot(axis / length, _tangent(rails[r], q)))))))
              for r, q in zip(b.rails, (b.p0, b.p1))]
    if min(angles) < MIN_BAR_ANGLE_DEG:
        return ("omit", f"{b.id}: meets its tube at {min(angles):.0f} deg (< {MIN_BAR_ANGLE_DEG:g})")
    passage = _bar_passage(b, section.radius, rails, radii, local.axis_tree)
    if isinstance(passage, str):
        return ("omit", passage)
    try:
        # each end is cut by the piece of its tube that holds all of the bar inside that tube
        ends = tuple(local.near(r, q, reach, neighbours=0) for r, q, reach in zip(b.rails, (b.p0, b.p1), passage))
        solid, cut = bar_between(b.p0, b.p1, section, ends_on=ends)
        part = Part(b.id, family, MATERIAL_TUBE, solid, section.name, None,
                    {"cut_length_mm": cut, "axis_length_mm": b.length, "mass_kg": mass_kg(solid.volume)}, COLOUR_BAR)
        if drill and b.drill_points:
            # holes across the bar, perpendicular to it and horizontal where possible
            side = np.cross(axis, (0.0, 0.0, 1.0))
            if np.linalg.norm(side) < 1e-6 * length:
                side = np.cross(axis, (1.0, 0.0, 0.0))
            part = drill_part(part, b.drill_points, tuple(side / np.linalg.norm(side)), ROPE_RING_HOLE_MM)
    except FabError as exc:
        return ("omit", f"{b.id}: {exc}")
    # a fresh Solid on the same B-rep: boolean results carry an OCC history that does not pickle
    part = dataclasses.replace(part, shape=type(part.shape)(part.shape.wrapped))
    return ("bar", part, note)


#: the bar's axis is followed in steps of this length (mm) when checking where it runs inside
#: or beside a tube
BAR_AXIS_STEP_MM = 2.0


def _bar_passage(b, bar_radius: float, rails: Mapping[str, np.ndarray], radii: Mapping[str, float], tree=None):
    """How far the bar runs inside each of its two tubes, as the reach (mm, from its end point)
    that the cutting piece of that tube must cover; or, if the bar would also cross a tube
    anywhere else -- a third tube, or one of its own where it comes back -- why it is left out.

    The bar (a cylinder of ``bar_radius``) and a tube overlap where the bar's axis comes within
    the sum of their radii of the tube's axis. From each end that holds for a first stretch
    (the bar starts on the tube's axis); the saddle cut removes it, if the cutting piece of the
    tube reaches past it. Anywhere else the bar would pass through steel: no cut can fix that.
    """
    a, c = np.asarray(b.p0, float), np.asarray(b.p1, float)
    length = float(np.linalg.norm(c - a))
    s = np.append(np.arange(0.0, length, BAR_AXIS_STEP_MM), length)
    X = a + np.outer(s / length, c - a)
    stretch = {}
    lo, hi = X.min(axis=0), X.max(axis=0)
    for name, axis_pts in rails.items():
        reach = radii[name] + bar_radius
        if name not in b.rails and not _boxes_meet(lo - reach, hi + reach, axis_pts):
            continue
        close = dist_to_polyline(X, axis_pts, tree(name) if tree else None) < reach
        if name == b.rails[0] and close[0]:
            k = int(np.argmin(close)) if not close.all() else len(close)
            stretch[0] = s[min(k, len(s) - 1)]
            close[:k] = False
        if name == b.rails[1] and close[-1]:
            k = int(np.argmin(close[::-1])) if not close.all() else len(close)
            stretch[1] = length - s[max(len(s) - 1 - k, 0)]
            close[len(close) - k:] = False
        if close.any():
            i = int(np.argmax(close))
            return (f"{b.id}: would pass through tube-{name} {s[i]:.0f} mm from its end on {b.rails[0]} "
                    f"(near {np.round(X[i], 0).tolist()}); move the grid or reroute the tube")
    # the piece reaches past the stretch by the bar's radius and the tube's, for the slant
    # of the end faces
    return tuple(stretch.get(k, 0.0) + bar_radius + radii[r] for k, r in enumerate(b.rails))


def _boxes_meet(lo: np.ndarray, hi: np.ndarray, pts: np.ndarray) -> bool:
    """Whether the box lo..hi meets the bounding box of ``pts``."""
    return bool(np.all(pts.min(axis=0) <= hi) and np.all(lo <= pts.max(axis=0)))


def _start_bars(jobs, local: _LocalTubes) -> Pending:
    """Saddle-cut bars, made on the workers while this process goes on (see _collect_bars)."""
    return parallel_map_async(_make_bar, jobs, context=local)


def _collect_bars(pending: Pending, omitted: list, narrowed: set) -> list[Part]:
    """The bars started by _start_bars. A bar that would meet its tube too flat, too short to
    be a bar, or that the kernel cannot make is left out and listed in ``omitted`` with why --
    never made badly, never dropped silently."""
    out = []
    for r in pending.result():
        if r[0] == "omit":
            omitted.append(r[1])
            continue
        out.append(r[1])
        if r[2]:
            narrowed.add(r[2])
    return out


def _tube_clashes(samples: Mapping[str, np.ndarray], sections: Mapping[str, tables.CHS]) -> list[str]:
    """Where two edge tubes' surfaces overlap (centrelines closer than the sum of the radii),
    or one tube comes back onto itself: each place once, with both tubes and the point. The
    tubes are still made -- whether to reroute, weld them together or accept the overlap is
    the designer's call -- but the report says where."""
    names = list(samples)
    reach = 2.0 * max(sec.radius for sec in sections.values())
    out = []
    for c in find_clashes([samples[n] for n in names], reach):
        a, b = names[c.a], names[c.b]
        need = sections[a].radius + sections[b].radius
        if c.distance >= need:
            continue
        where = f"at s={c.s_a:.0f} and s={c.s_b:.0f} mm" if a == b else f"at s={c.s_a:.0f} mm on {a}, {c.s_b:.0f} mm on {b}"
        out.append(f"tube-{a} and tube-{b} overlap: axes {c.distance:.0f} mm apart (< {need:.0f} mm) {where}, "
                   f"near {np.round(c.point_a, 0).tolist()}")
    return out


def _rails(samples: Mapping[str, np.ndarray], labels) -> list[Rail]:
    missing = [lb for lb in labels if lb not in samples]
    if missing:
        raise InputError(
            f"the grid needs one continuous curve per marker, but {', '.join(missing)} is split by open gaps; "
            "raise [clean] max_gap_s or choose a time range where the marker is seen"
        )
    return [Rail.from_points(lb, samples[lb]) for lb in labels]


#: candidate bands tried for the support points, widest first: tube-axis samples at most this
#: much above the lowest one (mm). The thesis sorted its points by height and kept the lowest;
#: the band is narrowed until one telescopic footing design reaches every support chosen
LOW_POINT_BANDS_MM = (200.0, 150.0, 100.0, 70.0, 50.0, 30.0, 15.0)


def _footings(project: Project, ground: GroundPath, rails: Mapping[str, np.ndarray], local: "_LocalTubes",
              sizes: Sizes, ground_z: float, cache: BuildCache):
    """Supports at the lowest points of the tube axes (``rails``: name -> samples), one per
    division of the path (thesis 4.2.3), all served by one telescopic footing design. A footing
    whose design, place and joined pieces of tube are as in an earlier build is reused."""
    count = project.footings.count
    flat = sorted((float(p[i, 2]), name, i) for name, p in rails.items() for i in range(len(p)))
    stations = ground.at((np.arange(count) + 0.5) / count * ground.length)
    edge = sizes.edge_lower
    failure = None
    for band in LOW_POINT_BANDS_MM:
        low = [item for item in flat if item[0] <= flat[0][0] + band]
        tree = cKDTree(np.array([rails[n][i, :2] for _, n, i in low]))
        chosen: list[tuple[str, int]] = []
        for st in stations:
            _, order = tree.query(st, k=len(low))
            for j in np.atleast_1d(order):
                _, name, i = low[int(j)]
                p = rails[name][i]
                if all(np.linalg.norm(rails[n][k] - p) >= FOOTING_MIN_SPACING_MM for n, k in chosen):
                    chosen.append((name, i))
                    break
        heights = [rails[n][i][2] - ground_z for n, i in chosen]
        try:
            design = FootingDesign.covering(heights, edge, name="footing")
            break
        except InputError as exc:
            failure = exc
    else:
        raise InputError(f"footings: {failure}")
    parts = []
    for k, (name, i) in enumerate(chosen, 1):
        p = rails[name][i]
        reach = design.ring_radius + max(s.radius for s in (sizes.edge_lower, sizes.edge_upper))
        # the ring is cut by the short pieces of tube around it (as the saddle cuts are): the
        # same surfaces inside the sphere, a far smaller boolean than with whole bent tubes
        pieces = [local.piece(n, p, 2.0 * reach) for n, pts in rails.items() if np.linalg.norm(pts - p, axis=1).min() <= reach]
        key = ("footing", k, design, tuple(map(float, p)), ground_z, tuple(local.key(q) for q in pieces))
        if key not in cache.store:
            joined = [local.envelope(q) for q in pieces]
            cache.store[key] = make_footing(design, tuple(p), ground_z, joined, id=f"footing-{k}")
        parts.extend(cache.store[key])
    return parts, design


def _surface(project: Project, ground: GroundPath, combined_points: np.ndarray, ground_z_top: float):
    s = project.surface
    defaults = {layer.key: layer for layer in default_layers()}
    thick = {"ewf": s.ewf_mm, "geotextile": s.geotextile_mm, "gravel": s.gravel_mm}
    layers = [SurfaceLayer(k, defaults[k].material if k in defaults else k, t) for k, t in thick.items()]
    return protective_surface(ground.samples(), combined_points, margin=s.margin_mm, layers=layers, ground_z=ground_z_top), layers


def build_climber(project: Project, *, cache: BuildCache | None = None, progress: Progress | None = None) -> ClimberBuild:
    cache = cache if cache is not None else BuildCache()
    progress = progress or Progress(enabled=False)
    # the parts stages run on worker processes: start them now, they import the kernel while
    # the motion and curve stages run here
    start_workers()
    mkey = motion_key(project)
    hit = mkey in cache.store
    motion = progress.stage("motion: load, clean, place", lambda: cache.get(mkey, lambda: motion_stage(project))[0], cached=hit)
    ckey = curve_key(project)
    hit = ckey in cache.store
    curves = progress.stage("curves: fit design curves", lambda: cache.get(ckey, lambda: curve_stage(project, motion))[0], cached=hit)
    st = project.structure
    sizes = sizes_for(st.edge_radius_mm, st.grip_diameter_mm)
    tubes, caps, centrelines = progress.stage(
        "parts: edge tubes and caps", lambda: _tube_parts(curves, sizes, project.curves.bend_tol_mm, cache, ckey))
    omitted: list[str] = []
    narrowed: set[str] = set()
    local = _LocalTubes(centrelines, {name: _edge_section(sizes, name) for name in centrelines})
    samples = local.axes

    def grids():
        g_lo = ladder_grid("grid-lower", _rails(samples, GRID_LOWER), m=st.grid_m, n=st.grid_n, body="lower")
        g_up = ladder_grid("grid-upper", _rails(samples, GRID_UPPER), m=st.grid_m, n=st.grid_n, body="upper")
        s_lo = supports("support-lower", _rails(samples, SUPPORT_LOWER), divisions=st.support_divisions, body="lower")
        s_up = supports("support-upper", _rails(samples, SUPPORT_UPPER), divisions=st.support_divisions, body="upper")
        jobs = ([(b, sizes.grid_lower, "grid_bar", True) for b in g_lo.bars]
                + [(b, sizes.grid_upper, "grid_bar", True) for b in g_up.bars]
                + [(b, sizes.bar_lower, "vertical_bar", False) for b in s_lo]
                + [(b, sizes.bar_upper, "vertical_bar", False) for b in s_up])
        ropes = [Part(r.id, "rope", MATERIAL_ROPE, None, None, None,
                      {"length_mm": r.length, "rope_rings": len(r.points)}) for g in (g_lo, g_up) for r in g.ropes]
        return _start_bars(jobs, local), ropes
    # the bars (most of the kernel work after the tubes) are cut on the workers while this
    # process checks the clearances and makes the footings and the surface
    pending, ropes = progress.stage("parts: grids, supports, ropes (bars sent to the workers)", grids)
    try:
        clashes = progress.stage("check: clearance between edge tubes", lambda: _tube_clashes(samples, local.sections))
        depth = project.surface.ewf_mm + project.surface.geotextile_mm + project.surface.gravel_mm
        ground = motion.choreography.path
        footings, fdesign = progress.stage(
            "parts: footings", lambda: _footings(project, ground, samples, local, sizes, -depth, cache))
        combined = motion.choreography.combined
        pts = np.concatenate(list(samples.values()) + [combined.positions[combined.valid]])
        surface, layers = progress.stage("parts: protective surface", lambda: _surface(project, ground, pts, 0.0))
        progress.stage("check: every solid valid (all but the bars)",
                       lambda: check_parts_valid(tubes + caps + footings + [surface]))
        bars = progress.stage("parts: bars, saddle-cut and drilled (waiting for the workers)",
                              lambda: _collect_bars(pending, omitted, narrowed))
    except BaseException:
        pending.cancel()  # a failed build does not keep the workers busy
        raise
    model = Model(
        project.name,
        tuple(tubes + caps + bars + ropes + footings + [surface]),
        {
            "recordings": ", ".join(motion.recordings),
            "mode": project.path_spec.mode,
            "edge_radius_mm": st.edge_radius_mm,
            "edge_lower": sizes.edge_lower.name,
            "edge_upper": sizes.edge_upper.name,
            "footing_height_range_mm": "%.0f-%.0f" % fdesign.height_range(),
            "notes": " | ".join(sizes.notes + tuple(sorted(narrowed))),
            "omitted_bars": len(omitted),
            "omitted": " | ".join(omitted),
            "tube_clashes": len(clashes),
            "clashes": " | ".join(clashes),
        },
    )
    progress.stage("check: every solid valid (the bars)", lambda: check_parts_valid(bars))
    return ClimberBuild(project, model, curves, centrelines, motion, sizes, tuple(omitted), tuple(clashes),
                        dict(progress.times))
