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
- fixing holes along both long edges at a pitch and an edge distance, none nearer another than
  the edge distance plus a radius (where the rows run close, a hole slides along its row).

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

    #: between a sheet's long edge and its tube's outside
    fitting_gap_mm: float = 5.0
    #: between two panels end to end
    joint_gap_mm: float = 5.0
    #: fixing holes along both long edges into the fins on the tubes
    hole_diameter_mm: float = 11.0
    hole_pitch_mm: float = 300.0
    edge_distance_mm: float = 30.0
    #: a stretch where less is left between the offset edges has no panel (two rows of fixings
    #: at the edge distance need at least twice it)
    min_width_mm: float = 80.0

    @property
    def hole_spacing_mm(self) -> float:
        """The least distance between two hole centres: as much sheet between two holes as
        between a hole and the edge (edge distance less a radius), so the bolt that tears out
        of neither edge tears through to no neighbour."""
        return self.edge_distance_mm + self.hole_diameter_mm / 2.0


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
    #: inner cut-outs (rings of the development), where another tube passes through the sheet
    cuts: tuple[np.ndarray, ...] = ()
    #: the sheet's standoff from each tube's outside along its long edges (mm): the fitting gap,
    #: widened where the folded sheet would come nearer in 3D
    edge_gaps: tuple[float, float] = (0.0, 0.0)
    #: the outside radii of the two tubes it is fixed to
    tube_radii: tuple[float, float] = (0.0, 0.0)
    #: the opening to the next panel at each end on the outside of the strip's fold there (mm;
    #: the joint gap where the strip is flat, 0 at an end that is no joint)
    joint_openings: tuple[float, float] = (0.0, 0.0)

    @property
    def triangles(self) -> tuple[int, int]:
        """The strip's triangles the panel lies on (first, last + 1)."""
        return self.rulings[0], self.rulings[1]

    def to_3d(self, xy) -> np.ndarray:
        """Points of the panel's flat pattern (development frame) carried onto the panel."""
        return self.strip.to_3d(xy, self.triangles)

    def normal_at(self, xy) -> np.ndarray:
        return self.strip.normal_at(xy, self.triangles)

    def holes3(self) -> np.ndarray:
        return self.to_3d(self.holes) if len(self.holes) else np.zeros((0, 3))

    def area_mm2(self) -> float:
        from shapely.geometry import Polygon

        r = self.hole_diameter_mm / 2.0
        return float(Polygon(self.outline, self.cuts).area) - len(self.holes) * math.pi * r * r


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


def _region(strip: Strip, k0: int, k1: int, ra: float, rb: float, rules: PanelRules, first: bool, last: bool,
            extra: tuple[float, float] = (0.0, 0.0)):
    """The development between rulings k0 and k1 less the bands along the rails, its ends
    the fitting gap (at the strip's ends) or half the joint gap off the rulings, plus
    ``extra`` (mm) at each end where the strip folds at a joint (:func:`_joint_shift`)."""
    piece = _piece_polygon(strip, k0, k1)
    la, lb = _rail_lines(strip, k0, k1)
    region = piece.difference(la.buffer(ra, quad_segs=32)).difference(lb.buffer(rb, quad_segs=32))
    size = 1e5
    p0, q0 = _ruling_line(strip, k0)
    p1, q1 = _ruling_line(strip, k1)
    end0 = (rules.fitting_gap_mm if first else rules.joint_gap_mm / 2.0) + extra[0]
    end1 = (rules.fitting_gap_mm if last else rules.joint_gap_mm / 2.0) + extra[1]
    region = region.intersection(_halfplane(p0, q0, end0, True, size)).intersection(_halfplane(p1, q1, end1, False, size))
    return region, la, lb


def _onto_triangles(X: np.ndarray, t3: np.ndarray, n: np.ndarray):
    """Points ``X`` (P, 3) against the plane triangles ``t3`` (T, 3, 3) of unit normals ``n``:
    each point's signed offset from each triangle's plane, and its foot's coordinates along the
    triangle's two edges from its first corner (barycentric l1, l2), all (P, T)."""
    v0, e1, e2 = t3[:, 0], t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]
    off = np.einsum("ptd,td->pt", X[:, None, :] - v0[None], n)
    q = X[:, None, :] - off[..., None] * n[None] - v0[None]
    d11, d12, d22 = np.sum(e1 * e1, 1), np.sum(e1 * e2, 1), np.sum(e2 * e2, 1)
    q1, q2 = np.einsum("ptd,td->pt", q, e1), np.einsum("ptd,td->pt", q, e2)
    den = d11 * d22 - d12 * d12
    return off, (d22 * q1 - d12 * q2) / den, (d11 * q2 - d12 * q1) / den


