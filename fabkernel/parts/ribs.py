"""The bowl's formwork ribs (thesis 4.3.4, Fig. 155): flat plywood profiles standing in frames
across the wall, on whose curved edge the battens and then the concrete are laid.

A rib is the bowl's section in its frame less the shell: the region between the shell's back
(the riding arc's concentric arc of radius r + t, on which the concrete lies) and a base line
``base`` mm under the shell's underside at the arc's foot, bounded behind the wall ``back`` mm
beyond the wall's back and at the top by the deck's underside (the deck's own formwork stands
there). Its curved edge is slotted for the battens, evenly along the arc, each slot as wide as
the plywood is thick (the battens are strips of that thickness set on edge) plus a fit
clearance, and as deep as a batten so that the batten's face is flush with the curved edge;
each slot's inner corners have dog-bones of the router bit's radius, so that a square batten
seats fully. A rib that does not fit the sheet is cut, along lines from the arc's centre half
way between two slots, into the fewest pieces that do; each cut is a puzzle joint, a dovetail
tab of one piece locked in a socket of the next, every corner of it rounded to the bit's
radius so that the router cuts it as drawn, the socket a fit clearance larger.

Everything is made in the frame's own plane first (``u`` inward from the lip, ``z`` up, the lip
at the origin, the riding arc's centre at (r, 0)), with shapely: the profile, less the slots and
their dog-bones, and the sides of the joints (:func:`joint_sides`), which the solids are cut
with too; :func:`place` puts a point of that plane into the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError

__all__ = ["Rib", "RibPiece", "RibSpec", "arc_point", "batten_stations", "joint_sides", "make_rib", "place",
           "profile_corners", "profile_polygon", "rib_clearance", "rib_frames", "slot_axes", "slot_shape"]

#: The ribs' arcs are drawn as chords this long (mm) at most; the flat patterns fit them back
#: with arcs.
RIB_STEP_MM = 10.0
#: A puzzle joint's dovetail (mm): its width at the cut, its width at its head, how far it
#: reaches into the next piece; and the wood it keeps from the rib's edges on either side.
TAB_NECK_MM = 50.0
TAB_HEAD_MM = 80.0
TAB_DEPTH_MM = 50.0
TAB_EDGE_MM = 40.0
#: A socket is this much (mm) larger than its tab all round: a push fit for plywood.
JOINT_CLEARANCE_MM = 0.2
#: The most pieces a rib is cut into to fit its sheet.
MAX_PIECES = 6
#: Wood a slot leaves before the rib's far edge (mm).
SLOT_WOOD_MM = 30.0


@dataclass(frozen=True)
class RibSpec:
    """What every rib shares (mm): the riding radius and shell thickness it carries, how far it
    reaches behind the wall's back and under the shell's foot (its base line), the deck's
    depth over its top, the plywood's thickness (the battens' too: they are strips of it set on
    edge), the battens' depth and spacing, the router bit's radius, and the sheet a piece must
    fit (length, width, its margin)."""

    radius: float
    thickness: float
    back: float
    base: float
    deck_depth: float
    sheet_thickness: float
    batten_height: float
    batten_spacing: float
    bit_radius: float
    sheet: tuple[float, float, float]
    #: a slot is this much wider than the plywood is thick: the batten slides in past the
    #: sheet's thickness tolerance
    fit_clearance: float = 1.0
    #: and this much more where battens cross the ribs askew (the formwork stage works it out
    #: for the most askew one)
    slot_widening: float = 0.0
    #: how much deeper a slot is than its batten: the battens are straight between ribs, and
    #: are set down so that none reaches into the shell's back between them
    slot_depth_extra: float = 0.0
    #: the curved edge stands this far off the shell's back: the lofted shell passes through
    #: the rib's frame exactly, and strays a little either side of it within the rib's thickness
    edge_gap: float = 0.0

    def __post_init__(self):
        for name in ("radius", "thickness", "back", "base", "deck_depth", "sheet_thickness", "batten_height",
                     "batten_spacing", "bit_radius"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"rib {name} {v!r}: give a positive length in mm")
        for name in ("fit_clearance", "slot_widening", "slot_depth_extra", "edge_gap"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"rib {name} {v!r}: give a length of 0 mm or more")
        if self.deck_depth >= self.r_in:
            raise InputError(f"rib: a deck {self.deck_depth:g} mm deep leaves no wall under it (radius + thickness "
                             f"{self.r_in:g} mm)")

    @property
    def back_radius(self) -> float:
        """The radius of the shell's back (the riding arc's concentric arc, r + t)."""
        return self.radius + self.thickness

    @property
    def r_in(self) -> float:
        """The radius of the rib's curved edge: the shell's back, and the edge's gap."""
        return self.back_radius + self.edge_gap

    @property
    def u_back(self) -> float:
        """The rib's back edge (u, mm: negative, behind the lip)."""
        return -(self.thickness + self.back)

    @property
    def z_base(self) -> float:
        """The base line the rib stands on (z, mm)."""
        return -(self.back_radius + self.base)

    @property
    def slot_width(self) -> float:
        return self.sheet_thickness + self.fit_clearance + self.slot_widening

    @property
    def slot_depth(self) -> float:
        return self.batten_height + self.slot_depth_extra

    def angles(self) -> tuple[float, float]:
        """The curved edge's ends (rad from the top, about the arc's centre): its top cut level
        with the deck's underside, its foot at the quarter turn."""
        return math.asin(self.deck_depth / self.r_in), math.pi / 2.0


