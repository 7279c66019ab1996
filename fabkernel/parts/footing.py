"""Telescopic footings (thesis 4.2.3 "The Footings", 4.2.4 "Footing", Fig. 125 and 132).

One design serves every support of a climber: a circular base plate on the ground, a sleeve
(CHS) welded upright on it, a post (a smaller CHS) sliding in the sleeve, and at the top a ring
made of a sphere centred at the support point minus the edge tubes it joins (and minus the post,
which it receives in a socket). The post is set to height on site and fixed (welded or pinned;
the fixing is not modelled), so the same four parts fit every support height in the design's
range.

Heights (z up, mm)::

    ground_z                          plate bottom
    ground_z + plate_thickness        plate top = sleeve bottom
    ground_z + plate_thickness + Ls   sleeve top
    support_z - post_drop             post top (inside the ring)
    support_z                         ring centre (on the edge tube axes)

``overlap`` = sleeve top - post bottom. It must stay in [min_overlap, max_overlap]: at least
:data:`MIN_OVERLAP_OF_OD` post diameters for a stiff joint; at most so much that the post
bottom stays :data:`END_STOP_MM` above the plate and the ring clears the sleeve top by
:data:`RING_CLEARANCE_MM`. This gives the range of support heights above the ground one design
covers (:meth:`FootingDesign.height_range`); :meth:`FootingDesign.covering` sizes a design for a
list of support heights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Sequence

from fabkernel.datafiles import package_csv
from fabkernel import tables
from fabkernel.errors import GeometryError, InputError
from fabkernel.model import GROUND, Joint, Part, round_trips

from . import (
    ZERO_VOLUME_FRACTION,
    checked_solid,
    common_volume,
    finite,
    hollow_rod,
    mass_kg,
    piece_containing,
    point3,
    positive,
    rod,
    section_of,
    solids_of,
)

#: Shortest engagement of post in sleeve, in post diameters: a telescopic joint under a bending
#: load needs about 2 diameters of overlap so that the play does not let the post wobble.
MIN_OVERLAP_OF_OD = 2.0

#: The post bottom stays this far (mm) above the base plate at full insertion: room for the
#: weld bead at the sleeve foot and for dirt.
END_STOP_MM = 10.0

#: Gap (mm) between the ring and the sleeve top at the lowest setting: room to weld the post.
RING_CLEARANCE_MM = 10.0

#: The post top sits this fraction of the ring radius below the ring centre: deep enough in
#: the socket to weld, and for the default ring (radius = edge OD) exactly at the underside of a
#: horizontal edge tube.
POST_DROP_OF_RING_RADIUS = 0.5

#: Height tolerance (mm) added on both sides of the support heights by :meth:`covering`: site
#: levels and the pour of the ground vary by this much, the telescope takes it up.
SITE_ALLOWANCE_MM = 25.0

#: Lengths chosen by :meth:`covering` are rounded up to this (mm): saw-cut stock lengths.
LENGTH_STEP_MM = 5.0

MATERIAL_PLATE = tables.material("steel_plate").name
MATERIAL_TUBE = tables.material("steel_chs").name
MATERIAL_RING = tables.material("steel_bar").name
COLOUR = tables.colour("footing_plate")

_CSV = "footing_sizes.csv"


@dataclass(frozen=True)
class _SizeRow:
    edge_od: float
    post: str
    sleeve: str
    plate_diameter: float
    plate_thickness: float


@cache
def _size_rows() -> tuple[_SizeRow, ...]:
    rows = []
    for r in package_csv("fabkernel.parts", f"data/{_CSV}"):
        rows.append(
            _SizeRow(
                float(r["edge_od_mm"]), r["post"], r["sleeve"], float(r["plate_diameter_mm"]), float(r["plate_thickness_mm"])
            )
        )
    return tuple(sorted(rows, key=lambda r: r.edge_od))


@dataclass(frozen=True)
class FootingDesign:
    """One telescopic footing design (lengths in mm).

    ``min_overlap`` / ``max_overlap`` default to the limits in the module docstring; given
    values are checked against them.
    """

    plate_diameter: float
    plate_thickness: float
    sleeve: tables.CHS
    sleeve_length: float
    post: tables.CHS
    post_length: float
    ring_radius: float
    min_overlap: float | None = None
    max_overlap: float | None = None
    name: str = field(default="footing")

    def __post_init__(self):
        w = f"footing design {self.name!r}"
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        for k in ("plate_diameter", "plate_thickness", "sleeve_length", "post_length", "ring_radius"):
            set_(k, positive(getattr(self, k), f"{w} {k}"))
        set_("sleeve", section_of(self.sleeve, f"{w} sleeve"))
        set_("post", section_of(self.post, f"{w} post"))
        if self.post.od >= 2 * self.sleeve.inner_radius:
            raise InputError(
                f"{w}: post {self.post.name} (od {self.post.od:g} mm) does not slide in sleeve {self.sleeve.name} "
                f"(id {2 * self.sleeve.inner_radius:g} mm); pick a sleeve with a larger inside diameter"
            )
        if self.plate_diameter <= self.sleeve.od:
            raise InputError(
                f"{w}: plate_diameter {self.plate_diameter:g} mm must exceed the sleeve od {self.sleeve.od:g} mm"
            )
        if self.ring_radius <= self.post.radius:
            raise InputError(
                f"{w}: ring_radius {self.ring_radius:g} mm must exceed the post radius {self.post.radius:g} mm"
            )
        lo_limit = MIN_OVERLAP_OF_OD * self.post.od
        hi_limit = self._overlap_limit()
        lo = lo_limit if self.min_overlap is None else positive(self.min_overlap, f"{w} min_overlap")
        hi = hi_limit if self.max_overlap is None else positive(self.max_overlap, f"{w} max_overlap")
        if hi > hi_limit + 1e-9:
            raise InputError(
                f"{w}: max_overlap {hi:g} mm is more than the {hi_limit:g} mm the sleeve and post lengths allow; "
                "lengthen them or lower max_overlap"
            )
        if lo > hi:
            raise InputError(
                f"{w}: min_overlap {lo:g} mm exceeds max_overlap {hi:g} mm (sleeve {self.sleeve_length:g}, "
                f"post {self.post_length:g} mm); lengthen sleeve and post"
            )
        set_("min_overlap", lo)
        set_("max_overlap", hi)

    @property
    def post_drop(self) -> float:
        """Post top below the ring centre (mm)."""
        return POST_DROP_OF_RING_RADIUS * self.ring_radius

    def _overlap_limit(self) -> float:
        by_sleeve = self.sleeve_length - END_STOP_MM
        # sleeve top <= ring bottom - clearance  <=>  overlap <= Lp - (R - drop) - clearance
        by_ring = self.post_length - (self.ring_radius - self.post_drop) - RING_CLEARANCE_MM
        return min(by_sleeve, by_ring)

    def _stack(self) -> float:
        return self.plate_thickness + self.sleeve_length + self.post_length + self.post_drop

    def height_range(self) -> tuple[float, float]:
        """Lowest and highest support height above the ground (mm) the telescope reaches."""
        s = self._stack()
        return s - self.max_overlap, s - self.min_overlap

    def overlap_at(self, height: float) -> float:
        """Engagement of post in sleeve (mm) for a support ``height`` above the ground."""
        return self._stack() - height

    @classmethod
    def for_edge(cls, edge_section, sleeve_length: float, post_length: float, **kw) -> "FootingDesign":
        """Design with the sections and plate of ``footing_sizes.csv`` for the edge tube's OD."""
        edge = section_of(edge_section, "footing edge section")
        rows = [r for r in _size_rows() if abs(r.edge_od - edge.od) < 1e-9]
        if not rows:
            listed = ", ".join(f"{r.edge_od:g}" for r in _size_rows())
            raise InputError(
                f"footing sizes: no row for edge tube od {edge.od:g} mm in {_CSV}; edge ods listed: {listed} "
                "(add a row, or build FootingDesign(...) with explicit sizes)"
            )
        row = rows[0]
        kw.setdefault("ring_radius", edge.od)
        return cls(
            plate_diameter=row.plate_diameter,
            plate_thickness=row.plate_thickness,
            sleeve=tables.chs(row.sleeve),
            sleeve_length=sleeve_length,
            post=tables.chs(row.post),
            post_length=post_length,
            **kw,
        )

    @classmethod
    def covering(
        cls, heights: Sequence[float], edge_section, *, allowance: float = SITE_ALLOWANCE_MM, name: str = "footing",
        sleeve_top: float = 0.0,
    ) -> "FootingDesign":
        """The shortest design (equal sleeve and post lengths) whose range holds every height.

        Every height (mm, support above ground) is widened by ``allowance`` both ways. The
        sleeve's top (its clamp) reaches at least ``sleeve_top`` above the ground: a plate set on
        the base under a surfacing keeps its telescope above the fill, where it can be adjusted.
        InputError when no single telescope reaches from the lowest to the highest.
        """
        hs = [finite(h, f"footing height {i}") for i, h in enumerate(heights)]
        if not hs:
            raise InputError("footing heights: the list is empty; give the height of every support")
        allowance = positive(allowance, "footing allowance", allow_zero=True)
        lo, hi = min(hs) - allowance, max(hs) + allowance
        probe = cls.for_edge(edge_section, 1e4, 1e4, name=name)
        tp, drop, r = probe.plate_thickness, probe.post_drop, probe.ring_radius
        min_o = MIN_OVERLAP_OF_OD * probe.post.od
        # with L = Ls = Lp: max_overlap = L - k, k = max(END_STOP, R - drop + clearance)
        k = max(END_STOP_MM, r - drop + RING_CLEARANCE_MM)
        need = max((hi - tp - drop + min_o) / 2.0, min_o + k)  # reach the top, keep min <= max overlap
        need = max(need, finite(sleeve_top, "footing sleeve_top") - tp)  # the clamp out of the fill
        room = lo - tp - drop - k  # still short enough for the lowest
        length = math.ceil(need / LENGTH_STEP_MM - 1e-9) * LENGTH_STEP_MM
        if length > room + 1e-9:
            length = need
        if length > room + 1e-9:
            reach_lo = tp + drop + k + need
            raise InputError(
                f"footing heights {min(hs):.0f}..{max(hs):.0f} mm (+-{allowance:g} mm site allowance) cannot be reached "
                f"by one telescopic footing: one that reaches {hi:.0f} mm cannot go lower than {reach_lo:.0f} mm, "
                f"but {lo:.0f} mm is needed (its sleeve reaching {sleeve_top:.0f} mm); split the supports into two "
                "designs, or lift the structure"
            )
        return cls.for_edge(edge_section, length, length, name=name)


