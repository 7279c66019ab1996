"""The bowl's formwork ribs (fabkernel.parts.ribs): the bowl's section less the shell down to a
base line, slotted along the shell's back for the battens with dog-bones, cut to fit the sheet
with rounded puzzle joints. Measured with shapely against the closed forms of the profile, not
with the code that drew them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from fabkernel.errors import InputError
from fabkernel.parts.ribs import JOINT_CLEARANCE_MM, TAB_DEPTH_MM, TAB_HEAD_MM, TAB_NECK_MM, RibSpec, arc_point, \
    batten_stations, make_rib

SPEC = RibSpec(radius=1500.0, thickness=200.0, back=200.0, base=120.0, deck_depth=150.0, sheet_thickness=18.0,
               batten_height=70.0, batten_spacing=600.0, bit_radius=3.0, sheet=(2500.0, 1250.0, 10.0))


@pytest.fixture(scope="module")
def rib():
    return make_rib(SPEC, 0, "rib-001")


def _polys(rib):
    return [Polygon(p.outline) for p in rib.pieces]


def test_the_rib_is_the_section_under_the_shell_down_to_its_base_line(rib):
    """Its curved edge is the shell's back, its top the deck's underside, its back edge and its
    base line where the spec puts them; its area is the box less the quarter disc under the
    deck (scipy quad), less the slots and the joints' clearance."""
    R = SPEC.r_in
    centre = Point(SPEC.radius, 0.0)
    pieces = _polys(rib)
    assert all(p.is_valid for p in pieces)
    union = unary_union([p.buffer(JOINT_CLEARANCE_MM) for p in pieces]).buffer(-JOINT_CLEARANCE_MM)
    assert union.geom_type == "Polygon"  # the pieces fit together into one rib
    xs, zs = np.asarray(union.exterior.coords).T
    assert xs.min() == pytest.approx(-(200.0 + 200.0)) and xs.max() == pytest.approx(1500.0)
    assert zs.max() == pytest.approx(-150.0) and zs.min() == pytest.approx(-(R + 120.0))
    d = np.array([centre.distance(Point(q)) for pc in pieces for q in pc.exterior.coords])
    assert d.min() >= R - 0.01  # nothing inside the shell's back (its arc drawn as 10 mm chords)
    box = (1500.0 + 400.0) * (R + 120.0 - 150.0)
    disc = quad(lambda z: math.sqrt(R * R - z * z), -R, -150.0)[0]  # the shell's side of the back, under the deck
    slots = len(rib.slots) * SPEC.slot_width * SPEC.slot_depth
    cuts = sum(_cut_length(rib, j) for j in rib.joints) * JOINT_CLEARANCE_MM
    assert sum(p.area for p in pieces) == pytest.approx(box - disc - slots - cuts, rel=2e-4)


def _cut_length(rib, angle):
    """The length of rib along the joint line from the arc's centre at ``angle`` (the straight cut's
    length, the dovetail's detour left out: its clearance is a few mm2)."""
    from shapely.geometry import LineString

    whole = unary_union([Polygon(p.outline).buffer(1.0) for p in rib.pieces]).buffer(-1.0)
    far = arc_point(SPEC, 10 * SPEC.r_in, [angle])[0]
    return LineString([(SPEC.radius, 0.0), far]).intersection(whole).length


def test_the_slots_take_the_battens_flush_and_clear_their_corners(rib):
    """A batten strip of the plywood's thickness sits in each slot, its face on the shell's back,
    sharing no wood with the rib; the router's dog-bones cut past each inner corner and no farther."""
    union = _polys(rib)
    w, h, rho = SPEC.slot_width, SPEC.slot_depth, SPEC.bit_radius
    assert w == SPEC.sheet_thickness + SPEC.fit_clearance
    for s in rib.slots:
        radial = np.array([-math.cos(s), -math.sin(s)])
        tang = np.array([math.sin(s), -math.cos(s)])
        mouth = arc_point(SPEC, SPEC.r_in, [s])[0]
        t = SPEC.sheet_thickness
        batten = Polygon([mouth - t / 2 * tang, mouth + t / 2 * tang, mouth + h * radial + t / 2 * tang,
                          mouth + h * radial - t / 2 * tang])
        assert sum(batten.intersection(p).area for p in union) < 1e-6
        for sgn in (-1.0, 1.0):
            corner = mouth + h * radial + sgn * w / 2 * tang
            past = corner + sgn * 0.15 * rho * tang - rho / math.sqrt(2) * radial
            assert not any(p.contains(Point(past)) for p in union)
            assert any(p.contains(Point(past + sgn * 0.5 * rho * tang)) for p in union)  # and no farther
    spacing = np.diff(rib.slots) * SPEC.r_in
    assert np.all(spacing <= SPEC.batten_spacing + 1e-6)
    assert rib.slots == batten_stations(SPEC)


