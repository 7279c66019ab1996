"""The bowl's formwork (thesis 4.3.4, Fig. 155): plywood ribs in frames across the wall, and the
timber battens that join them, on which the concrete is placed.

Each rib is a curved band in the plane of a frame across the lip: its inner edge is the
shell's back (the riding arc's concentric arc of radius r + t, on which the concrete lies), its
outer edge ``depth`` mm beyond; its top end is cut level with the deck's underside (the deck's
own formwork stands there) and its bottom end stands on the sub-base under the flat bottom.
Along its outer edge it is slotted for the battens, evenly along the arc, each slot as deep as
its batten so the batten's face is flush; each slot's inner corners have dog-bones of the
router bit's radius, so that a square batten seats fully. A band that does not fit the sheet
is cut between slots into the fewest pieces that do, each joint covered by a fish plate of the
same plywood screwed across it on one face.

Everything is made in the frame's own plane first (``u`` inward from the lip, ``z`` up, the lip
at the origin, the riding arc's centre at (r, 0)), with shapely: the band, less the slots and
their dog-bones; :func:`place` puts a point of that plane into the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError

__all__ = ["Rib", "RibPiece", "RibSpec", "arc_point", "batten_stations", "make_rib", "place", "slot_axes", "slot_shape"]

#: The ribs' arcs are drawn as chords this long (mm) at most; the flat patterns fit them back
#: with arcs.
RIB_STEP_MM = 10.0
#: A slot is at least this much wider than its batten (mm): the batten slides in past the
#: plywood's thickness tolerance (RibSpec.slot_clearance, widened where battens run askew).
SLOT_CLEARANCE_MM = 2.0
#: A fish plate keeps this far (mm along the outer edge) from the slots on either side.
PLATE_CLEAR_MM = 20.0
#: The most pieces a rib is cut into to fit its sheet.
MAX_PIECES = 6


@dataclass(frozen=True)
class RibSpec:
    """What every rib shares (mm): the riding radius and shell thickness it carries, its depth,
    the deck's depth over its top, the battens' section and spacing, the router bit's radius,
    the fish plates' length, and the sheet a piece must fit (length, width, its margin)."""

    radius: float
    thickness: float
    depth: float
    deck_depth: float
    batten_width: float
    batten_height: float
    batten_spacing: float
    bit_radius: float
    plate_length: float
    sheet: tuple[float, float, float]
    #: how much wider a slot is than its batten (the battens cross the ribs askew where the lip
    #: turns: the formwork stage widens the slots for the most askew one)
    slot_clearance: float = 2.0
    #: how much deeper a slot is than its batten, for the same reason (the batten's face stays
    #: flush with the rib's outer edge in the rib's mid-plane)
    slot_depth_extra: float = 0.0

    def __post_init__(self):
        for name in ("radius", "thickness", "depth", "deck_depth", "batten_width", "batten_height", "batten_spacing",
                     "bit_radius", "plate_length"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"rib {name} {v!r}: give a positive length in mm")
        if self.batten_height >= self.depth:
            raise InputError(f"rib: a batten {self.batten_height:g} mm high takes the whole rib depth {self.depth:g} mm; "
                             "give a deeper rib or a lower batten")

    @property
    def r_in(self) -> float:
        return self.radius + self.thickness

    @property
    def r_out(self) -> float:
        return self.r_in + self.depth

    def angles(self) -> tuple[float, float]:
        """The band's ends (rad from the top): its top cut level with the deck's underside."""
        return math.asin(min(self.deck_depth / self.r_out, 1.0)), math.pi / 2.0


@dataclass(frozen=True)
class RibPiece:
    """One piece as it is cut, in the frame's plane (mm): its outline (closed, counter-
    clockwise, the first point not repeated), its angle range, and whether it is a fish plate
    (screwed on the rib's face over a joint) rather than a piece of the rib."""

    id: str
    outline: np.ndarray
    angles: tuple[float, float]
    plate: bool = False

    @property
    def area(self) -> float:
        from shapely.geometry import Polygon

        return float(Polygon(self.outline).area)


@dataclass(frozen=True)
class Rib:
    """The rib of one frame: its pieces (and fish plates) and the angles of its slots."""

    frame: int
    pieces: tuple[RibPiece, ...]
    slots: tuple[float, ...]

    def piece_at(self, angle: float) -> RibPiece:
        """The piece of the rib (not a plate) that holds ``angle``."""
        return next(p for p in self.pieces if not p.plate and p.angles[0] <= angle <= p.angles[1])


def arc_point(spec: RibSpec, rad: float, th) -> np.ndarray:
    """Points (n, 2) of the frame's plane at radius ``rad`` about the riding arc's centre, at
    angles ``th`` (rad from the top)."""
    th = np.asarray(th, float)
    return np.column_stack([spec.radius - rad * np.cos(th), -rad * np.sin(th)])


def _band(spec: RibSpec, a: float, b: float):
    """The band between the angles ``a`` and ``b``, below the deck's underside (a level top
    edge where the band reaches up to it)."""
    from shapely.geometry import Polygon, box

    n = max(int(math.ceil((b - a) * spec.r_out / RIB_STEP_MM)), 2)
    th = np.linspace(a, b, n + 1)
    ring = np.vstack([arc_point(spec, spec.r_in, th), arc_point(spec, spec.r_out, th[::-1])])
    big = 10.0 * spec.r_out
    return Polygon(ring).intersection(box(-big, -big, big, -spec.deck_depth))


