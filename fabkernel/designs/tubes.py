"""The edge-tube stage a design shares: design curves -> bent centrelines (on the workers) ->
crossings resolved by rule (here, all tubes at once) -> pieces cut at nodes and to stock, swept,
coped and spliced (on the workers) -> Parts, joints and findings.

Each step is memoised in the BuildCache by exactly what it depends on: a bend by its design
curve, section and bending tolerance; the resolution by all the bends and the crossing rules; a
sweep by its moved centreline, section, stock and node cuts. A rebuild that changes nothing of
a tube reuses its solids.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

from .. import tables
from ..curves import design_points, measure_deviation
from ..curves.crossings import Resolution, point_at, resolve_crossings, sub_centreline
from ..findings import Finding
from ..parallel import Workers
from ..parts.edge_tube import EdgeTubes, NodeCut, bend_job, edge_tube_parts, split_sweep
from ..parts.node import touch_window_mm
from .stages import BuildCache

__all__ = ["CrossingsSpec", "TubeStage", "tube_stage"]


@dataclass(frozen=True)
class CrossingsSpec:
    #: how tubes that cross are resolved: auto (moved apart within limit_mm, else welded as a
    #: node), separate (moved apart only) or join (welded only)
    rule: str = "auto"
    #: clear gap between tubes that pass each other; EN 1176-1 finger entrapment covers openings
    #: of 8-25 mm and head entrapment 89-230 mm, so the gap stays between them
    gap_mm: float = 30.0
    #: no bent tube moves farther than this (mm) from the line the bender fitted; the bending
    #: tolerance is what the shop already accepts between the tube and its design curve
    limit_mm: float = 40.0
    #: a push fades to nothing over this length of tube beyond the bends on both sides of it
    fade_mm: float = 1500.0


@dataclass
class TubeStage:
    edges: EdgeTubes
    resolution: Resolution
    centrelines: dict  # name -> resolved whole centreline
    findings: list
    #: (thin, thick, point, reach) of every node: where the thin tube runs into the thick on purpose
    nodes: list
    #: how far every tube was raised after the moves to keep the ground clearance (mm)
    rise: float = 0.0


def _node_cuts(res: Resolution, radii: Mapping[str, float]):
    """Per thin tube, its NodeCuts (the thick tube's stretch the cope is cut with), and the
    places the overlap check excuses."""
    cuts: dict[str, list[NodeCut]] = {}
    places = []
    for n in res.nodes:
        thick = res.centrelines[n.thick]
        half = touch_window_mm(thick, n.s_thick, res.centrelines[n.thin], n.s_thin, radii[n.thick] + radii[n.thin]) + radii[n.thick]
        if n.thin == n.thick:  # a tube on itself: the rod stops short of the branch it cuts
            half = min(half, 0.45 * abs(n.s_thin - n.s_thick))
        rod = sub_centreline(thick, n.s_thick - half, n.s_thick + half)
        s, upto = n.span if n.span is not None else (n.s_thin, None)
        cuts.setdefault(n.thin, []).append(NodeCut(s, n.thick, rod, radii[n.thick], n.point, upto))
        places.append((n.thin, n.thick, n.point, half + radii[n.thin]))
    return cuts, places


def _findings(res: Resolution, spec: CrossingsSpec, centrelines, bend_tol: float) -> list[Finding]:
    out = []
    # a smaller hold than the limit was taken where it resolved more (curves.crossings.resolve_crossings)
    held = (f" (every move was held within {res.held_mm:.0f} mm, which resolved more crossings than moves up to the "
            f"limit of {spec.limit_mm:g} mm did)" if res.held_mm < spec.limit_mm else "")
    for s in res.separated:
        c = s.crossing
        out.append(Finding.of("crossing.separated", measured=s.distance_after, limit=c.need,
                              parts=(f"tube-{c.a}",) if c.a == c.b else (f"tube-{c.a}", f"tube-{c.b}"), location=c.point_a,
                              advice=f"the axes were {c.distance:.0f} mm apart; moved apart to {s.distance_after:.0f} mm "
                                     f"(radii plus the {spec.gap_mm:g} mm gap: {c.need:.0f} mm)"))
    for n in res.nodes:
        how = (f"(pulled {n.pull_mm:.0f} mm to seat)" if n.span is None else
               f"(too flat to weld as they lay: its ends are bent to meet it at {n.angle_deg:.0f} degrees, moving it up to "
               f"{n.pull_mm:.0f} mm, and {n.span[1] - n.span[0]:.0f} mm of it inside tube-{n.thick} is left out)")
        out.append(Finding.of("crossing.joined", measured=n.pull_mm, limit=spec.limit_mm,
                              parts=(f"tube-{n.thin}", f"tube-{n.thick}"), location=n.point,
                              advice=f"tube-{n.thin} is cut here and both ends saddle-welded onto tube-{n.thick} {how}"))
    for c, why in res.unresolved:
        out.append(Finding.of("crossing.unresolved", measured=c.distance, limit=c.need,
                              parts=(f"tube-{c.a}",) if c.a == c.b else (f"tube-{c.a}", f"tube-{c.b}"), location=c.point_a,
                              advice=f"{why}{held}; raise [crossings] limit_mm, change the rule, or move the path"))
    for name, moved in sorted(res.moved_mm.items()):
        dev = centrelines[name].deviation
        out.append(Finding.of("tube.moved", measured=moved, limit=spec.limit_mm, parts=(f"tube-{name}",),
                              advice=f"the bent line moved up to {moved:.0f} mm to clear its crossings; the tube lies "
                                     f"up to {dev.max:.0f} mm from its design curve (bending tolerance {bend_tol:g} mm){held}"))
    return out


def tube_stage(curves, sections: Mapping[str, tables.CHS], *, bend_tol: float, stock: float, spec: CrossingsSpec,
               cache: BuildCache, key, workers: Workers, clearance=None, landings=None) -> TubeStage:
    """Edge tubes from the design curves ``curves`` (name -> DesignCurve). ``key`` names the
    curves in the cache. ``clearance`` = (z of the surfacing top, clear height): when a move
    brought a tube lower than that, every tube is raised together by the shortfall (the
    finding ``ground.lift`` reports the whole lift). ``landings``: tube name -> the arc fractions
    where bars will land on it; no cut to stock goes within two ODs of them."""
    bends = {name: ("bend", key, name, sections[name].name, bend_tol, tables.rule_limit("bend.min_angle")) for name in curves}
    todo = sorted((n for n in curves if bends[n] not in cache.store), key=lambda n: -curves[n].edge.length)
    for name, cl in zip(todo, workers.map(bend_job, [(n, curves[n].edge, sections[n], bend_tol) for n in todo])):
        cache.store[bends[name]] = cl
    bent = {name: cache.store[bends[name]] for name in curves}
    radii = {name: sections[name].radius for name in curves}
    rkey = ("crossings", tuple(bends[n] for n in curves), spec)
    res = cache.get(rkey, lambda: resolve_crossings(bent, radii, gap=spec.gap_mm, limit_mm=spec.limit_mm,
                                                      rule=spec.rule, fade_mm=spec.fade_mm, min_angle_deg=tables.rule_limit("bar.min_angle"),
                                                      map_fn=workers.map, batch=workers.n))[0]
    cls = dict(res.centrelines)
    for name in res.moved_mm:  # a moved tube's deviation from its design curve, measured again
        cls[name] = dataclasses.replace(cls[name], deviation=measure_deviation(design_points(curves[name].edge), cls[name]))
    rise = 0.0
    if clearance is not None:
        top, clear = clearance
        low = min(float(cl.sample()[:, 2].min()) - radii[n] for n, cl in cls.items())
        rise = max(0.0, top + clear - low)
        if rise:
            cls = {n: dataclasses.replace(cl.with_ips(cl.ips + [0.0, 0.0, rise]), deviation=cl.deviation) for n, cl in cls.items()}
    res = dataclasses.replace(res, centrelines=cls, nodes=tuple(
        dataclasses.replace(n, point=tuple(map(float, point_at(cls[n.thin], n.s_thin)[0]))) for n in res.nodes))
    cuts, places = _node_cuts(res, radii)
    avoid = {n: tuple((u * cls[n].length - 2 * sections[n].od, u * cls[n].length + 2 * sections[n].od)
                      for u in (landings or {}).get(n, ())) for n in curves}
    jobs = {n: (n, cls[n], sections[n], stock, tuple(sorted(cuts.get(n, ()), key=lambda c: c.s)), avoid[n]) for n in curves}
    keys = {n: ("sweep", n, cls[n].digest, sections[n].name, stock,
                tuple((c.s, c.thick, c.rod.digest, c.radius) for c in jobs[n][4]), avoid[n]) for n in curves}
    todo = sorted((n for n in curves if keys[n] not in cache.store), key=lambda n: -cls[n].length)
    for name, result in zip(todo, workers.map(split_sweep, [jobs[n] for n in todo])):
        cache.store[keys[name]] = result
    edges = edge_tube_parts({n: cache.store[keys[n]] for n in curves}, sections)
    return TubeStage(edges, res, cls, _findings(res, spec, cls, bend_tol), places, rise)
