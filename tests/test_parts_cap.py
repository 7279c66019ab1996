"""End caps: closed-form volume, validity, fit on the tube, placement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel import tables
from fabkernel.errors import InputError
from fabkernel.model import shape_is_valid
from fabkernel.parts import common_volume, hollow_rod, rod
from fabkernel.parts.cap import (
    EDGE_RADIUS_MM,
    SPIGOT_RADIAL_CLEARANCE_MM,
    cap_size,
    make_cap,
)


def precise_volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape.wrapped, props, 1e-9)
    return props.Mass()


def expected_volume(section: tables.CHS) -> float:
    """Disc - rounded edge (Pappus on the f x f corner minus the quarter disc) + spigot."""
    size = cap_size(section)
    r, t, f = section.radius, size.thickness, EDGE_RADIUS_MM
    corner_area = f * f * (1 - math.pi / 4)
    # centroid of (square - quarter disc), measured from the fillet centre, radially outward
    cx = (f * f * (f / 2) - (math.pi * f * f / 4) * (4 * f / (3 * math.pi))) / corner_area
    removed = corner_area * 2 * math.pi * (r - f + cx)
    spigot_r = section.inner_radius - SPIGOT_RADIAL_CLEARANCE_MM
    return math.pi * r * r * t - removed + math.pi * spigot_r**2 * size.spigot_length


@pytest.mark.parametrize("name", ["21.3x2.0", "48.3x3.2", "114.3x5.0"])
def test_volume_matches_closed_form(name):
    s = tables.chs(name)
    part = make_cap(s, (0, 0, 0), (0, 0, 1), id="cap-1")
    assert shape_is_valid(part.shape)
    assert precise_volume(part.shape) == pytest.approx(expected_volume(s), rel=1e-7)
    assert part.quantities["mass_kg"] == pytest.approx(part.shape.volume * 1e-9 * tables.STEEL_DENSITY_KG_M3, abs=1e-4)
    assert part.quantities["count"] == 1
    assert part.family == "cap" and part.section == name


def test_edge_is_rounded_at_least_1mm():
    part = make_cap("48.3x3.2", (0, 0, 0), (0, 0, 1), id="cap-1")
    tori = [f for f in part.shape.faces() if f.geom_type.name == "TORUS"]
    assert tori, "the outer top edge must be a rounded (toroidal) face"
    assert EDGE_RADIUS_MM >= 1.0


def test_cap_does_not_overlap_tube_only_spigot_enters_envelope():
    s = tables.chs("60.3x4.0")
    size = cap_size(s)
    end = np.array([10.0, -20.0, 30.0])
    u = np.array([1.0, 2.0, -2.0]) / 3.0
    part = make_cap(s, tuple(end), tuple(u), id="cap-2")
    start = end - 500 * u
    tube = hollow_rod(tuple(start), tuple(end), s.radius, s.inner_radius)
    envelope = rod(tuple(start), tuple(end), s.radius)
    assert common_volume(part.shape, tube) <= 1e-6 * part.shape.volume
    spigot = math.pi * size.spigot_radius**2 * size.spigot_length
    assert common_volume(part.shape, envelope) == pytest.approx(spigot, rel=1e-6)


def test_placement_and_orientation():
    s = tables.chs("42.4x3.2")
    size = cap_size(s)
    part = make_cap(s, (100, 200, 300), (0, -1, 0), id="cap-3")
    bb = part.shape.bounding_box()
    assert bb.min.Y == pytest.approx(200 - size.thickness, abs=1e-4)
    assert bb.max.Y == pytest.approx(200 + size.spigot_length, abs=1e-4)
    assert bb.min.X == pytest.approx(100 - s.radius, abs=1e-4)
    assert bb.max.Z == pytest.approx(300 + s.radius, abs=1e-4)


def test_oblique_direction_points_out():
    from build123d import Vector

    s = tables.chs("33.7x3.0")
    size = cap_size(s)
    end = np.array([5.0, 6.0, 7.0])
    u = np.array([2.0, -1.0, 2.0]) / 3.0
    shape = make_cap(s, tuple(end), tuple(2 * u), id="cap-4").shape  # direction need not be unit
    inside = lambda p: shape.is_inside(Vector(*p))  # noqa: E731
    assert inside(end + (size.thickness - 0.01) * u)
    assert not inside(end + (size.thickness + 0.01) * u)
    assert inside(end - (size.spigot_length - 0.01) * u)
    assert not inside(end - (size.spigot_length + 0.01) * u)
    c = shape.center()
    v = np.array([c.X, c.Y, c.Z]) - end
    assert np.linalg.norm(v - (v @ u) * u) < 1e-6  # centroid on the axis


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"end_point": (0, float("nan"), 0)}, "end_point"),
        ({"end_point": (0, 0)}, "end_point"),
        ({"direction": (0, 0, 0)}, "direction"),
        ({"direction": (0, float("inf"), 1)}, "direction"),
        ({"section": "47x3"}, "47x3"),
        ({"section": 42.4}, "section"),
    ],
)
def test_bad_input(kwargs, word):
    args = {"section": "42.4x3.2", "end_point": (0, 0, 0), "direction": (0, 0, 1)}
    args.update(kwargs)
    with pytest.raises(InputError, match=word):
        make_cap(args["section"], args["end_point"], args["direction"], id="cap-9")


def test_bad_id():
    with pytest.raises(InputError, match="id"):
        make_cap("42.4x3.2", (0, 0, 0), (0, 0, 1), id="cap 1")
