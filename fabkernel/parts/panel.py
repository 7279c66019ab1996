"""Climbing panels: recycled-plastic sheets between the bent tubes of a symmetric pair of limbs
(thesis 4.2.3-4.2.4), laser-cut flat, drilled along both long edges and bent onto the frame.

A pair's sheet follows the developable strip between the two *bent* centrelines
(:func:`fabkernel.forms.developable.developable_strip`), so the flat pattern is the strip's
development, exactly. All cutting is done in the development, where it is a plane problem:

- the strip is cut at rulings into panels, at every second line of the climbing grids (thesis:
  1 panel across, half the grid's vertical subdivisions along); a panel larger than the sheet
  is halved at a ruling until it fits;
- each long edge is offset inward by the radius of its tube plus a fitting gap (the strip runs
  on the tube axes), each joint between panels by half the joint gap;
- a stretch where the rails come so close that less than the minimum width is left has no
  panel (a located finding), nor has one whose holes could not be drilled;
- fixing holes along both long edges at a pitch and an edge distance.

The outline and holes are then carried onto the strip (triangle by triangle: an isometry), and
the panel is made as a solid of the sheet thickness centred on the strip, with drilled holes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import tables
from ..errors import GeometryError, InputError
from ..findings import Finding
from ..forms.developable import Strip

#: sides of the polygon a drilled hole is made of in the solid: within 0.11 mm of the circle
#: for holes up to 22 mm (the flat pattern and the DXF keep true circles)
HOLE_SIDES = 16

__all__ = ["PanelRules", "Panel", "panels_between", "panel_solid", "SheetMaterial"]


@dataclass(frozen=True)
class PanelRules:
    """The project's panel figures (``[panels]``; ranges in tables/parameter_ranges.csv)."""

    fitting_gap_mm: float = 5.0
    joint_gap_mm: float = 5.0
    hole_diameter_mm: float = 11.0
    hole_pitch_mm: float = 300.0
    edge_distance_mm: float = 30.0
    min_width_mm: float = 150.0


@dataclass(frozen=True)
class SheetMaterial:
    id: str
    name: str
    thickness_mm: float
    density_kg_m3: float
    min_cold_bend_x_t: float
    source: str

    @property
    def min_cold_bend_mm(self) -> float:
        return self.thickness_mm * self.min_cold_bend_x_t


@dataclass(frozen=True)
class Panel:
    """One panel: its flat pattern in the strip's development frame, and what it measures."""

    id: str
    pair: tuple[str, str]
    strip: Strip = field(repr=False)
    outline: np.ndarray  # (N,2) closed ring of the development, counter-clockwise, no repeat
    holes: np.ndarray  # (H,2) hole centres in the development
    hole_diameter_mm: float
    rulings: tuple[int, int]  # ruling indices of the strip it spans
    twist_deg: float  # largest twist between the normals at the ends of its rulings
    twist_at: tuple[float, float, float]
    gaussian_range: tuple[float, float]  # 1/m^2
    bend_radius_mm: float  # tightest bend of the sheet across its rulings
    bend_at: tuple[float, float, float]
    bend_lines: tuple[tuple[tuple[float, float], tuple[float, float]], ...]  # where it folds (BEND_LINE_DEG)

    def holes3(self) -> np.ndarray:
        return self.strip.to_3d(self.holes) if len(self.holes) else np.zeros((0, 3))

    def area_mm2(self) -> float:
        from shapely.geometry import Polygon

        r = self.hole_diameter_mm / 2.0
        return float(Polygon(self.outline).area) - len(self.holes) * math.pi * r * r


def sheet_material(material_id: str) -> SheetMaterial:
    rows = tables.sheet_materials()
    if material_id not in rows:
        raise InputError(f"[panels] material = {material_id!r} is not in tables/sheet_materials.csv; "
                         f"choose one of {', '.join(sorted(rows))}")
    r = rows[material_id]
    return SheetMaterial(material_id, r["name"], float(r["thickness_mm"]), float(r["density_kg_m3"]),
                         float(r["min_cold_bend_x_t"]), r["source"])


# --- cutting the development ----------------------------------------------------------------