def _developed(t2: np.ndarray, pi: np.ndarray, ti: np.ndarray, l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    """The feet (point pi on triangle ti, by :func:`_onto_triangles`) in the development."""
    return t2[ti, 0] + l1[pi, ti, None] * (t2[ti, 1] - t2[ti, 0]) + l2[pi, ti, None] * (t2[ti, 2] - t2[ti, 0])


def _footprints(strip: Strip, k0: int, k1: int, others, gap: float, half_t: float):
    """Where other tubes pass through or beside the sheet between rulings k0 and k1: per tube,
    the part of the development within its radius plus ``gap`` (and half the sheet) of its
    axis, as (name, polygon, a 3D point of it)."""
    from shapely.geometry import Point
    from shapely.ops import unary_union

    t3, t2 = strip.triangles3()[k0:k1], strip.triangles2()[k0:k1]
    if not len(t3):
        return []
    n = strip.normals()[k0:k1]
    lo, hi = t3.reshape(-1, 3).min(axis=0), t3.reshape(-1, 3).max(axis=0)
    out = []
    for name, pts, radius in others:
        reach = radius + gap + half_t
        pts = np.asarray(pts, float)
        near = np.all((pts >= lo - reach) & (pts <= hi + reach), axis=1)
        if not near.any():
            continue
        P = pts[near]
        off, l1, l2 = _onto_triangles(P, t3, n)
        inside = (l1 >= -0.02) & (l2 >= -0.02) & (l1 + l2 <= 1.02) & (np.abs(off) < reach)
        pi, ti = np.nonzero(inside)
        feet = _developed(t2, pi, ti, l1, l2)
        discs = [Point(c2).buffer(float(np.sqrt(reach * reach - off[p, t] ** 2)), quad_segs=16)
                 for p, t, c2 in zip(pi, ti, feet)]
        if discs:
            k = int(np.argmin(np.abs(off[inside])))
            out.append((name, unary_union(discs), tuple(float(c) for c in P[np.nonzero(inside)[0][k]])))
    return out


def _clearance_short(strip: Strip, poly, radii: tuple[float, float], tubes: tuple[float, float],
                     within: tuple[int, int], lines, half_t: float = 0.0) -> tuple[float, float]:
    """How much nearer than ``radii`` the sheet's long edges come to their rails in 3D (0 where
    not): the sheet folds along its rulings, so distances across it can shrink off the
    development. An edge is the outline where it runs along its rail's offset (``lines``: the
    rails in the development)."""
    import shapely

    from ..curves import dist_to_polyline

    dense = shapely.segmentize(poly, 5.0)  # the folds cross the edge between its corners
    pts = np.vstack([np.asarray(dense.exterior.coords)] + [np.asarray(r.coords) for r in dense.interiors])
    k, _ = strip.locate(pts, within)
    pts = pts[k >= 0]
    if not len(pts):
        return 0.0, 0.0
    p3 = strip.to_3d(pts, within)
    n3 = strip.normal_at(pts, within)
    out = []
    for line, rail, r, tube in ((lines[0], strip.a, radii[0], tubes[0]), (lines[1], strip.b, radii[1], tubes[1])):
        on_edge = shapely.distance(shapely.points(pts), line) < r + 1.0
        if not on_edge.any():
            out.append(0.0)
            continue
        mid = dist_to_polyline(p3[on_edge], rail)
        # the sheet's faces: where it tilts towards its tube, a corner of the cut edge comes
        # nearer than the mid-surface does; it keeps at least 1 mm off the tube's outside
        corners = np.minimum(dist_to_polyline(p3[on_edge] + half_t * n3[on_edge], rail),
                             dist_to_polyline(p3[on_edge] - half_t * n3[on_edge], rail))
        out.append(max(0.0, r - float(mid.min()), tube + 1.0 - float(corners.min())))
    return out[0], out[1]


#: where the strip folds at a joint, the two panels' ends move apart (each by the same extra
#: distance, found by bisection to this) until neither sheet's corners come within the joint
#: gap, less twice this, of the other sheet on the inside of the fold
JOINT_RESOLUTION_MM = 0.25
#: the most either end moves for it (mm): only a strip folding back on itself needs more, and
#: its panels fail on twist long before (the opening reported is then over 128 mm)
JOINT_MAX_SHIFT_MM = 64.0
#: rulings on either side of a joint that its check looks at
JOINT_WINDOW = 30


def _end_edge(strip: Strip, region, within: tuple[int, int], k: int, offset: float, half_t: float):
    """The cut edge of ``region`` (development) that runs ``offset`` off ruling k, as points
    about 2 mm apart carried onto the strip and moved half the thickness to either side of it:
    (top (P,3), bottom (P,3), each point's place along the ruling (P,), mm)."""
    import shapely

    pts = shapely.get_coordinates(shapely.segmentize(region.boundary, 2.0))
    p, q = _ruling_line(strip, k)
    e = (q - p) / max(np.linalg.norm(q - p), 1e-9)
    d = np.abs((pts[:, 0] - p[0]) * e[1] - (pts[:, 1] - p[1]) * e[0])
    pts = pts[np.abs(d - offset) <= 0.05]
    if len(pts):
        tri, _ = strip.locate(pts, within)
        pts = pts[tri >= 0]
    if not len(pts):
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0)
    p3, n3 = strip.to_3d(pts, within), strip.normal_at(pts, within)
    return p3 + half_t * n3, p3 - half_t * n3, (pts - p) @ e


