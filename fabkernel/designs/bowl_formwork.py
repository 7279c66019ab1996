"""The bowl's formwork stage (thesis 4.3.4, Fig. 155): plywood ribs in the transition's frames
across the wall (where the lofted shell is its exact profile), and the timber battens that join
neighbouring ribs along their curved edges, on which the concrete is laid, as Parts (the ribs' pieces cut flat,
nested by the drawings' nester into the DXF cut sheets). The rules are in
:mod:`fabkernel.parts.ribs`."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import tables
from ..findings import Finding, Severity
from ..model import Joint, Part

__all__ = ["RibsSpec", "formwork", "validate"]

#: Neighbouring ribs stay at least this clear of each other (mm) where they come nearest (at the
#: arc's foot on the lip's tight turns); a frame whose rib would come nearer has none.
RIB_MIN_GAP_MM = 5.0
#: The ribs' curved edges stand off the shell's back by this many times the loft's stray within
#: half the plywood's thickness of the frame (4 x the deviation x that share of the bay, for a
#: stray that grows like a parabola's from the frame; twice that, to be sure).
EDGE_GAP_FACTOR = 8.0
#: The battens may be set down under the ribs' edges at most this share of the shell's
#: thickness (rule bowl.batten_set_down): the concrete is as much thicker at the ribs.
SET_DOWN_SHARE = 0.1


@dataclass(frozen=True)
class RibsSpec:
    #: a plywood of tables/sheet_materials.csv; the battens are strips as thick as it
    material: str = "plywood_18"
    #: how far the rib reaches behind the wall's back, under the deck
    back_mm: float = 200.0
    #: the base line the ribs stand on, this far under the shell at the arc's foot
    base_mm: float = 120.0
    #: the battens' depth (on edge in the slots), and how far apart along a rib's curved edge
    batten_height_mm: float = 70.0
    batten_spacing_mm: float = 600.0
    #: a slot is this much wider than the plywood is thick
    fit_clearance_mm: float = 1.0
    #: the router bit's radius the slots' dog-bones and the joints' rounds take
    bit_radius_mm: float = 3.0


def validate(spec: RibsSpec, deck_width_mm: float) -> list[str]:
    if spec.material not in tables.sheet_materials():
        return [f"[ribs] material = {spec.material!r} must be one of {', '.join(sorted(tables.sheet_materials()))} "
                "(tables/sheet_materials.csv)"]
    if spec.back_mm > deck_width_mm:
        return [f"[ribs] back_mm = {spec.back_mm:g} reaches past the deck ([bowl] deck_width_mm = {deck_width_mm:g}): "
                "the ribs' tops stand under the deck"]
    return []


def _prototype(spec, slots, sides, piece, index: int, thickness: float, who: str):
    """A rib piece as a solid in its frame's own axes (x inward, y up, z along the lip),
    centred on the frame's plane: the profile's exact arc and lines, less its slots (at the
    angles ``slots``) and their dog-bones, within its joints' sides (:func:`fabkernel.parts.ribs.joint_sides`), extruded
    ``thickness``. Every frame's rib is this, placed (:func:`_frame_location`)."""
    from build123d import Edge, Face, Polyline, Solid, Vector, Wire

    from ..parts import checked_solid
    from ..parts.ribs import JOINT_CLEARANCE_MM, arc_point, profile_corners, slot_shape

    z0 = -thickness / 2.0
    v = lambda q: Vector(float(q[0]), float(q[1]), z0)  # noqa: E731

    def polygon(ring):
        return Solid.extrude(Face(Wire(Polyline(*[v(q) for q in ring], close=True))), Vector(0.0, 0.0, thickness))

    a, b = spec.angles()
    corners = profile_corners(spec)
    top = np.vstack([corners[1], arc_point(spec, spec.r_in, [0.5 * (a + b)])[0], corners[2]])
    wire = Wire([Edge.make_line(v(corners[0]), v(corners[1])), Edge.make_three_point_arc(v(top[0]), v(top[1]), v(top[2])),
                 Edge.make_line(v(corners[2]), v(corners[3])), Edge.make_line(v(corners[3]), v(corners[4])),
                 Edge.make_line(v(corners[4]), v(corners[0]))])
    solid = Solid.extrude(Face(wire), Vector(0.0, 0.0, thickness))
    lo, hi = piece.angles
    for sa in (x for x in slots if lo <= x <= hi):
        rect, centres = slot_shape(spec, sa, 5.0)
        cut = polygon(rect)
        for c in centres:
            cut = cut.fuse(Solid.make_cylinder(spec.bit_radius, thickness).moved(_shift(c, z0)))
        solid = solid.cut(cut)
    if index < len(sides):
        solid = solid & polygon(np.asarray(sides[index].exterior.coords)[:-1])
    if index > 0:
        grown = sides[index - 1].buffer(JOINT_CLEARANCE_MM, quad_segs=8)
        solid = solid.cut(polygon(np.asarray(grown.exterior.coords)[:-1]))
    return checked_solid(solid, who, "plywood")