#: Pole directions tried for the ring's sphere. A boolean whose tube passes through the sphere's
#: pole or along its seam can give an invalid B-rep; a sphere turned another way cuts cleanly.
_POLE_DIRECTIONS = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.3, 0.5, 0.81), (-0.62, 0.24, 0.75), (0.0, 0.0, 1.0))


def _poles(directions) -> list[tuple[tuple[float, float, float], tuple[float, float, float] | None]]:
    """(pole, seam direction) pairs to try for the ring's sphere: first, for each joined tube's
    direction, a pole square to it and to the post (the tube crosses the sphere's equator, the
    post its side) with the seam turned up, away from both; then :data:`_POLE_DIRECTIONS`.
    A sphere whose pole or seam a tube passes through can pass BRepCheck and still come back
    from a STEP file with a face on the wrong side (seen: a ring 24 % too large on reading)."""
    import numpy as np

    out = []
    z = np.array([0.0, 0.0, 1.0])
    for d in directions:
        t = np.asarray(d, float)
        pole = np.cross(t, z)
        if np.linalg.norm(pole) < 1e-6:
            continue
        pole /= np.linalg.norm(pole)
        seam = np.cross(pole, t)
        seam = seam if seam[2] >= 0 else -seam
        out.append((tuple(pole), tuple(seam / np.linalg.norm(seam))))
    return out + [(p, None) for p in _POLE_DIRECTIONS]