def _opening(ea, eb) -> float:
    """The widest the joint between two end edges (as :func:`_end_edge` gives them) opens, on
    either face: from each point of one edge to the nearest of the other on the same face,
    along the stretch of the ruling both edges cover (where one runs on alone, beside its
    neighbour's corner, there is nothing across)."""
    ua, ub = ea[2], eb[2]
    if not len(ua) or not len(ub):
        return 0.0
    lo, hi = max(ua.min(), ub.min()) + 2.0, min(ua.max(), ub.max()) - 2.0
    both = (ua >= lo) & (ua <= hi)
    if not both.any():
        return 0.0
    return max(float(np.linalg.norm(fa[both, None, :] - fb[None, :, :], axis=2).min(axis=1).max())
               for fa, fb in zip(ea[:2], eb[:2]))


def _in_sheet(strip: Strip, X: np.ndarray, within: tuple[int, int], region, half_t: float, reach: float) -> bool:
    """Whether any point of ``X`` (3D) lies within ``reach`` of the sheet of ``region`` over
    the triangles ``within``: off a triangle's plane by no more than half the thickness and
    ``reach``, its foot within ``reach`` of that triangle and inside ``region`` grown by
    ``reach`` in the development."""
    import shapely

    k0, k1 = within
    t3, t2, n = strip.triangles3()[k0:k1], strip.triangles2()[k0:k1], strip.normals()[k0:k1]
    if not len(X) or not len(t3):
        return False
    off, l1, l2 = _onto_triangles(X, t3, n)
    # a foot a little off its triangle counts too: beside a fold a corner of the other sheet
    # may lie over the plane's extension, within reach of the sheet's edge
    e1, e2 = t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]
    slack = -reach / np.sqrt(np.minimum(np.sum(e1 * e1, 1), np.sum(e2 * e2, 1)))
    pi, ti = np.nonzero((l1 >= slack) & (l2 >= slack) & (l1 + l2 <= 1.0 - slack) & (np.abs(off) <= half_t + reach))
    if not len(pi):
        return False
    c2 = _developed(t2, pi, ti, l1, l2)
    near = shapely.distance(shapely.points(c2), shapely.polygons(t2[ti])) <= reach
    return bool(shapely.contains_xy(region.buffer(reach), c2[near, 0], c2[near, 1]).any())


