"""The bowl's formwork ribs (fabkernel.parts.ribs): bands on the shell's back, slotted for the
battens with dog-bones, cut to fit the sheet with fish plates over the joints. Measured with
shapely against the closed forms of the band, not with the code that drew them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from fabkernel.errors import InputError
from fabkernel.parts.ribs import RibSpec, arc_point, batten_stations, make_rib

SPEC = RibSpec(radius=1500.0, thickness=200.0, depth=200.0, deck_depth=150.0, batten_width=45.0, batten_height=70.0,
               batten_spacing=600.0, bit_radius=3.0, plate_length=400.0, sheet=(2500.0, 1250.0, 10.0))


@pytest.fixture(scope="module")
def rib():
    return make_rib(SPEC, 0, "rib-001")


def _polys(rib, plates=False):
    return [Polygon(p.outline) for p in rib.pieces if p.plate == plates]


def test_the_band_lies_on_the_shells_back_and_its_area_is_the_sector_less_the_slots(rib):
    centre = Point(SPEC.radius, 0.0)
    a, b = SPEC.angles()
    assert a == pytest.approx(math.asin(150.0 / 1900.0)) and b == pytest.approx(math.pi / 2)
    pieces = _polys(rib)
    for poly in pieces:
        assert poly.is_valid
        d = np.array([centre.distance(Point(q)) for q in poly.exterior.coords])
        # inside the band (the arcs drawn as 10 mm chords: 7 micrometres inside the circle)
        assert d.min() >= SPEC.r_in - 0.01 and d.max() <= SPEC.r_out + 1e-6
        assert np.mean(np.abs(d - SPEC.r_in) < 1e-6) > 0.3  # its inner edge on the shell's back
    # the top end sits under the deck: nothing above z = -deck_depth
    assert max(max(q[1] for q in p.exterior.coords) for p in pieces) <= -SPEC.deck_depth + 1e-6
    sector = 0.5 * (SPEC.r_out**2 - SPEC.r_in**2) * (b - a)
    slots = len(rib.slots) * (SPEC.batten_width + 2.0) * SPEC.batten_height
    # less the band's sliver above the deck's underside (z > -deck_depth: r sin(theta) < deck_depth)
    from scipy.integrate import quad

    sliver = quad(lambda r: r * (math.asin(SPEC.deck_depth / r) - a), SPEC.r_in, SPEC.r_out)[0]
    assert sum(p.area for p in pieces) == pytest.approx(sector - slots - sliver, rel=5e-4)


def test_the_slots_take_the_battens_flush_and_clear_their_corners(rib):
    union = _polys(rib)
    for s in rib.slots:
        radial = np.array([-math.cos(s), -math.sin(s)])
        tang = np.array([math.sin(s), -math.cos(s)])
        mouth = arc_point(SPEC, SPEC.r_out, [s])[0]
        w, h = SPEC.batten_width, SPEC.batten_height
        corners = [mouth - h * radial - w / 2 * tang, mouth - h * radial + w / 2 * tang,
                   mouth + w / 2 * tang, mouth - w / 2 * tang]
        batten = Polygon(corners)
        assert sum(batten.intersection(p).area for p in union) < 1.0  # mm2: only the slot's arc sliver
        # the dog-bones: a router leaves its bit's radius in a slot's inner corners, where a
        # square batten's corners go, unless driven into each corner until its circle meets it,
        # which cuts past the slot's side a little above its bottom
        rho = SPEC.bit_radius
        for sgn in (-1.0, 1.0):
            corner = mouth - h * radial + sgn * (w + 2.0) / 2 * tang
            past = corner + sgn * 0.15 * rho * tang + rho / math.sqrt(2) * radial
            assert not any(p.contains(Point(past)) for p in union)
            assert any(p.contains(Point(past + sgn * 0.5 * rho * tang)) for p in union)  # and no farther
    spacing = np.diff(rib.slots) * SPEC.r_out
    assert np.all(spacing <= SPEC.batten_spacing + 1e-6)
    assert rib.slots == batten_stations(SPEC)


def test_pieces_fit_the_sheet_and_plates_cover_the_joints_clear_of_the_slots(rib):
    from fabkernel.drawings.flat import outline_flat

    L, W, m = SPEC.sheet
    pieces = [p for p in rib.pieces if not p.plate]
    assert len(pieces) >= 2  # a 90 degree band of 1.9 m does not fit 2.5 x 1.25 m in one
    for p in rib.pieces:
        length, width = outline_flat(p.id, "ply", 18.0, p.outline).size()
        assert length <= L - 2 * m + 1e-6 and width <= W - 2 * m + 1e-6
    joints = [p.angles[1] for p in pieces[:-1]]
    plates = [p for p in rib.pieces if p.plate]
    assert len(plates) == len(joints)
    for j, plate in zip(joints, plates):
        a0, a1 = plate.angles
        assert a0 < j < a1 and min(j - a0, a1 - j) * SPEC.r_out >= SPEC.depth - 1e-6
        assert all(not (a0 <= s <= a1) for s in rib.slots)
    # the pieces meet end to end: their union is one band
    from shapely.ops import unary_union

    assert unary_union([Polygon(p.outline).buffer(0.01) for p in pieces]).geom_type == "Polygon"


def test_a_rib_that_fits_no_sheet_and_a_batten_deeper_than_the_rib_are_refused():
    from dataclasses import replace

    with pytest.raises(InputError, match="fits the sheet"):
        make_rib(replace(SPEC, sheet=(400.0, 200.0, 10.0)), 3, "rib-004")
    with pytest.raises(InputError, match="takes the whole rib depth"):
        replace(SPEC, batten_height=250.0)