def _ring(sphere, centre, radius: float, tubes, socket, who: str, directions=()):
    """Sphere minus tubes and post socket, as a valid solid; plugs left in tube bores dropped.
    Of the spheres turned each way (:func:`_poles`), the first whose ring also comes back whole
    from a STEP file is taken (else the first valid one: the STEP read-back tests then say so)."""
    from build123d import Plane, Solid

    from fabkernel.model import shape_is_valid

    first = None
    for pole, seam in _poles(directions):
        plane = Plane(origin=centre, z_dir=pole) if seam is None else Plane(origin=centre, x_dir=seam, z_dir=pole)
        ball = Solid.make_sphere(radius, plane)
        sols = solids_of(ball.cut(*tubes, socket))
        if not sols:
            raise InputError(f"{who}: the joined tubes swallow the ring; increase ring_radius ({radius:g} mm)")
        ring = max(sols, key=lambda s: s.volume)
        if shape_is_valid(ring):
            if round_trips(ring):
                return checked_solid(ring, who, "ring")
            if first is None:
                first = ring
    if first is not None:
        return checked_solid(first, who, "ring")
    raise GeometryError(f"{who}: OCC could not cut the ring (radius {radius:g} mm) by the joined tubes; change ring_radius")


def make_footing(design: FootingDesign, support_point, ground_z: float, joined_tubes=(), *, id: str,
                 tube_directions=()) -> list[Part]:
    """The four parts of the footing under ``support_point``: plate, sleeve, post, ring.

    ``joined_tubes`` are the build123d Solids of the edge tubes meeting at the support (hollow
    tubes or their solid envelopes; the ring keeps only the material outside them);
    ``tube_directions``, their axes' directions there, turn the ring's sphere so that no tube
    runs through its pole or seam. Part ids are
    ``{id}-plate``, ``{id}-sleeve``, ``{id}-post``, ``{id}-ring``; the post carries the footing's
    ``height_mm`` (support above ground), ``overlap_mm`` and ``extension_mm`` (post top above
    the sleeve top), which the site sets.
    """
    from build123d import Plane, Solid

    if not isinstance(design, FootingDesign):
        raise InputError(f"footing {id}: design {design!r} is not a FootingDesign")
    who = id if str(id).startswith("footing") else f"footing {id}"
    if not isinstance(id, str) or not id or any(c.isspace() for c in id):
        raise InputError(f"part id {id!r} must be a non-empty string without spaces")
    x, y, zs = point3(support_point, f"{who} support_point")
    g = finite(ground_z, f"{who} ground_z")
    h = zs - g
    lo, hi = design.height_range()
    if not lo - 1e-9 <= h <= hi + 1e-9:
        raise InputError(
            f"{who}: height {h:.1f} mm (support z {zs:g} - ground z {g:g}) is outside the telescopic range "
            f"{lo:.1f}..{hi:.1f} mm of design {design.name!r}; size the design with FootingDesign.covering() "
            "on all support heights, or move the support"
        )
    tubes = [joined_tubes] if hasattr(joined_tubes, "wrapped") else list(joined_tubes or [])
    for i, t in enumerate(tubes):
        if not solids_of(t) or not hasattr(t, "wrapped"):
            raise InputError(f"{who}: joined_tubes[{i}] = {t!r} is not a build123d Solid")

    d = design
    plate_top = g + d.plate_thickness
    sleeve_top = plate_top + d.sleeve_length
    post_top = zs - d.post_drop
    post_bottom = post_top - d.post_length
    overlap = sleeve_top - post_bottom

    plate = Solid.make_cylinder(d.plate_diameter / 2, d.plate_thickness, Plane(origin=(x, y, g)))
    plate = checked_solid(plate, who, "base plate")
    sleeve = hollow_rod((x, y, plate_top), (x, y, sleeve_top), d.sleeve.radius, d.sleeve.inner_radius)
    sleeve = checked_solid(sleeve, who, "sleeve")
    post = hollow_rod((x, y, post_bottom), (x, y, post_top), d.post.radius, d.post.inner_radius)
    post_mid = (x + d.post.radius - d.post.wall / 2, y, post_bottom + d.post.wall)
    # an inclined edge tube may dip below the post top: the post is then saddle-cut to it
    hits = [t for t in tubes if common_volume(post, t) > ZERO_VOLUME_FRACTION * post.volume]
    if hits:
        post = piece_containing(post.cut(*hits), post_mid, who, "post")
    post = checked_solid(post, who, "post")

    sphere = Solid.make_sphere(d.ring_radius, Plane(origin=(x, y, zs)))
    for i, t in enumerate(tubes):
        if common_volume(sphere, t) <= ZERO_VOLUME_FRACTION * sphere.volume:
            raise InputError(
                f"{who}: joined_tubes[{i}] does not pass through the ring (radius {d.ring_radius:g} mm at "
                f"({x:g}, {y:g}, {zs:g})); the support point must lie on that tube"
            )
    socket = rod((x, y, post_bottom), (x, y, post_top), d.post.radius)
    ring = _ring(sphere, (x, y, zs), d.ring_radius, tubes, socket, who, tube_directions)
    plate_part = Part(
        id=f"{id}-plate",
        family="footing_plate",
        material=MATERIAL_PLATE,
        shape=plate,
        quantities={
            "count": 1,
            "diameter_mm": d.plate_diameter,
            "thickness_mm": d.plate_thickness,
            "mass_kg": round(mass_kg(plate.volume), 3),
        },
        colour=COLOUR,
    )
    sleeve_part = Part(
        id=f"{id}-sleeve",
        family="footing_sleeve",
        material=MATERIAL_TUBE,
        shape=sleeve,
        section=d.sleeve.name,
        centreline=None,
        quantities={"count": 1, "cut_length_mm": d.sleeve_length, "mass_kg": round(mass_kg(sleeve.volume), 3)},
        colour=COLOUR,
        fabrication={"axis": ((x, y, plate_top), (x, y, sleeve_top)), "radius": d.sleeve.radius},
    )
    post_part = Part(
        id=f"{id}-post",
        family="footing_post",
        material=MATERIAL_TUBE,
        shape=post,
        section=d.post.name,
        quantities={
            "count": 1,
            "cut_length_mm": d.post_length,
            "height_mm": round(h, 1),
            "overlap_mm": round(overlap, 1),
            "extension_mm": round(post_top - sleeve_top, 1),
            "mass_kg": round(mass_kg(post.volume), 3),
        },
        colour=COLOUR,
        fabrication={"axis": ((x, y, post_bottom), (x, y, post_top)), "radius": d.post.radius},
    )
    ring_part = Part(
        id=f"{id}-ring",
        family="footing_ring",
        material=MATERIAL_RING,
        shape=ring,
        quantities={"count": 1, "diameter_mm": 2 * d.ring_radius, "mass_kg": round(mass_kg(ring.volume), 3)},
        colour=COLOUR,
        fabrication={"centre": (x, y, zs), "radius": d.ring_radius},
    )
    return [plate_part, sleeve_part, post_part, ring_part]


def footing_joints(id: str, tubes: Sequence[str], support_point) -> list[Joint]:
    """How the parts of footing ``id`` (see :func:`make_footing`) carry the tubes ``tubes`` (part
    ids) to the ground: ring welded to each tube and to the post, post clamped in the sleeve,
    sleeve welded to the plate, plate bearing on the foundation."""
    p = point3(support_point, f"footing {id} support_point")
    return ([Joint(f"{id}-ring", t, "weld", p) for t in tubes]
            + [Joint(f"{id}-post", f"{id}-ring", "weld"), Joint(f"{id}-sleeve", f"{id}-post", "slide"),
               Joint(f"{id}-plate", f"{id}-sleeve", "weld"), Joint(f"{id}-plate", GROUND, "bears")])


__all__ = ["FootingDesign", "footing_joints", "make_footing"]