def _usable_width(strip: Strip, ra: float, rb: float) -> np.ndarray:
    """Per ruling, the sheet left across it once both edges are offset by ``ra``/``rb`` from the
    rails (measured across the rail, in the strip's plane)."""
    i, j = strip.path[:, 0], strip.path[:, 1]
    d = strip.b[j] - strip.a[i]
    length = np.linalg.norm(d, axis=1)
    du = d / np.maximum(length, 1e-9)[:, None]
    sin_a = np.linalg.norm(np.cross(strip.ta[i], du), axis=1)
    sin_b = np.linalg.norm(np.cross(strip.tb[j], du), axis=1)
    return length - ra / np.maximum(sin_a, 1e-3) - rb / np.maximum(sin_b, 1e-3)


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] ruling index ranges where ``ok`` holds, each at least two rulings."""
    out, start = [], None
    for k, flag in enumerate(list(ok) + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            if k - 1 > start:
                out.append((start, k - 1))
            start = None
    return out


def _piece_polygon(strip: Strip, k0: int, k1: int):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    t2 = strip.triangles2()[k0:k1]
    return unary_union([Polygon(t) for t in t2]).buffer(0)


def _ruling_line(strip: Strip, k: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = strip.path[k]
    return strip.a2[i], strip.b2[j]


def _halfplane(p: np.ndarray, q: np.ndarray, shift: float, forward: bool, size: float):
    """The half of the plane ahead of (``forward``) or behind the line p->q moved ``shift`` that way."""
    from shapely.geometry import Polygon

    e = (q - p) / max(np.linalg.norm(q - p), 1e-9)
    right = np.array([e[1], -e[0]])  # the strip advances to the right of its rulings
    side = right if forward else -right
    p0, q0 = p - size * e + shift * side, q + size * e + shift * side
    return Polygon([p0, q0, q0 + size * side, p0 + size * side])


def _rail_lines(strip: Strip, k0: int, k1: int):
    from shapely.geometry import LineString

    i0, i1 = strip.path[max(k0 - 3, 0), 0], strip.path[min(k1 + 3, len(strip.path) - 1), 0]
    j0, j1 = strip.path[max(k0 - 3, 0), 1], strip.path[min(k1 + 3, len(strip.path) - 1), 1]
    la = strip.a2[i0:i1 + 1] if i1 > i0 else strip.a2[[i0, i0]] + [[0, 0], [1e-3, 0]]
    lb = strip.b2[j0:j1 + 1] if j1 > j0 else strip.b2[[j0, j0]] + [[0, 0], [1e-3, 0]]
    return LineString(la), LineString(lb)


def _region(strip: Strip, k0: int, k1: int, ra: float, rb: float, rules: PanelRules, first: bool, last: bool):
    piece = _piece_polygon(strip, k0, k1)
    la, lb = _rail_lines(strip, k0, k1)
    region = piece.difference(la.buffer(ra, quad_segs=32)).difference(lb.buffer(rb, quad_segs=32))
    size = 1e5
    p0, q0 = _ruling_line(strip, k0)
    p1, q1 = _ruling_line(strip, k1)
    end0 = rules.fitting_gap_mm if first else rules.joint_gap_mm / 2.0
    end1 = rules.fitting_gap_mm if last else rules.joint_gap_mm / 2.0
    region = region.intersection(_halfplane(p0, q0, end0, True, size)).intersection(_halfplane(p1, q1, end1, False, size))
    return region, la, lb


def _largest(geom):
    if geom.is_empty:
        return None
    if geom.geom_type == "Polygon":
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if g.geom_type == "Polygon"]
    return max(polys, key=lambda g: g.area) if polys else None


def _hole_row(region, rail, offset: float, rules: PanelRules) -> list[np.ndarray]:
    """Holes along one long edge: on the line ``offset`` from the rail inside the region, at
    ``edge_distance`` from every edge, evenly at most the pitch apart."""
    from shapely.geometry import LineString

    inner = region.buffer(-rules.edge_distance_mm, quad_segs=16)
    if inner.is_empty:
        return []
    line = rail.buffer(offset + rules.edge_distance_mm, quad_segs=32).exterior.intersection(inner.buffer(1e-6))
    parts = [g for g in getattr(line, "geoms", [line]) if isinstance(g, LineString) and not g.is_empty]
    if not parts:
        return []
    row = max(parts, key=lambda g: g.length)
    n = max(1, int(math.ceil(row.length / rules.hole_pitch_mm)))
    return [np.asarray(row.interpolate(f, normalized=True).coords[0]) for f in np.linspace(0.0, 1.0, n + 1)]


def _tightest_bend(strip: Strip, k0: int, k1: int, window_mm: float = 150.0):
    ang, w, mid = strip.folds()  # fold k is across ruling k + 1
    lo, hi = max(k0, 0), max(min(k1 - 1, len(ang)), 0)
    if hi <= lo:
        return math.inf, tuple(strip.a[strip.path[k0, 0]])
    a, ww, m = ang[lo:hi], w[lo:hi], mid[lo:hi]
    best, at = math.inf, m[0]
    for s in range(len(a)):
        acc_w, acc_a = 0.0, 0.0
        for e in range(s, len(a)):
            acc_w += ww[e]
            acc_a += math.radians(a[e])
            if acc_w >= window_mm:
                break
        if abs(acc_a) > 1e-9:
            r = max(acc_w, 1e-6) / abs(acc_a)
            if r < best:
                best, at = r, m[s]
    return best, tuple(float(c) for c in at)


def _split_to_fit(strip: Strip, k0: int, k1: int, fits) -> list[tuple[int, int]]:
    if fits(k0, k1) or k1 - k0 < 3:
        return [(k0, k1)]
    mid = (k0 + k1) // 2
    return _split_to_fit(strip, k0, mid, fits) + _split_to_fit(strip, mid, k1, fits)


def panels_between(pair: tuple[str, str], strip: Strip, radii: tuple[float, float], *, joints_at: np.ndarray,
                   rules: PanelRules, sheet_size: tuple[float, float], min_cold_bend_mm: float):
    """The panels of one pair of rails and the findings their making raised.

    ``joints_at`` are arc fractions of rail A where panels meet (every second grid line);
    ``sheet_size`` the usable (width, length) of a sheet, margin taken off."""
    from shapely.geometry import Point
    from shapely.geometry.polygon import orient

    ra, rb = radii[0] + rules.fitting_gap_mm, radii[1] + rules.fitting_gap_mm
    notes: list[Finding] = []
    tag = f"panel-{pair[0]}-{pair[1]}"
    width = _usable_width(strip, ra, rb)
    ok = width >= rules.min_width_mm
    k = 0
    while k < len(ok):  # the stretches left without a panel, each reported once at its narrowest
        if ok[k]:
            k += 1
            continue
        e = k
        while e + 1 < len(ok) and not ok[e + 1]:
            e += 1
        worst = k + int(np.argmin(width[k:e + 1]))
        i, j = strip.path[worst]
        notes.append(Finding.of("panel.rails_close", measured=max(float(width[worst]), 0.0), limit=rules.min_width_mm,
                                parts=(tag,), location=tuple(0.5 * (strip.a[i] + strip.b[j])),
                                advice=f"the tubes {pair[0]} and {pair[1]} come so close here that less than "
                                       f"[panels] min_width_mm is left between their offset edges: no panel over "
                                       f"{e - k + 1} rulings"))
        k = e + 1
    # panel joints: the rulings nearest to the joint fractions along rail A
    frac = strip.sa[strip.path[:, 0]] / max(strip.sa[-1], 1e-9)
    cuts = sorted({int(np.argmin(np.abs(frac - u))) for u in joints_at})
    from shapely import minimum_rotated_rectangle

    def box(k0, k1):
        region, _, _ = _region(strip, k0, k1, ra, rb, rules, k0 == 0, k1 == len(strip.path) - 1)
        if region.is_empty:
            return 0.0, 0.0
        rect = np.asarray(minimum_rotated_rectangle(region).exterior.coords)[:4]
        sides = sorted([float(np.linalg.norm(rect[1] - rect[0])), float(np.linalg.norm(rect[2] - rect[1]))])
        return sides[0], sides[1]

    def fits(k0, k1):
        w, length = box(k0, k1)
        return w <= sheet_size[0] and length <= sheet_size[1]

    panels: list[Panel] = []
    for r0, r1 in _runs(ok):
        bounds = [r0] + [c for c in cuts if r0 < c < r1] + [r1]
        for b0, b1 in zip(bounds[:-1], bounds[1:]):
            pieces = _split_to_fit(strip, b0, b1, fits)
            if len(pieces) > 1:
                at = [tuple(0.5 * (strip.a[strip.path[p[0], 0]] + strip.b[strip.path[p[0], 1]])) for p in pieces[1:]]
                notes.append(Finding.of("panel.split", measured=box(b0, b1)[1], limit=sheet_size[1], parts=(tag,), location=at[0],
                                        advice=f"longer than the sheet: cut into {len(pieces)} panels at "
                                               + ", ".join("(" + ", ".join(f"{c:.0f}" for c in p) + ")" for p in at) + " mm"))
            for p0, p1 in pieces:
                pid = f"{tag}-{len(panels) + 1:02d}"
                region, la, lb = _region(strip, p0, p1, ra, rb, rules, p0 == 0, p1 == len(strip.path) - 1)
                poly = _largest(region)
                if poly is None or poly.area < rules.min_width_mm ** 2:
                    i, j = strip.path[(p0 + p1) // 2]
                    notes.append(Finding.of("panel.rails_close", measured=0.0 if poly is None else poly.area ** 0.5,
                                            limit=rules.min_width_mm, parts=(pid,), location=tuple(0.5 * (strip.a[i] + strip.b[j])),
                                            advice="nothing of the sheet is left between the offset edges and joints here: no panel"))
                    continue
                poly = orient(poly.simplify(0.01), 1.0)
                if len(poly.interiors):
                    poly = orient(type(poly)(poly.exterior), 1.0)
                holes = []
                for rail, off in ((la, ra), (lb, rb)):
                    for h in _hole_row(poly, rail, off, rules):
                        inside = poly.buffer(-rules.hole_diameter_mm / 2.0 - 1.0).contains(Point(h))
                        if not inside:
                            notes.append(Finding.of("panel.hole_outside", measured=float(poly.exterior.distance(Point(h))),
                                                    limit=rules.hole_diameter_mm / 2.0 + 1.0, parts=(pid,),
                                                    location=tuple(strip.to_3d(h)[0]) if strip.locate(h)[0][0] >= 0 else None,
                                                    advice="a fixing hole would cut the edge: left out"))
                            continue
                        holes.append(h)
                holes_arr = np.asarray(holes, float).reshape(-1, 2)
                sel = strip.twist[p0:p1 + 1]
                kk = p0 + int(np.argmax(sel))
                i, j = strip.path[kk]
                gk = strip.gaussian_curvature(rulings=(p0, p1))
                bend_r, bend_at = _tightest_bend(strip, p0, p1)
                ang, _, _ = strip.folds()
                lines = []  # where the sheet folds by more than BEND_LINE_DEG, one line per BEND_LINE_SPACING_MM
                for f in range(max(p0, 0), min(p1 - 1, len(ang))):
                    if abs(ang[f]) > BEND_LINE_DEG:
                        seg = _clip_ruling(poly, strip, f + 1)
                        if seg is not None and (not lines or _apart(lines[-1], seg) >= BEND_LINE_SPACING_MM):
                            lines.append(seg)
                panels.append(Panel(pid, pair, strip, np.asarray(poly.exterior.coords)[:-1], holes_arr,
                                    rules.hole_diameter_mm, (p0, p1), float(sel.max()),
                                    tuple(float(c) for c in 0.5 * (strip.a[i] + strip.b[j])),
                                    (float(gk.min()), float(gk.max())) if len(gk) else (0.0, 0.0),
                                    bend_r, bend_at, tuple(lines)))
    return panels, notes


#: bend lines are engraved where the sheet folds by more than this across a ruling, at most
#: one per this much of its length (a fan of rulings around a bend is one bend zone)
BEND_LINE_DEG = 1.0
BEND_LINE_SPACING_MM = 50.0


def _apart(a, b) -> float:
    return float(np.linalg.norm(0.5 * (np.asarray(a[0]) + np.asarray(a[1])) - 0.5 * (np.asarray(b[0]) + np.asarray(b[1]))))


def _clip_ruling(poly, strip: Strip, k: int):
    from shapely.geometry import LineString

    p, q = _ruling_line(strip, k)
    seg = LineString([p, q]).intersection(poly)
    if seg.is_empty or seg.geom_type != "LineString":
        return None
    c = np.asarray(seg.coords)
    return (tuple(c[0]), tuple(c[-1]))


def panel_findings(panel: Panel, material: SheetMaterial) -> list[Finding]:
    """Twist and bend of one panel against the sheet: above 1 deg of twist or bent tighter than
    the material's cold-bend radius it is thermoformed; above 5 deg it cannot be made."""
    out = []
    fail_at = tables.rule_limit("panel.twist")
    if panel.twist_deg > fail_at:
        out.append(Finding.of("panel.twist", measured=panel.twist_deg, parts=(panel.id,), location=panel.twist_at,
                              advice="the sheet would twist more than a thermoformed sheet takes between its tubes; "
                                     "move the tubes or the time range, or split the panel here"))
    elif panel.twist_deg > tables.rule_limit("panel.twist_thermoform"):
        out.append(Finding.of("panel.twist_thermoform", measured=panel.twist_deg, parts=(panel.id,), location=panel.twist_at,
                              advice="thermoform: the sheet twists between its tubes more than it takes cold"))
    if panel.bend_radius_mm < material.min_cold_bend_mm:
        out.append(Finding.of("panel.bend_thermoform", measured=panel.bend_radius_mm, limit=material.min_cold_bend_mm,
                              parts=(panel.id,), location=panel.bend_at,
                              advice=f"thermoform: bent tighter than {material.min_cold_bend_x_t:g} x the "
                                     f"{material.thickness_mm:g} mm sheet takes cold"))
    return out