@dataclass(frozen=True)
class RibPiece:
    """One piece as it is cut, in the frame's plane (mm): its outline (closed, counter-
    clockwise, the first point not repeated) and the range of angles (about the arc's centre)
    of its share of the rib, between its joints."""

    id: str
    outline: np.ndarray
    angles: tuple[float, float]

    @property
    def area(self) -> float:
        from shapely.geometry import Polygon

        return float(Polygon(self.outline).area)


@dataclass(frozen=True)
class Rib:
    """The rib of one frame: its pieces, the angles of its joints and of its slots."""

    frame: int
    pieces: tuple[RibPiece, ...]
    joints: tuple[float, ...]
    slots: tuple[float, ...]

    def piece_at(self, angle: float) -> RibPiece:
        """The piece that holds ``angle``."""
        return next(p for p in self.pieces if p.angles[0] <= angle <= p.angles[1])


def arc_point(spec: RibSpec, rad: float, th) -> np.ndarray:
    """Points (n, 2) of the frame's plane at radius ``rad`` about the riding arc's centre, at
    angles ``th`` (rad from the top)."""
    th = np.asarray(th, float)
    return np.column_stack([spec.radius - rad * np.cos(th), -rad * np.sin(th)])


def profile_corners(spec: RibSpec) -> np.ndarray:
    """The rib's five corners (5, 2), round its outline: the back edge's top under the deck, the
    curved edge's top and foot, the base line's front and back ends."""
    a, b = spec.angles()
    ends = arc_point(spec, spec.r_in, [a, b])
    return np.vstack([[[spec.u_back, -spec.deck_depth]], ends, [[spec.radius, spec.z_base], [spec.u_back, spec.z_base]]])


def profile_polygon(spec: RibSpec):
    """The whole rib before its slots and joints: the curved edge from the deck's underside to
    the arc's foot, down to the base line, back along it, up the back edge."""
    from shapely.geometry import Polygon

    a, b = spec.angles()
    n = max(int(math.ceil((b - a) * spec.r_in / RIB_STEP_MM)), 2)
    arc = arc_point(spec, spec.r_in, np.linspace(a, b, n + 1))
    corners = profile_corners(spec)
    return Polygon(np.vstack([corners[:1], arc, corners[3:]]))


def slot_axes(angle: float) -> tuple[np.ndarray, np.ndarray]:
    """At a slot's angle, in the frame's plane: the radial direction outward (away from the
    arc's centre, into the rib) and the arc's direction towards the foot."""
    return np.array([-math.cos(angle), -math.sin(angle)]), np.array([math.sin(angle), -math.cos(angle)])


def slot_shape(spec: RibSpec, angle: float, beyond: float) -> tuple[np.ndarray, np.ndarray]:
    """A slot as it is cut (frame plane, mm): its rectangle's corners (4, 2), from ``beyond``
    mm inside the curved edge (so that it opens cleanly) to its bottom in the rib, and the
    centres (2, 2) of its dog-bones, circles of the bit's radius: the bit driven into each of
    the slot's inner corners until its circle meets it."""
    w, h, rho = spec.slot_width, spec.slot_depth, spec.bit_radius
    radial, tang = slot_axes(angle)
    mouth = arc_point(spec, spec.r_in, [angle])[0]
    bottom = mouth + h * radial
    near = mouth - beyond * radial
    corners = np.array([bottom - w / 2 * tang, bottom + w / 2 * tang, near + w / 2 * tang, near - w / 2 * tang])
    centres = np.array([bottom + sgn * w / 2 * tang - rho / math.sqrt(2.0) * (sgn * tang + radial)
                        for sgn in (-1.0, 1.0)])
    return corners, centres


