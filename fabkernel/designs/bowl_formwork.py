"""The bowl's formwork stage (thesis 4.3.4, Fig. 155): plywood ribs in frames across the wall,
every ``[ribs] spacing_mm`` along the lip, and the timber battens between neighbouring ribs, as
Parts (the ribs' pieces and fish plates cut flat, nested by the drawings' nester into the DXF
cut sheets). The rules are in :mod:`fabkernel.parts.ribs`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import tables
from ..model import Joint, Part

__all__ = ["RibsSpec", "formwork", "validate"]


@dataclass(frozen=True)
class RibsSpec:
    #: a plywood of tables/sheet_materials.csv
    material: str = "plywood_18"
    #: ribs along the lip this far apart
    spacing_mm: float = 600.0
    #: the rib's depth behind the shell
    depth_mm: float = 200.0
    #: the battens joining the ribs (sawn timber, EN 338), and how far apart along a rib
    batten_width_mm: float = 45.0
    batten_height_mm: float = 70.0
    batten_spacing_mm: float = 600.0
    #: the router bit's radius the slots' dog-bones take
    bit_radius_mm: float = 3.0
    #: the fish plates over a rib's joints
    plate_length_mm: float = 400.0


def validate(spec: RibsSpec) -> list[str]:
    if spec.material not in tables.sheet_materials():
        return [f"[ribs] material = {spec.material!r} must be one of {', '.join(sorted(tables.sheet_materials()))} "
                "(tables/sheet_materials.csv)"]
    return []


def _frames(lip, shell, spacing: float):
    from ..forms.transition import frames_at, lip_edge

    edge = lip_edge(lip)
    n = max(int(math.ceil(float(edge.length) / spacing)), 8)
    return frames_at(edge, np.arange(n) / n, shell.frames.sign)


def _prototype(spec, piece, slots, thickness: float, offset: float, who: str):
    """A rib piece as a solid in its frame's own axes (x inward, y up, z along the lip), exact:
    the band's arcs and ends extruded ``thickness`` along z from ``offset``, less its slots and
    their dog-bones. Every frame's rib is this, placed (:func:`_frame_location`)."""
    from build123d import Edge, Face, Polyline, Solid, Vector, Wire

    from ..parts import checked_solid
    from ..parts.ribs import arc_point, slot_shape

    a0, a1 = piece.angles
    top = abs(a0 - spec.angles()[0]) < 1e-12
    t_in = math.asin(spec.deck_depth / spec.r_in) if top else a0
    t_out = math.asin(spec.deck_depth / spec.r_out) if top else a0
    v = lambda q: Vector(float(q[0]), float(q[1]), offset)  # noqa: E731

    def arc(rad, x0, x1):
        pts = arc_point(spec, rad, [x0, 0.5 * (x0 + x1), x1])
        return Edge.make_three_point_arc(v(pts[0]), v(pts[1]), v(pts[2]))

    i0, i1 = arc_point(spec, spec.r_in, [t_in, a1])
    o0, o1 = arc_point(spec, spec.r_out, [t_out, a1])
    wire = Wire([arc(spec.r_in, t_in, a1), Edge.make_line(v(i1), v(o1)), arc(spec.r_out, a1, t_out),
                 Edge.make_line(v(o0), v(i0))])
    solid = Solid.extrude(Face(wire), Vector(0.0, 0.0, thickness))
    for sa in (x for x in slots if a0 < x < a1):
        corners, centres = slot_shape(spec, sa, 5.0)
        cut = Solid.extrude(Face(Wire(Polyline(*[v(q) for q in corners], close=True))), Vector(0.0, 0.0, thickness))
        for c in centres:
            cut = cut.fuse(Solid.make_cylinder(spec.bit_radius, thickness).moved(_shift(c, offset)))
        solid = solid.cut(cut)
    return checked_solid(solid, who, "plywood")


def _shift(c, z):
    from build123d import Location

    return Location((float(c[0]), float(c[1]), float(z)))


def _frame_location(point, inward):
    """The frame's axes in the model: x inward, y up, z = x cross y (along the lip)."""
    from build123d import Location, Plane, Vector

    n = np.asarray(inward, float)
    return Location(Plane(Vector(*map(float, point)), Vector(*map(float, n)), Vector(float(n[1]), float(-n[0]), 0.0)))


def _seat(spec, point, inward, angle: float, w: float, h: float) -> np.ndarray:
    """The batten's section where it sits in a rib's slot (4, 3): on the slot's bottom, centred
    in its width, in the rib's mid-plane."""
    from ..parts.ribs import arc_point, place, slot_axes

    radial, tang = slot_axes(angle)
    bottom = arc_point(spec, spec.r_out - spec.batten_height, [angle])[0]
    q = [bottom - w / 2 * tang, bottom + w / 2 * tang, bottom + w / 2 * tang + h * radial, bottom - w / 2 * tang + h * radial]
    return place(point, inward, np.array(q))


def _batten(a: np.ndarray, b: np.ndarray, who: str):
    """The batten from its seat ``a`` in one rib to its seat ``b`` in the next (two sections
    of 4 corners): straight long edges between them, its ends the seats (cut in the ribs' planes)."""
    from build123d import Polyline, Solid, Vector, Wire
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    from ..parts import checked_solid

    loft = BRepOffsetAPI_ThruSections(True, True, 1e-6)
    for q in (a, b):
        loft.AddWire(Wire(Polyline(*[Vector(*map(float, c)) for c in q], close=True)).wrapped)
    loft.Build()
    return checked_solid(Solid(loft.Shape()), who, "batten")