# --- the solid ------------------------------------------------------------------------------


def _mesh(panel: Panel, holes: bool):
    """Triangles of the panel's outline (and its holes as polygons, if ``holes``) on the strip:
    (vertices 2D, vertices 3D, normals, tris)."""
    import shapely
    from shapely.geometry import Polygon

    strip = panel.strip
    r = panel.hole_diameter_mm / 2.0
    ring = np.linspace(0.0, 2.0 * math.pi, HOLE_SIDES, endpoint=False)
    circle = np.stack([np.cos(ring), np.sin(ring)], axis=1) * r
    poly = Polygon(panel.outline, holes=[c + circle for c in panel.holes] if holes else None)
    tri2 = strip.triangles2()
    normals = strip.normals()
    keys: dict[tuple[float, float], int] = {}
    v2: list[tuple[float, float]] = []
    owner: list[set[int]] = []
    tris = []

    def vid(p, t):
        key = (round(p[0], 5), round(p[1], 5))
        k = keys.get(key)
        if k is None:
            k = keys[key] = len(v2)
            v2.append((float(p[0]), float(p[1])))
            owner.append(set())
        owner[k].add(t)
        return k

    k0, k1 = panel.rulings
    for t in range(k0, k1):
        piece = Polygon(tri2[t]).intersection(poly)
        if piece.is_empty or piece.area < 1e-6:
            continue
        for tri in shapely.constrained_delaunay_triangles(piece).geoms:
            c = np.asarray(tri.exterior.coords)[:3]
            if abs(Polygon(c).area) < 1e-8:
                continue
            ids = [vid(p, t) for p in c]
            e1, e2 = c[1] - c[0], c[2] - c[0]
            if e1[0] * e2[1] - e1[1] * e2[0] > 0:  # the strip's triangles run clockwise
                ids = [ids[0], ids[2], ids[1]]
            tris.append(ids)
    v2a = np.asarray(v2)
    # a vertex on a ruling takes the normal halfway between the triangles on both sides
    idx, _ = strip.locate(v2a)
    v3 = strip.to_3d(v2a)
    for n_i, o in enumerate(owner):  # neighbours that share the vertex without owning a piece of it
        t = int(idx[n_i])
        if t >= 0:
            o.add(t)
    nv = np.array([normals[sorted(o)].mean(axis=0) for o in owner])
    cos_half = np.linalg.norm(nv, axis=1)
    nv = nv / np.maximum(cos_half, 1e-9)[:, None] / np.maximum(cos_half, 1e-9)[:, None]
    return v2a, v3, nv, np.asarray(tris, int)