def _slots(spec: RibSpec, angles):
    """The slots' and dog-bones' shapes (to take from the profile)."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    out = []
    for s in angles:
        corners, centres = slot_shape(spec, s, 2.0)
        out.append(Polygon(corners))
        out += [Point(*c).buffer(spec.bit_radius, quad_segs=16) for c in centres]
    return unary_union(out)


def batten_stations(spec: RibSpec) -> tuple[float, ...]:
    """The slots' angles: as many as keep the battens at most their spacing apart along the
    curved edge, evenly, the end ones half a spacing in from its ends."""
    a, b = spec.angles()
    n = max(int(math.ceil((b - a) * spec.r_in / spec.batten_spacing)), 1)
    step = (b - a) / n
    return tuple(float(a + (k + 0.5) * step) for k in range(n))


def _reach(spec: RibSpec, profile, angle: float) -> float:
    """How far (mm) the rib reaches from its curved edge along the line from the arc's centre
    at ``angle``."""
    from shapely.geometry import LineString

    centre = np.array([spec.radius, 0.0])
    far = arc_point(spec, 10.0 * spec.r_in + 10.0 * (spec.back + spec.base), [angle])[0]
    return float(LineString([centre, far]).intersection(profile).length)


def _wedge(spec: RibSpec, a: float, b: float):
    """Everything of the frame's plane between the angles ``a`` and ``b`` about the arc's centre."""
    from shapely.geometry import Polygon

    big = 10.0 * spec.r_in + 10.0 * (spec.back + spec.base)
    th = np.linspace(a, b, 64)
    return Polygon(np.vstack([[[spec.radius, 0.0]], arc_point(spec, big, th)]))


def _round(poly, rho: float):
    """Every corner of ``poly`` rounded to the radius ``rho``: the convex ones, and the
    concave ones a router's bit of that radius leaves."""
    return poly.buffer(rho, quad_segs=8).buffer(-2.0 * rho, quad_segs=8).buffer(rho, quad_segs=8)


def joint_sides(spec: RibSpec, profile, joints) -> list:
    """For each joint angle, the side of the frame's plane before it (the smaller angles) with
    the joint's dovetail tab reaching across it, every corner rounded to the bit's radius: the
    piece between two joints is the profile within the second side and outside the first (that
    one grown by the clearance: the socket)."""
    from shapely.geometry import Polygon

    a, b = spec.angles()
    sides = []
    for c in joints:
        radial, tang = slot_axes(c)
        reach = _reach(spec, profile, c)
        if reach < TAB_HEAD_MM + 2.0 * TAB_EDGE_MM:
            raise InputError(f"rib: a joint at {math.degrees(c):.1f} degrees from the top has {reach:.0f} mm of rib "
                             f"across it, too little for its {TAB_HEAD_MM:g} mm dovetail; give a larger [ribs] "
                             "back_mm or base_mm")
        m = arc_point(spec, spec.r_in + reach / 2.0, [c])[0]
        tab = Polygon([m - TAB_NECK_MM / 2 * radial - tang, m + TAB_NECK_MM / 2 * radial - tang,
                       m + TAB_NECK_MM / 2 * radial, m + TAB_HEAD_MM / 2 * radial + TAB_DEPTH_MM * tang,
                       m - TAB_HEAD_MM / 2 * radial + TAB_DEPTH_MM * tang, m - TAB_NECK_MM / 2 * radial])
        sides.append(_round(_wedge(spec, a - 0.5, c).union(tab), spec.bit_radius))
    return sides


def _fits(poly, sheet: tuple[float, float, float]) -> bool:
    from shapely import minimum_rotated_rectangle

    L, W, m = sheet
    rect = np.asarray(minimum_rotated_rectangle(poly).exterior.coords)[:3]
    sides = sorted([np.linalg.norm(rect[1] - rect[0]), np.linalg.norm(rect[2] - rect[1])])
    return sides[1] <= L - 2 * m and sides[0] <= W - 2 * m