def slot_axes(angle: float) -> tuple[np.ndarray, np.ndarray]:
    """At a slot's angle, in the frame's plane: the radial direction outward (away from the
    arc's centre) and the arc's direction towards the bottom."""
    return np.array([-math.cos(angle), -math.sin(angle)]), np.array([math.sin(angle), -math.cos(angle)])


def slot_shape(spec: RibSpec, angle: float, beyond: float) -> tuple[np.ndarray, np.ndarray]:
    """A slot as it is cut (frame plane, mm): its rectangle's corners (4, 2), reaching
    ``beyond`` mm past the outer edge so it opens cleanly, and the centres (2, 2) of its
    dog-bones, circles of the bit's radius: the bit driven into each inner corner until its
    circle meets it."""
    w, h, rho = spec.batten_width + spec.slot_clearance, spec.batten_height + spec.slot_depth_extra, spec.bit_radius
    radial, tang = slot_axes(angle)
    mouth = arc_point(spec, spec.r_out, [angle])[0]
    bottom = mouth - h * radial
    far = mouth + beyond * radial
    corners = np.array([bottom - w / 2 * tang, bottom + w / 2 * tang, far + w / 2 * tang, far - w / 2 * tang])
    centres = np.array([bottom + sgn * w / 2 * tang - rho / math.sqrt(2.0) * (sgn * tang - radial) for sgn in (-1.0, 1.0)])
    return corners, centres


def _slots(spec: RibSpec, angles):
    """The slots' and dog-bones' shapes (to take from the band)."""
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
    outer edge, evenly, the end ones half a spacing in from the rib's ends."""
    a, b = spec.angles()
    n = max(int(math.ceil((b - a) * spec.r_out / spec.batten_spacing)), 1)
    step = (b - a) / n
    return tuple(float(a + (k + 0.5) * step) for k in range(n))


def _fits(poly, sheet: tuple[float, float, float]) -> bool:
    from shapely import minimum_rotated_rectangle

    L, W, m = sheet
    rect = np.asarray(minimum_rotated_rectangle(poly).exterior.coords)[:3]
    sides = sorted([np.linalg.norm(rect[1] - rect[0]), np.linalg.norm(rect[2] - rect[1])])
    return sides[1] <= L - 2 * m and sides[0] <= W - 2 * m


def _ring(poly) -> np.ndarray:
    from shapely.geometry import Polygon
    from shapely.geometry.polygon import orient

    if not isinstance(poly, Polygon) or poly.is_empty:
        raise GeometryError("rib: a piece came out in several parts; give a deeper rib or a smaller batten")
    return np.asarray(orient(poly, 1.0).exterior.coords)[:-1]


def make_rib(spec: RibSpec, frame: int, id_prefix: str) -> Rib:
    """The rib of frame ``frame``: the band less its slots, cut between slots into the fewest
    pieces that fit the sheet, with a fish plate over every joint."""
    a, b = spec.angles()
    slots = batten_stations(spec)
    cut = _slots(spec, slots)
    gap = (slots[1] - slots[0]) if len(slots) > 1 else (b - a)
    for k in range(1, MAX_PIECES + 1):
        # joints half way between the slots nearest each k-th share of the arc
        joints = []
        for j in range(1, k):
            want = a + (b - a) * j / k
            i = int(np.clip(np.searchsorted(slots, want), 1, len(slots) - 1)) if len(slots) > 1 else 0
            joints.append(0.5 * (slots[i - 1] + slots[i]) if len(slots) > 1 else want)
        ends = [a] + joints + [b]
        polys = [_band(spec, s0, s1).difference(cut) for s0, s1 in zip(ends, ends[1:])]
        if all(_fits(p, spec.sheet) for p in polys):
            break
    else:
        raise InputError(f"rib of frame {frame}: no cut into {MAX_PIECES} pieces fits the sheet "
                         f"({spec.sheet[0]:g} x {spec.sheet[1]:g} mm); give a larger sheet or a shallower rib")
    pieces = [RibPiece(f"{id_prefix}-{n}" if k > 1 else id_prefix, _ring(p), (s0, s1))
              for n, (p, s0, s1) in enumerate(zip(polys, ends, ends[1:]), 1)]
    room = gap * spec.r_out - spec.batten_width - spec.slot_clearance - 2 * PLATE_CLEAR_MM
    half = min(spec.plate_length, room) / 2.0 / spec.r_out
    if joints and half * 2.0 * spec.r_out < 2.0 * spec.depth:
        raise InputError(f"rib of frame {frame}: a fish plate has {2 * half * spec.r_out:.0f} mm between the slots, "
                         f"less than twice the rib depth; give a wider batten spacing")
    for n, j in enumerate(joints, 1):
        plate = _band(spec, j - half, j + half)
        pieces.append(RibPiece(f"{id_prefix}-plate-{n}", _ring(plate.difference(cut)), (j - half, j + half), True))
    return Rib(frame, tuple(pieces), slots)


def place(point, inward, q: np.ndarray) -> np.ndarray:
    """Points ``q`` (n, 2) of a frame's plane (u inward, z up) in the model: the frame's lip
    ``point`` and unit ``inward`` normal (plan)."""
    q = np.atleast_2d(np.asarray(q, float))
    p, n = np.asarray(point, float), np.asarray(inward, float)
    return p + q[:, :1] * n + q[:, 1:2] * np.array([0.0, 0.0, 1.0])