def _joint_shift(strip: Strip, k0: int, k: int, k1: int, radii: tuple[float, float], rules: PanelRules,
                 half_t: float) -> tuple[float, float]:
    """Where the panels over rulings k0..k and k..k1 meet at ruling k: how much farther (mm)
    each end must stand off the ruling for the two sheets to keep the joint gap on the inside
    of the strip's fold there (a sheet is thick: on a fold's inside its faces meet before its
    mid-surface does), and the opening that leaves on the outside (mm, :func:`_opening`)."""
    last = len(strip.path) - 1
    wa, wb = (max(k0, k - JOINT_WINDOW), k), (k, min(k1, k + JOINT_WINDOW))
    reach = rules.joint_gap_mm - 2.0 * JOINT_RESOLUTION_MM

    def ends(extra):
        a, _, _ = _region(strip, *wa, *radii, rules, wa[0] == 0, False, (0.0, extra))
        b, _, _ = _region(strip, *wb, *radii, rules, False, wb[1] == last, (extra, 0.0))
        off = rules.joint_gap_mm / 2.0 + extra
        return a, b, _end_edge(strip, a, wa, k, off, half_t), _end_edge(strip, b, wb, k, off, half_t)

    def clash(extra):
        a, b, ea, eb = ends(extra)
        if a.is_empty or b.is_empty:
            return False
        return (_in_sheet(strip, np.vstack(ea[:2]), wb, b, half_t, reach)
                or _in_sheet(strip, np.vstack(eb[:2]), wa, a, half_t, reach))

    lo, hi = 0.0, 0.0
    if half_t > 0 and clash(0.0):
        hi = 1.0
        while clash(hi):
            if hi >= JOINT_MAX_SHIFT_MM:  # a fold this sharp: the ends go no farther
                lo = hi
                break
            lo, hi = hi, min(2.0 * hi, JOINT_MAX_SHIFT_MM)
        while hi - lo > JOINT_RESOLUTION_MM:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if clash(mid) else (lo, mid)
    _, _, ea, eb = ends(hi)
    return hi, _opening(ea, eb)


def _dense(points: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step)) + 1))
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def _cut(strip: Strip, p0: int, p1: int, radii, rules: PanelRules, others, half_t: float, pid: str,
         extra: tuple[float, float] = (0.0, 0.0)):
    """(region, panel polygon or None, rail lines, findings) of the panel between rulings p0
    and p1: offset edges, clear of other tubes, nothing narrower than the minimum width, and
    the offsets widened until the edges keep them in 3D too; its ends ``extra`` farther off
    the joints (see :func:`_region`)."""
    first, last = p0 == 0, p1 == len(strip.path) - 1
    ra, rb = radii
    tube_r = (ra - rules.fitting_gap_mm, rb - rules.fitting_gap_mm)
    notes: list[Finding] = []
    own = [("rail A", _dense(strip.a, 20.0), tube_r[0]), ("rail B", _dense(strip.b, 20.0), tube_r[1])]
    for _ in range(4):
        region, la, lb = _region(strip, p0, p1, ra, rb, rules, first, last, extra)
        feet = _footprints(strip, p0, p1, others, rules.fitting_gap_mm, half_t)
        # the pair's own rails count where the strip folds back over them, away from the band
        # along them that the edge offsets already keep clear
        for name, foot, at in _footprints(strip, p0, p1, own, rules.fitting_gap_mm, half_t):
            line, r = (la, ra) if name == "rail A" else (lb, rb)
            foot = foot.difference(line.buffer(r + half_t + 2.0, quad_segs=16))
            if not foot.is_empty and foot.area > 1.0:
                feet.append((f"its own {name}", foot, at))
        for name, foot, at in feet:
            if foot.intersects(region):
                region = region.difference(foot)
                notes.append(Finding.of("panel.tube_through", measured=None, parts=(pid, name), location=at,
                                        advice=f"{name} passes through the sheet here: cut clear of it by the fitting gap"))
        poly = _largest(_opened(region, rules.min_width_mm))
        if poly is None:
            return region, None, la, lb, notes, (ra, rb)
        short_a, short_b = _clearance_short(strip, poly, (ra, rb), tube_r, (p0, p1), (la, lb), half_t)
        if max(short_a, short_b) <= 0.05:
            return region, poly, la, lb, notes, (ra, rb)
        ra, rb = ra + short_a + 0.2 * (short_a > 0), rb + short_b + 0.2 * (short_b > 0)
        notes = [f for f in notes if f.rule != "panel.tube_through"]
    return region, poly, la, lb, notes, (ra, rb)


def _largest(geom):
    if geom.is_empty:
        return None
    if geom.geom_type == "Polygon":
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if g.geom_type == "Polygon"]
    return max(polys, key=lambda g: g.area) if polys else None


def _opened(region, width: float):
    """``region`` less every part of it narrower than ``width`` (a morphological opening with
    mitred corners, so that the panel keeps its sharp corners)."""
    if region.is_empty:
        return region
    inner = region.buffer(-width / 2.0, join_style="mitre", mitre_limit=20.0)
    return inner.buffer(width / 2.0, join_style="mitre", mitre_limit=20.0).intersection(region)