def _shift(c, z):
    from build123d import Location

    return Location((float(c[0]), float(c[1]), float(z)))


def _frame_location(point, inward):
    """The frame's axes in the model: x inward, y up, z = x cross y (along the lip)."""
    from build123d import Location, Plane, Vector

    n = np.asarray(inward, float)
    return Location(Plane(Vector(*map(float, point)), Vector(*map(float, n)), Vector(float(n[1]), float(-n[0]), 0.0)))


def formwork(project, lip, shell) -> tuple[list[Part], list[Joint], dict, list[Finding]]:
    """The ribs' pieces and the battens under the shell round ``lip``, and the finding of how
    far the battens are set down."""
    from ..forms.transition import lip_edge
    from ..parts.battens import askew, batten_solid, excursions, reach_into_shell, seat
    from ..parts.ribs import (RibSpec, arc_point, batten_stations, joint_sides, make_rib, place, profile_polygon,
                              rib_clearance, rib_frames)

    ribs, bowl, sheets = project.section("ribs"), project.section("bowl"), project.section("sheets")
    row = tables.sheet_materials()[ribs.material]
    t_ply, rho_ply = float(row["thickness_mm"]), float(row["density_kg_m3"])
    # the lofted shell is its exact profile in every frame and strays from it between frames
    # by up to its loft deviation: within the rib's half thickness either side of the frame, by
    # about that share of the bay (the stray grows from nothing at the frame), taken twice over
    fr = shell.frames
    bays = np.diff(np.r_[fr.s, fr.s[0] + float(lip_edge(lip).length)])
    gap = math.ceil(EDGE_GAP_FACTOR * shell.loft_deviation_mm * t_ply / 2.0 / float(bays.min()) * 20.0 + 1.0) / 20.0
    spec = RibSpec(bowl.radius_mm, bowl.thickness_mm, ribs.back_mm, ribs.base_mm, bowl.deck_depth_mm, t_ply,
                   ribs.batten_height_mm, ribs.batten_spacing_mm, ribs.bit_radius_mm,
                   (sheets.length_mm, sheets.width_mm, sheets.margin_mm), ribs.fit_clearance_mm, edge_gap=gap)
    # a rib in the frames of the transition, where the lofted shell is the exact profile: in
    # every one but those whose rib would meet its neighbour's at the foot of a tight turn, and
    # the first, where the loft closes on itself and is not smooth (read back, the shell's back
    # strays 0.37 mm into a rib's thickness there, against 11 micrometres at the other frames)
    keep = rib_frames(spec, fr.points, fr.tangents, fr.inward, RIB_MIN_GAP_MM, first=1)
    P, T, N, s_kept = fr.points[keep], fr.tangents[keep], fr.inward[keep], np.asarray(fr.s, float)[keep]
    k = len(P)
    clear = min(rib_clearance(spec, P, T, N, i, (i + 1) % k) for i in range(k))
    slots = batten_stations(spec)
    centres = [place(p, n, arc_point(spec, spec.r_in + spec.batten_height / 2.0, slots)) for p, n in zip(P, N)]
    # a batten crossing a rib askew needs a wider slot: its section is wider in the rib's plane
    # and it moves sideways across the half thickness it runs in; and a straight batten flush
    # with the ribs' edges would reach into the shell's back where the lip turns away from it,
    # so every batten is set down by the most any reaches (and the loft's own deviation)
    phi = askew(centres, T)
    sink, sink_at = reach_into_shell(spec, lip_edge(lip), fr.sign, s_kept, P, N, slots)
    sink += shell.loft_deviation_mm
    # (and where a batten crosses a rib's faces, askew and twisted between its two seats, its
    # corners pass beyond its seat: the slot is widened and deepened by the most any does)
    set_down = math.ceil(max(sink, 0.0) * 2.0) / 2.0
    side, twist = excursions(spec, P, N, T, slots, t_ply, ribs.batten_height_mm, set_down)
    spec = replace(spec, slot_widening=math.ceil(max(side, 0.0) * 4.0 + 1.0) / 2.0,
                   slot_depth_extra=set_down + math.ceil(max(twist, 0.0) * 2.0 + 1.0) / 2.0)
    timber = tables.material("timber_c24")
    parts, joints = [], []
    # every frame's profile is the same (one radius, one thickness): one rib, made once and
    # placed in every frame
    rib = make_rib(spec, 0, "rib")
    body = profile_polygon(spec)
    sides = joint_sides(spec, body, rib.joints)
    protos = [_prototype(spec, rib.slots, sides, piece, i, t_ply, f"rib {piece.id}") for i, piece in enumerate(rib.pieces)]
    for i, (p, n) in enumerate(zip(P, N)):
        where = _frame_location(p, n)
        for piece, proto in zip(rib.pieces, protos):
            pid = f"rib-{i + 1:03d}" + piece.id[3:]
            area = piece.area / 1e6
            parts.append(Part(pid, "rib", row["name"], proto.moved(where), quantities={
                "thickness_mm": t_ply, "area_m2": area, "mass_kg": area * t_ply / 1000.0 * rho_ply, "count": 1},
                colour=tables.colour("rib"), fabrication={"outline": piece.outline, "material": ribs.material,
                                                          "frame": i, "angles_rad": piece.angles}))
        for a_, b_ in zip(rib.pieces, rib.pieces[1:]):
            joints.append(Joint(f"rib-{i + 1:03d}" + a_.id[3:], f"rib-{i + 1:03d}" + b_.id[3:], "puzzle",
                                tuple(place(p, n, arc_point(spec, spec.r_in, [a_.angles[1]]))[0])))
    hb = ribs.batten_height_mm
    for i in range(k):
        j = (i + 1) % k
        for s in range(len(slots)):
            bid = f"batten-{i + 1:03d}-{s + 1}"
            seats = tuple(seat(spec, P[r], N[r], slots[s], t_ply, hb, set_down) for r in (i, j))
            solid = batten_solid(*seats, bid)
            d = seats[1].mean(axis=0) - seats[0].mean(axis=0)
            d /= np.linalg.norm(d)
            mitres = [math.degrees(math.acos(min(1.0, abs(float(d @ t))))) for t in (T[i], T[j])]
            parts.append(Part(bid, "batten", timber.name, solid, f"{t_ply:g}x{hb:g}", quantities={
                # the stock it is cut from: its longest edge, seat corner to seat corner
                "cut_length_mm": float(np.linalg.norm(seats[1] - seats[0], axis=1).max()),
                "mitre_a_deg": mitres[0], "mitre_b_deg": mitres[1],
                "mass_kg": solid.volume / 1e9 * timber.density_kg_m3, "count": 1}, colour=tables.colour("batten")))
            held = rib.piece_at(slots[s]).id[3:]  # the same piece of every frame's rib
            joints += [Joint(bid, f"rib-{r + 1:03d}{held}", "screw", tuple(c[s])) for r, c in ((i, centres[i]), (j, centres[j]))]
    bay = float(np.diff(np.r_[s_kept, s_kept[0] + float(lip_edge(lip).length)]).max())
    found = Finding.of("bowl.batten_set_down", measured=set_down, limit=SET_DOWN_SHARE * bowl.thickness_mm,
                       location=sink_at, advice=(
        "the straight battens are set this far under the ribs' edges so that none enters the shell's back between "
        f"ribs up to {bay:.0f} mm apart: the concrete is as much thicker at the ribs; the "
        "set-down goes with the square of the ribs' spacing ([bowl] frame_spacing_mm)"))
    if found.measured <= found.limit:
        found = replace(found, severity=Severity.INFO)
    return parts, joints, {"ribs": k, "slots_per_rib": len(slots), "rib_spec": spec, "rib_pieces": len(rib.pieces),
                           "rib_clearance_mm": clear, "frames_without_rib": len(fr.points) - k,
                           "rib_edge_gap_mm": gap,
                           "slot_width_mm": spec.slot_width, "slot_depth_mm": spec.slot_depth,
                           "batten_set_down_mm": set_down, "batten_set_down_at": tuple(map(float, sink_at)),
                           "batten_askew_deg": math.degrees(phi)}, [found]