def _askew(pts, T) -> float:
    """The largest angle (rad) between a batten and the normal of a rib it ends in: ``pts`` per
    rib the battens' centres in its slots, ``T`` per rib its normal (the lip's tangent)."""
    worst = 0.0
    for i in range(len(pts)):
        j = (i + 1) % len(pts)
        d = pts[j] - pts[i]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        for t in (T[i], T[j]):
            worst = max(worst, float(np.arccos(np.clip(np.abs(d @ t), 0.0, 1.0)).max()))
    return worst


def formwork(project, lip, shell) -> tuple[list[Part], list[Joint], dict]:
    """The ribs (pieces and fish plates) and battens under the shell round ``lip``."""
    from ..parts.ribs import SLOT_CLEARANCE_MM, RibSpec, arc_point, batten_stations, make_rib, place

    ribs, bowl, sheets = project.section("ribs"), project.section("bowl"), project.section("sheets")
    row = tables.sheet_materials()[ribs.material]
    t_ply, rho_ply = float(row["thickness_mm"]), float(row["density_kg_m3"])
    spec = RibSpec(bowl.radius_mm, bowl.thickness_mm, ribs.depth_mm, bowl.deck_depth_mm, ribs.batten_width_mm,
                   ribs.batten_height_mm, ribs.batten_spacing_mm, ribs.bit_radius_mm, ribs.plate_length_mm,
                   (sheets.length_mm, sheets.width_mm, sheets.margin_mm))
    P, T, N = _frames(lip, shell, ribs.spacing_mm)
    # each rib's battens' centres in its slots (the slots' angles depend on neither clearance)
    slots = batten_stations(spec)
    centres = [place(p, n, arc_point(spec, spec.r_out - spec.batten_height / 2.0, slots)) for p, n in zip(P, N)]
    # a batten crossing a rib askew needs a wider slot: its section is wider in the rib's plane
    # and it moves sideways across the half thickness it runs in
    phi = _askew(centres, T)
    w = ribs.batten_width_mm
    clearance = SLOT_CLEARANCE_MM + w * (1.0 / math.cos(phi) - 1.0) + t_ply * math.tan(phi)
    from dataclasses import replace

    spec = replace(spec, slot_clearance=math.ceil(clearance * 2.0) / 2.0,
                   slot_depth_extra=math.ceil(t_ply * math.tan(phi) * 2.0 + 1.0) / 2.0)
    timber = tables.material("timber_c24")
    parts, joints = [], []
    # every frame's profile is the same (one radius, one thickness): one rib, made once and placed
    # in every frame, its pieces centred on the frame's plane and its fish plates on one face
    rib = make_rib(spec, 0, "rib")
    protos = [_prototype(spec, piece, () if piece.plate else rib.slots, t_ply,
                         t_ply / 2.0 if piece.plate else -t_ply / 2.0, f"rib {piece.id}") for piece in rib.pieces]
    for i, (p, n) in enumerate(zip(P, N)):
        where = _frame_location(p, n)
        for piece, proto in zip(rib.pieces, protos):
            pid = f"rib-{i + 1:03d}" + piece.id[3:]
            solid = proto.moved(where)
            area = piece.area / 1e6
            parts.append(Part(pid, "rib_plate" if piece.plate else "rib", row["name"], solid, quantities={
                "thickness_mm": t_ply, "area_m2": area, "mass_kg": area * t_ply / 1000.0 * rho_ply, "count": 1},
                colour=tables.colour("rib"), fabrication={"outline": piece.outline, "material": ribs.material,
                                                          "frame": i, "angles_rad": piece.angles}))
    k = len(centres)
    wb, hb = ribs.batten_width_mm, ribs.batten_height_mm
    for i in range(k):
        j = (i + 1) % k
        for s in range(len(centres[i])):
            a, b = centres[i][s], centres[j][s]
            bid = f"batten-{i + 1:03d}-{s + 1}"
            seats = (_seat(spec, P[i], N[i], rib.slots[s], wb, hb), _seat(spec, P[j], N[j], rib.slots[s], wb, hb))
            solid = _batten(*seats, bid)
            d = (b - a) / np.linalg.norm(b - a)
            mitres = [math.degrees(math.acos(min(1.0, abs(float(d @ t))))) for t in (T[i], T[j])]
            parts.append(Part(bid, "batten", timber.name, solid, f"{wb:g}x{hb:g}", quantities={
                # the stock it is cut from: its longest edge, seat corner to seat corner
                "cut_length_mm": float(np.linalg.norm(seats[1] - seats[0], axis=1).max()),
                "mitre_a_deg": mitres[0], "mitre_b_deg": mitres[1],
                "mass_kg": solid.volume / 1e9 * timber.density_kg_m3, "count": 1}, colour=tables.colour("batten")))
            held = rib.piece_at(rib.slots[s]).id[3:]  # the same piece of every frame's rib
            joints += [Joint(bid, f"rib-{r + 1:03d}{held}", "bolt", tuple(q)) for r, q in ((i, a), (j, b))]
    return parts, joints, {"ribs": k, "slots_per_rib": len(centres[0]), "rib_spec": spec,
                           "slot_clearance_mm": spec.slot_clearance, "slot_depth_extra_mm": spec.slot_depth_extra,
                           "batten_askew_deg": math.degrees(phi)}