def _hole_row(region, rail, offset: float, rules: PanelRules):
    """The line one long edge's holes go on (``offset`` from the rail, inside the region at
    ``edge_distance`` from every edge), and the holes' places along it (mm): evenly at most the
    pitch apart from end to end, or one hole at the middle of a row shorter than the hole
    spacing. (None, []) where the region leaves no such line."""
    from shapely.geometry import LineString

    inner = region.buffer(-rules.edge_distance_mm, quad_segs=16)
    if inner.is_empty:
        return None, []
    line = rail.buffer(offset + rules.edge_distance_mm, quad_segs=32).exterior.intersection(inner.buffer(1e-6))
    parts = [g for g in getattr(line, "geoms", [line]) if isinstance(g, LineString) and not g.is_empty]
    if not parts:
        return None, []
    row = max(parts, key=lambda g: g.length)
    if row.length < rules.hole_spacing_mm:
        return row, [0.5 * row.length]
    n = max(1, int(math.ceil(row.length / rules.hole_pitch_mm)))
    return row, list(np.linspace(0.0, row.length, n + 1))


def _place_holes(rows, rules: PanelRules, fits) -> tuple[list[np.ndarray], list[tuple[np.ndarray, float]]]:
    """The holes of both rows, none nearer another than the hole spacing. A hole that comes
    too near one already placed (where the rows converge at a narrow end, or run close along a
    narrow panel) slides along its own row to the nearest place, in 1 mm steps, that keeps the
    spacing from every other hole, placed or still to come, without passing a neighbour of its
    row, and where ``fits`` (a hole centre -> bool) allows; with no such place it is left out.
    Returns the holes, and each one left out with its distance to the nearest hole."""
    from scipy.spatial import cKDTree
    from shapely.geometry import Point

    s_min = rules.hole_spacing_mm
    placed: list[np.ndarray] = []
    left: list[tuple[np.ndarray, float]] = []

    def clear(p, others):
        return not others or float(np.min(np.linalg.norm(np.asarray(others) - p, axis=1))) >= s_min - 1e-9

    def point(line, x):
        return np.asarray(line.interpolate(x).coords[0])

    for r, (row, at) in enumerate(rows):
        if row is None:
            continue
        for i, x in enumerate(at):
            here = point(row, x)
            if clear(here, placed):
                placed.append(here)
                continue
            # the holes still to come, of this row and the next, where they were laid out
            ahead = [point(row, y) for y in at[i + 1:]] + [point(line, y) for line, ys in rows[r + 1:] if line is not None
                                                           for y in ys]
            lo = at[i - 1] if i else 0.0
            hi = at[i + 1] if i + 1 < len(at) else row.length

            def take(y):
                if (i and y - lo < s_min) or (i + 1 < len(at) and hi - y < s_min):
                    return None
                p = point(row, y)
                return p if clear(p, placed) and clear(p, ahead) and fits(p) else None

            found = _slide(x, lo, hi, take)
            if found is None:
                left.append((here, float(cKDTree(np.asarray(placed)).query(here)[0])))
            else:
                placed.append(found)
                at[i] = float(row.project(Point(found)))
    return placed, left