def _ring(poly) -> np.ndarray:
    from shapely.geometry import Polygon
    from shapely.geometry.polygon import orient

    if not isinstance(poly, Polygon) or poly.is_empty or poly.interiors:
        raise GeometryError("rib: a piece came out in several parts or with a hole; give a larger [ribs] back_mm or "
                            "base_mm")
    return np.asarray(orient(poly, 1.0).exterior.coords)[:-1]


def pieces_of(spec: RibSpec, profile, joints) -> list:
    """The profile (a shapely polygon) cut at the joint angles into its pieces, in order."""
    sides = joint_sides(spec, profile, joints)
    out, before = [], None
    for side in sides + [None]:
        piece = profile if side is None else profile.intersection(side)
        if before is not None:
            piece = piece.difference(before.buffer(JOINT_CLEARANCE_MM, quad_segs=8))
        out.append(piece)
        before = side
    return out


def make_rib(spec: RibSpec, frame: int, id_prefix: str) -> Rib:
    """The rib of frame ``frame``: the profile less its slots, cut with puzzle joints half way
    between slots into the fewest pieces that fit the sheet."""
    a, b = spec.angles()
    slots = batten_stations(spec)
    profile = profile_polygon(spec)
    for s in slots:
        if _reach(spec, profile, s) < spec.slot_depth + SLOT_WOOD_MM:
            raise InputError(f"rib: a slot {spec.slot_depth:g} mm deep at {math.degrees(s):.1f} degrees from the top "
                             f"leaves less than {SLOT_WOOD_MM:g} mm of rib; give a larger [ribs] back_mm or base_mm, "
                             "or lower battens")
    body = profile.difference(_slots(spec, slots))
    for k in range(1, MAX_PIECES + 1):
        # joints half way between the slots nearest each k-th share of the arc
        joints = []
        for j in range(1, k):
            want = a + (b - a) * j / k
            i = int(np.clip(np.searchsorted(slots, want), 1, len(slots) - 1)) if len(slots) > 1 else 0
            joints.append(0.5 * (slots[i - 1] + slots[i]) if len(slots) > 1 else want)
        if len(set(joints)) < len(joints):
            continue
        polys = pieces_of(spec, body, joints)
        if all(_fits(p, spec.sheet) for p in polys):
            break
    else:
        raise InputError(f"rib of frame {frame}: no cut into {MAX_PIECES} pieces fits the sheet "
                         f"({spec.sheet[0]:g} x {spec.sheet[1]:g} mm); give a larger sheet or a smaller rib")
    ends = [a] + joints + [b]
    pieces = tuple(RibPiece(f"{id_prefix}-{n}" if k > 1 else id_prefix, _ring(p), (s0, s1))
                   for n, (p, s0, s1) in enumerate(zip(polys, ends, ends[1:]), 1))
    return Rib(frame, pieces, tuple(joints), slots)


def place(point, inward, q: np.ndarray) -> np.ndarray:
    """Points ``q`` (n, 2) of a frame's plane (u inward, z up) in the model: the frame's lip
    ``point`` and unit ``inward`` normal (plan)."""
    q = np.atleast_2d(np.asarray(q, float))
    p, n = np.asarray(point, float), np.asarray(inward, float)
    return p + q[:, :1] * n + q[:, 1:2] * np.array([0.0, 0.0, 1.0])


def rib_clearance(spec, P, T, N, i: int, j: int) -> float:
    """The clearance (mm) between the ribs of frames ``i`` and ``j``: how far each lies beyond
    the other's face (each rib the plywood's thickness about its frame's plane). The distance
    to a plane is least at a corner of the rib's convex hull, so those are measured: on the
    lip's tight turns the frames' planes converge at the arc's foot, on its outward turns
    behind the wall."""
    hull = profile_corners(spec)
    return min(float(((place(P[b], N[b], hull) - P[a]) @ t).min()) - spec.sheet_thickness
               for a, b, t in ((i, j, T[i]), (j, i, -T[j])))


def rib_frames(spec, P, T, N, min_gap: float, first: int = 0) -> list[int]:
    """The frames that carry a rib: from ``first``, every one in turn whose rib stays
    ``min_gap`` (mm) clear of the last rib's (and the last of the first's, round the loop)."""
    keep = [first]
    for i in range(first + 1, len(P)):
        if rib_clearance(spec, P, T, N, keep[-1], i) >= min_gap:
            keep.append(i)
    while len(keep) > 2 and rib_clearance(spec, P, T, N, keep[-1], keep[0]) < min_gap:
        keep.pop()
    return keep