def _face(points):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
    from OCP.gp import gp_Pnt

    poly = BRepBuilderAPI_MakePolygon()
    for p in points:
        poly.Add(gp_Pnt(*map(float, p)))
    poly.Close()
    return BRepBuilderAPI_MakeFace(poly.Wire(), True).Face()


def _sewn(panel: Panel, thickness: float, holes: bool):
    """The sheet as a solid of plane faces: the strip's triangles (with the holes as polygons,
    if ``holes``) offset half the thickness to either side, closed along the cut edges; plane
    neighbours merged into one face."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.ShapeFix import ShapeFix_Solid
    from OCP.ShapeUpgrade import ShapeUpgrade_UnifySameDomain
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    _, v3, nv, tris = _mesh(panel, holes)
    h = thickness / 2.0
    top, bot = v3 + h * nv, v3 - h * nv
    sew = BRepBuilderAPI_Sewing(1e-4)
    count: dict[tuple[int, int], int] = {}
    for a, b, c in tris:
        sew.Add(_face([top[a], top[b], top[c]]))
        sew.Add(_face([bot[a], bot[c], bot[b]]))
        for e in ((a, b), (b, c), (c, a)):
            key = (min(e), max(e))
            count[key] = count.get(key, 0) + 1
    directed = {(a, b) for t in tris for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    for a, b in directed:
        if count[(min(a, b), max(a, b))] == 1:  # a boundary edge: the sheet's cut edge
            sew.Add(_face([top[b], top[a], bot[a]]))
            sew.Add(_face([top[b], bot[a], bot[b]]))
    sew.Perform()
    exp = TopExp_Explorer(sew.SewedShape(), TopAbs_SHELL)
    if not exp.More():
        raise GeometryError(f"panel {panel.id}: its faces do not close into a shell")
    fix = ShapeFix_Solid(BRepBuilderAPI_MakeSolid(TopoDS.Shell_s(exp.Current())).Solid())
    fix.Perform()
    unify = ShapeUpgrade_UnifySameDomain(fix.Solid(), True, True, False)
    unify.SetLinearTolerance(1e-6)
    unify.SetAngularTolerance(1e-9)
    unify.Build()
    shape = unify.Shape()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return shape.Reversed() if props.Mass() < 0 else shape  # the faces came out facing in


def _drilled(shape, panel: Panel, thickness: float):
    """``shape`` with a cylindrical hole at each of the panel's holes, square to the sheet; None
    when OCC's cut is not a valid solid."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.TopTools import TopTools_ListOfShape
    from OCP.TopoDS import TopoDS_Compound
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    comp, builder = TopoDS_Compound(), BRep_Builder()
    builder.MakeCompound(comp)
    for c, n in zip(panel.holes3(), panel.strip.normal_at(panel.holes)):
        axis = gp_Ax2(gp_Pnt(*map(float, c - 2.0 * thickness * n)), gp_Dir(*map(float, n)))
        builder.Add(comp, BRepPrimAPI_MakeCylinder(axis, panel.hole_diameter_mm / 2.0, 4.0 * thickness).Shape())
    args, tools = TopTools_ListOfShape(), TopTools_ListOfShape()
    args.Append(shape)
    tools.Append(comp)
    cut = BRepAlgoAPI_Cut()
    cut.SetArguments(args)
    cut.SetTools(tools)
    cut.Build()
    return cut.Shape() if cut.IsDone() and _valid(cut.Shape()) else None


def panel_solid(panel: Panel, thickness: float):
    """The panel as a build123d Solid of ``thickness`` centred on its strip, drilled: plane
    faces (the strip is a chain of plane triangles) and a cylinder per hole. Where OCC cannot
    drill the faceted sheet validly, the holes are cut in the development instead, as
    polygons of :data:`HOLE_SIDES` sides, before the sheet is carried onto the strip."""
    sheet = _sewn(panel, thickness, holes=False)
    if not len(panel.holes):
        return _one_solid(sheet, panel.id)
    drilled = _drilled(sheet, panel, thickness)
    return _one_solid(drilled if drilled is not None else _sewn(panel, thickness, holes=True), panel.id)


def _valid(shape) -> bool:
    from OCP.BRepCheck import BRepCheck_Analyzer

    return BRepCheck_Analyzer(shape).IsValid()


def _one_solid(shape, pid: str):
    from build123d import Solid
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    exp = TopExp_Explorer(shape, TopAbs_SOLID)
    solids = []
    while exp.More():
        solids.append(TopoDS.Solid_s(exp.Current()))
        exp.Next()
    if len(solids) != 1:
        raise GeometryError(f"panel {pid}: the sheet came out as {len(solids)} solids, not one")
    return Solid(solids[0])