def _slide(x: float, lo: float, hi: float, take):
    """What ``take`` gives at the place nearest ``x``, in 1 mm steps either way within
    [lo, hi], where it gives something; None where it gives nothing anywhere."""
    for d in np.arange(1.0, max(x - lo, hi - x) + 1.0):
        for y in (x - d, x + d):
            if lo <= y <= hi:
                found = take(y)
                if found is not None:
                    return found
    return None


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
                   rules: PanelRules, sheet_size: tuple[float, float], min_cold_bend_mm: float,
                   others=(), thickness_mm: float = 0.0):
    """The panels of one pair of rails and the findings their making raised.

    ``joints_at`` are arc fractions of rail A where panels meet (every second grid line);
    ``sheet_size`` the usable (width, length) of a sheet, margin taken off; ``others`` the
    other tubes and the bars as (part id, axis points about 20 mm apart, radius): where one
    passes through the sheet, the sheet is cut clear of it by the fitting gap."""
    half_t = thickness_mm / 2.0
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
        pieces = []
        for b0, b1 in zip(bounds[:-1], bounds[1:]):
            split = _split_to_fit(strip, b0, b1, fits)
            if len(split) > 1:
                at = [tuple(0.5 * (strip.a[strip.path[p[0], 0]] + strip.b[strip.path[p[0], 1]])) for p in split[1:]]
                notes.append(Finding.of("panel.split", measured=box(b0, b1)[1], limit=sheet_size[1], parts=(tag,), location=at[0],
                                        advice=f"longer than the sheet: cut into {len(split)} panels at "
                                               + ", ".join("(" + ", ".join(f"{c:.0f}" for c in p) + ")" for p in at) + " mm"))
            pieces.extend(split)
        # the joints: each end's extra standoff where the strip folds there, and the opening
        joints = {p1: _joint_shift(strip, p0, p1, q1, (ra, rb), rules, half_t)
                  for (p0, p1), (q0, q1) in zip(pieces[:-1], pieces[1:]) if p1 == q0}
        for p0, p1 in pieces:
            pid = f"{tag}-{len(panels) + 1:02d}"
            (e0, o0), (e1, o1) = joints.get(p0, (0.0, 0.0)), joints.get(p1, (0.0, 0.0))
            region, poly, la, lb, cut_notes, (fa, fb) = _cut(strip, p0, p1, (ra, rb), rules, others, half_t, pid, (e0, e1))
            notes.extend(cut_notes)
            if poly is not None and region.area - poly.area > 0.01 * region.area:
                thin = region.difference(poly.buffer(1.0))
                at = np.asarray(thin.representative_point().coords[0])
                notes.append(Finding.of("panel.rails_close", measured=2.0 * thin.area / max(thin.length, 1e-9),  # its mean width
                                        limit=rules.min_width_mm, parts=(pid,),
                                        location=tuple(strip.to_3d(at, (p0, p1))[0]) if strip.locate(at, (p0, p1))[0][0] >= 0 else None,
                                        advice=f"the sheet narrows below [panels] min_width_mm here: "
                                               f"{(region.area - poly.area) / 1e6:.3f} m2 left off the panel"))
            if poly is None or poly.area < rules.min_width_mm ** 2:
                i, j = strip.path[(p0 + p1) // 2]
                notes.append(Finding.of("panel.rails_close", measured=0.0 if poly is None else poly.area ** 0.5,
                                        limit=rules.min_width_mm, parts=(pid,), location=tuple(0.5 * (strip.a[i] + strip.b[j])),
                                        advice="nothing of the sheet is left between the offset edges and joints here: no panel"))
                continue
            poly = _largest(poly.simplify(0.01).buffer(0))
            if poly is None:
                continue
            poly = orient(poly, 1.0)

            def where(h):
                return tuple(strip.to_3d(h, (p0, p1))[0]) if strip.locate(h, (p0, p1))[0][0] >= 0 else None

            room = poly.buffer(-rules.hole_diameter_mm / 2.0 - 1.0)

            def drillable(h):
                return room.contains(Point(h))

            rows = []
            for rail, off in ((la, fa), (lb, fb)):  # the edges as cut, widened where they had to be
                row, at = _hole_row(poly, rail, off, rules)
                keep = []
                for x in at:
                    h = np.asarray(row.interpolate(x).coords[0])
                    if drillable(h):
                        keep.append(x)
                    else:
                        notes.append(Finding.of("panel.hole_outside", measured=float(poly.exterior.distance(Point(h))),
                                                limit=rules.hole_diameter_mm / 2.0 + 1.0, parts=(pid,), location=where(h),
                                                advice="a fixing hole would cut the edge: left out"))
                rows.append((row, keep))
            holes, crowded = _place_holes(rows, rules, drillable)
            for h, d in crowded:
                notes.append(Finding.of("panel.hole_spacing", measured=d, limit=rules.hole_spacing_mm, parts=(pid,),
                                        location=where(h), advice="a fixing hole would come too near another and has no "
                                        "room along its row: left out (one hole fixes the sheet there)"))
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
                                bend_r, bend_at, tuple(lines),
                                tuple(np.asarray(r.coords)[:-1] for r in poly.interiors),
                                (fa - radii[0], fb - radii[1]), tuple(radii), (o0, o1)))
    return panels, notes