def test_pieces_fit_the_sheet_and_lock_in_dovetails_a_router_cuts(rib):
    """Every piece fits the sheet; across each joint the tab's head is wider than its neck, so
    the pieces cannot be pulled apart; the pieces keep the clearance and no more; every inside
    corner takes the router's bit (closing a piece by the bit's radius leaves it as it is)."""
    from fabkernel.drawings.flat import outline_flat

    L, W, m = SPEC.sheet
    assert len(rib.pieces) >= 2  # a rib 1.9 x 1.7 m does not fit 2.5 x 1.25 m in one
    for p in rib.pieces:
        length, width = outline_flat(p.id, "ply", 18.0, p.outline).size()
        assert length <= L - 2 * m + 1e-6 and width <= W - 2 * m + 1e-6
        poly = Polygon(p.outline)
        closed = poly.buffer(0.95 * SPEC.bit_radius, quad_segs=32).buffer(-0.95 * SPEC.bit_radius, quad_segs=32)
        assert closed.symmetric_difference(poly).area < 1.0, p.id  # mm2
    assert len(rib.joints) == len(rib.pieces) - 1
    for j, (a, b) in zip(rib.joints, zip(rib.pieces, rib.pieces[1:])):
        A, B = Polygon(a.outline), Polygon(b.outline)
        assert a.angles[1] == b.angles[0] == j
        assert all(not (abs(s - j) * SPEC.r_in < SPEC.slot_width) for s in rib.slots)  # clear of the slots
        assert A.intersection(B).area == 0.0
        assert A.distance(B) == pytest.approx(JOINT_CLEARANCE_MM, abs=0.02)
        assert 0.1 <= A.distance(B) <= 0.5  # a push fit: apart, with no slack
        radial = np.array([-math.cos(j), -math.sin(j)])
        tang = np.array([math.sin(j), -math.cos(j)])
        hits = [t for t in np.linspace(0.0, 3000.0, 3001)
                if A.contains(Point(arc_point(SPEC, SPEC.r_in + t, [j])[0] + 0.5 * TAB_DEPTH_MM * tang))]
        mid = arc_point(SPEC, SPEC.r_in + 0.5 * (min(hits) + max(hits)), [j])[0]
        head = mid + (TAB_DEPTH_MM - 2 * SPEC.bit_radius) * tang
        neck = mid + 2.0 * tang
        off = 0.5 * (TAB_HEAD_MM + TAB_NECK_MM) / 2.0 * radial
        for sgn in (-1.0, 1.0):
            assert A.contains(Point(head + sgn * off))  # the head reaches out past the neck
            assert B.contains(Point(neck + sgn * off))  # where the socket holds it


def test_refusals_name_what_to_change():
    with pytest.raises(InputError, match="fits the sheet"):
        make_rib(replace(SPEC, sheet=(600.0, 400.0, 10.0)), 3, "rib-004")
    with pytest.raises(InputError, match="leaves less than"):
        make_rib(replace(SPEC, base=60.0), 0, "rib-001")
    with pytest.raises(InputError, match="deck"):
        replace(SPEC, deck_depth=2000.0)
    from fabkernel.designs.bowl_formwork import RibsSpec, validate

    assert validate(RibsSpec(back_mm=1200.0), 1000.0) and not validate(RibsSpec(), 1000.0)