#: a ruling twisting less than this is taken as torsal
TORSAL_DEG = 0.1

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
    k0, k1 = panel.rulings
    share = float(np.mean(panel.strip.twist[k0:k1 + 1] > TORSAL_DEG)) * 100.0
    if share > 0:
        out.append(Finding.of("panel.planar_triangles", measured=share, parts=(panel.id,), location=panel.twist_at,
                              advice=f"no torsal ruling on {share:.0f} % of its rulings: the sheet folds along them "
                                     f"as plane triangles (twist up to {panel.twist_deg:.1f} deg)"))
    gap = max(panel.edge_gaps)
    if gap >= tables.rule_limit("panel.edge_gap"):
        out.append(Finding.of("panel.edge_gap", measured=gap, parts=(panel.id,), location=panel.twist_at,
                              advice="the sheet folds so much beside its tube that its edge had to stand off this far "
                                     "to clear it: close the gap with a wider fin or a rubber edge profile"))
    opening = max(panel.joint_openings)
    if opening >= tables.rule_limit("panel.joint_gap"):
        end = panel.rulings[int(np.argmax(panel.joint_openings))]
        i, j = panel.strip.path[end]
        out.append(Finding.of("panel.joint_gap", measured=opening, parts=(panel.id,),
                              location=tuple(float(c) for c in 0.5 * (panel.strip.a[i] + panel.strip.b[j])),
                              advice="the strip folds so sharply at this joint that the panels' ends had to stand "
                                     "farther apart for their sheets to keep the joint gap on the inside of the fold: "
                                     "move the joint to where the strip is flatter, or cover it with a joint strip"))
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
    poly = Polygon(panel.outline, holes=list(panel.cuts))
    if holes and len(panel.holes):
        # taken out, not given as rings: a hole that touches a cut-out would make the ring invalid
        poly = poly.difference(shapely.union_all([Polygon(c + circle) for c in panel.holes]))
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
        polys = [g for g in getattr(piece, "geoms", [piece]) if g.geom_type == "Polygon" and g.area > 1e-9]
        for tri in (tr for g in polys for tr in shapely.constrained_delaunay_triangles(g).geoms):
            c = np.asarray(tri.exterior.coords)[:3]
            if abs(Polygon(c).area) < 1e-8:
                continue
            ids = [vid(p, t) for p in c]
            if len(set(ids)) < 3:  # two corners merged: a sliver of no area
                continue
            e1, e2 = c[1] - c[0], c[2] - c[0]
            if e1[0] * e2[1] - e1[1] * e2[0] > 0:  # the strip's triangles run clockwise
                ids = [ids[0], ids[2], ids[1]]
            tris.append(ids)
    v2a = np.asarray(v2)
    # a vertex on a ruling takes the normal halfway between the triangles on both sides
    idx, _ = strip.locate(v2a, panel.triangles)
    v3 = strip.to_3d(v2a, panel.triangles)
    for n_i, o in enumerate(owner):  # neighbours that share the vertex without owning a piece of it
        t = int(idx[n_i])
        if t >= 0:
            o.add(t)
    # each face of the sheet stands off every plane of the strip around a vertex by half the
    # thickness: the offset x with n . x = 1 for each such plane (the mitre where two meet, the
    # least-squares fit where a fan meets), so the solid's volume is its area times the thickness
    nv = np.empty((len(owner), 3))
    for n_i, o in enumerate(owner):
        N = np.unique(np.round(normals[sorted(o)], 12), axis=0)
        if len(N) == 1:
            nv[n_i] = N[0]
        else:
            x = np.linalg.lstsq(N, np.ones(len(N)), rcond=1e-6)[0]
            nv[n_i] = x if np.linalg.norm(x) < 3.0 else N.mean(axis=0) / np.linalg.norm(N.mean(axis=0))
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
    neighbours merged into one face (OCC's merge can leave a shell it cannot orient: the
    caller checks)."""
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
    for c, n in zip(panel.holes3(), panel.normal_at(panel.holes)):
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


def tube_clearance(panel: Panel, thickness: float) -> tuple[float, tuple[float, float, float]]:
    """The least clearance (mm) between the sheet and the outside of its own two tubes, and
    where: the cut edge every 5 mm and every corner of the triangles, at both faces of the
    sheet, against the rails' axes. Negative where the sheet runs into a tube (a strip that
    folds back over its rail)."""
    import shapely
    from shapely.geometry import Polygon

    from ..curves import dist_to_polyline

    dense = shapely.segmentize(Polygon(panel.outline, panel.cuts), 5.0)
    ring = np.vstack([np.asarray(dense.exterior.coords)] + [np.asarray(r.coords) for r in dense.interiors])
    v2, _, _, _ = _mesh(panel, False)
    pts = np.vstack([ring, v2])
    k, _ = panel.strip.locate(pts, panel.triangles)
    pts = pts[k >= 0]
    p3, n3 = panel.to_3d(pts), panel.normal_at(pts)
    best, at = math.inf, (0.0, 0.0, 0.0)
    for rail, r in ((panel.strip.a, panel.tube_radii[0]), (panel.strip.b, panel.tube_radii[1])):
        axis = _dense(rail, 5.0)
        for q in (p3 + thickness / 2.0 * n3, p3 - thickness / 2.0 * n3):
            d = dist_to_polyline(q, axis) - r
            i = int(np.argmin(d))
            if d[i] < best:
                best, at = float(d[i]), tuple(float(c) for c in q[i])
    return best, at


def panel_solid(panel: Panel, thickness: float):
    """The panel as a build123d Solid of ``thickness`` centred on its strip, drilled: plane
    faces (the strip is a chain of plane triangles), plane neighbours merged into one face,
    and a cylinder per hole. Where OCC cannot drill the faceted sheet validly, the holes are
    cut in the development instead, as polygons of :data:`HOLE_SIDES` sides, before the sheet
    is carried onto the strip. (A cut that comes out valid but as more than one solid is not
    given the polygon holes instead: OCC's point classifier can then miss some of them. The
    panel is not made. Holes kept the spacing apart do not overlap, so their drills leave no
    lens of sheet between them.) The solid is one that a STEP file gives back as itself
    (:func:`_reads_back`)."""
    return _reads_back(_one_solid(_made(panel, thickness), panel.id), panel.id)


def _made(panel: Panel, thickness: float):
    sheet = _sewn(panel, thickness, holes=False)
    if not len(panel.holes) and _valid(sheet):
        return sheet
    # OCC's cut rebuilds the faces it cuts: it often makes a valid solid of a sheet whose
    # merge left a shell it cannot orient
    drilled = _drilled(sheet, panel, thickness) if len(panel.holes) else None
    if drilled is not None:
        return drilled
    shape = _sewn(panel, thickness, holes=True)
    if _valid(shape):
        return shape
    raise GeometryError(f"panel {panel.id}: its sheet is not a valid solid (the strip folds too sharply here)")


#: a sheet read back from STEP is itself when its volume is the same to this (OCC's plain
#: integration, exact on its plane faces and near enough on the holes' cylinders: read back
#: inside out, the volume is negative)
READ_BACK_REL = 1e-4
#: the face orders tried, as shares of the faces the shell's list is turned by (0.0 is the
#: order as made; -1.0 stands for the list reversed)
FACE_ORDERS = (0.0, -1.0, 1.0 / 3.0, 2.0 / 3.0)


def _reads_back(solid, pid: str):
    """``solid``, or the same faces listed in another order in its shell, whichever OCC's STEP
    reader gives back as itself (:func:`fabkernel.model.round_trips`). On reading, the reader
    orients each closed shell by classifying a point at infinity against it, from a ray shot
    off the first face that suits; on a thin faceted sheet that ray can graze an edge, and
    the classification come out wrong: the sheet is then read inside out (its volume
    negative), by any CAD that imports with OCC. Another face first gives another ray; the
    geometry is the same. GeometryError when no order reads back."""
    from build123d import Solid
    from OCP.BRep import BRep_Builder
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS_Shell, TopoDS_Solid

    from ..model import round_trips

    shells = TopExp_Explorer(solid.wrapped, TopAbs_SHELL)
    n_shells = 0
    while shells.More():
        n_shells += 1
        shells.Next()
    faces = []
    exp = TopExp_Explorer(solid.wrapped, TopAbs_FACE)
    while exp.More():
        faces.append(exp.Current())
        exp.Next()
    for share in FACE_ORDERS:
        if share == 0.0:
            candidate = solid
        elif n_shells != 1:  # one shell is what a sheet is; anything else is taken as made
            break
        else:
            turn = int(round(share * len(faces)))
            order = faces[::-1] if share < 0 else faces[turn:] + faces[:turn]
            builder, shell, remade = BRep_Builder(), TopoDS_Shell(), TopoDS_Solid()
            builder.MakeShell(shell)
            for f in order:
                builder.Add(shell, f)
            shell.Closed(True)
            builder.MakeSolid(remade)
            builder.Add(remade, shell)
            candidate = Solid(remade)
            if not _valid(remade):
                continue
        if round_trips(candidate, rel=READ_BACK_REL, eps=None):
            return candidate
    raise GeometryError(f"panel {pid}: OCC's STEP reader turns the sheet inside out, whatever order its faces are "
                        "written in: a CAD that imports the file would see it wrong")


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
