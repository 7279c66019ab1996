"""Telescopic footings: height range, part volumes, the ring cut by the tubes, range errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel import tables
from fabkernel.errors import InputError
from fabkernel.model import shape_is_valid
from fabkernel.parts import common_volume, hollow_rod
from fabkernel.parts.footing import (
    END_STOP_MM,
    MIN_OVERLAP_OF_OD,
    RING_CLEARANCE_MM,
    SITE_ALLOWANCE_MM,
    FootingDesign,
    make_footing,
)

EDGE = tables.chs("48.3x3.2")


def precise_volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape.wrapped, props, 1e-9)
    return props.Mass()


def edge_tube(centre, direction, half=600.0):
    c, u = np.asarray(centre, float), np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    return hollow_rod(tuple(c - half * u), tuple(c + half * u), EDGE.radius, EDGE.inner_radius)


@pytest.fixture(scope="module")
def design():
    # ring radius 60 mm: the post top (30 mm below the centre) clears horizontal edge tubes
    return FootingDesign.for_edge(EDGE, 400.0, 400.0, ring_radius=60.0, name="test")


@pytest.fixture(scope="module")
def footing(design):
    support = (1000.0, -500.0, 650.0)
    tubes = [edge_tube(support, (1, 0.2, 0)), edge_tube(support, (-0.3, 1, 0))]
    return support, tubes, make_footing(design, support, 20.0, tubes, id="footing-3")


def test_design_sizes_come_from_the_table(design):
    assert design.post.od == EDGE.od
    assert design.post.od < 2 * design.sleeve.inner_radius
    assert design.min_overlap == pytest.approx(MIN_OVERLAP_OF_OD * design.post.od)
    # max overlap: post bottom END_STOP above the plate, ring RING_CLEARANCE above the sleeve
    by_ring = design.post_length - (design.ring_radius - design.post_drop) - RING_CLEARANCE_MM
    assert design.max_overlap == pytest.approx(min(design.sleeve_length - END_STOP_MM, by_ring))
    lo, hi = design.height_range()
    stack = design.plate_thickness + design.sleeve_length + design.post_length + design.post_drop
    assert (lo, hi) == pytest.approx((stack - design.max_overlap, stack - design.min_overlap))


def test_parts_ids_and_heights(footing, design):
    support, _, parts = footing
    assert [p.id for p in parts] == ["footing-3-plate", "footing-3-sleeve", "footing-3-post", "footing-3-ring"]
    post = parts[2]
    h = support[2] - 20.0
    assert post.quantities["height_mm"] == pytest.approx(h)
    assert post.quantities["overlap_mm"] == pytest.approx(design.overlap_at(h), abs=0.05)
    assert post.quantities["extension_mm"] == pytest.approx(
        (support[2] - design.post_drop) - (20.0 + design.plate_thickness + design.sleeve_length), abs=0.05
    )
    for p in parts:
        assert shape_is_valid(p.shape) and p.quantities["count"] == 1
        assert p.quantities["mass_kg"] == pytest.approx(p.shape.volume * 7.85e-6, abs=2e-3)


def test_volumes_and_placement_against_formulas(footing, design):
    support, _, (plate, sleeve, post, _ring) = footing
    x, y, zs = support
    d = design
    assert precise_volume(plate.shape) == pytest.approx(math.pi * (d.plate_diameter / 2) ** 2 * d.plate_thickness, rel=1e-7)
    assert precise_volume(sleeve.shape) == pytest.approx(d.sleeve.area_mm2 * d.sleeve_length, rel=1e-7)
    assert precise_volume(post.shape) == pytest.approx(d.post.area_mm2 * d.post_length, rel=1e-7)
    pb, sb, qb = (p.shape.bounding_box() for p in (plate, sleeve, post))
    assert pb.min.Z == pytest.approx(20.0, abs=1e-6) and pb.max.Z == pytest.approx(20.0 + d.plate_thickness, abs=1e-6)
    assert sb.min.Z == pytest.approx(pb.max.Z, abs=1e-6)
    assert sb.max.Z == pytest.approx(pb.max.Z + d.sleeve_length, abs=1e-6)
    assert qb.max.Z == pytest.approx(zs - d.post_drop, abs=1e-6)
    assert (qb.min.X + qb.max.X) / 2 == pytest.approx(x, abs=1e-6)
    assert (sb.min.Y + sb.max.Y) / 2 == pytest.approx(y, abs=1e-6)


def test_ring_is_valid_and_clear_of_tubes_and_post(footing, design):
    support, tubes, (_plate, sleeve, post, ring) = footing
    shape = ring.shape
    assert shape_is_valid(shape) and len(shape.solids()) == 1
    sphere = 4 / 3 * math.pi * design.ring_radius**3
    assert 0.2 * sphere < shape.volume < sphere
    for other in [*tubes, post.shape, sleeve.shape]:
        assert common_volume(shape, other) <= 1e-6 * shape.volume
    assert common_volume(post.shape, sleeve.shape) <= 1e-6 * post.shape.volume
    c = shape.bounding_box().center()
    assert (c.X, c.Y) == pytest.approx(support[:2], abs=1e-3)
    assert ring.quantities["diameter_mm"] == pytest.approx(2 * design.ring_radius)


def test_the_panels_steer_clear_of_the_footing_as_made_not_as_boxed(footing, design):
    """The obstacles the panels keep off (designs.panels.footing_obstacles) are the ring's sphere
    and the sleeve's and post's cylinders as the footing made them: the ring's centre is the
    support point whatever its sphere's seam, and every vertex of each solid (read from its
    B-rep) lies within the obstacle's radius of its axis."""
    from fabkernel.curves import dist_to_polyline
    from fabkernel.designs.panels import footing_obstacles

    support, _, parts = footing
    obstacles = {name: (np.asarray(axis), r) for name, axis, r in footing_obstacles(parts)}
    assert set(obstacles) == {"footing-3-sleeve", "footing-3-post", "footing-3-ring"}
    centre, r = obstacles["footing-3-ring"]
    assert centre.tolist() == [list(support)] and r == design.ring_radius
    assert obstacles["footing-3-post"][1] == design.post.radius
    assert obstacles["footing-3-sleeve"][1] == design.sleeve.radius
    for p in parts:
        if p.id in obstacles:
            axis, r = obstacles[p.id]
            corners = np.array([(v.X, v.Y, v.Z) for v in p.shape.vertices()])
            near = np.linalg.norm(corners - axis[0], axis=1) if len(axis) == 1 else dist_to_polyline(corners, axis)
            assert near.max() <= r + 1e-6, p.id


@pytest.mark.slow
def test_inclined_tube_saddles_the_post():
    d = FootingDesign.for_edge(EDGE, 400.0, 400.0)  # default ring radius = edge OD
    support = (0.0, 0.0, 600.0)
    tubes = [edge_tube(support, (1, 0, 0.4)), edge_tube(support, (0.2, 1, -0.1))]
    parts = make_footing(d, support, 0.0, tubes, id="footing-7")
    post, ring = parts[2].shape, parts[3].shape
    assert shape_is_valid(post) and shape_is_valid(ring)
    assert post.volume < d.post.area_mm2 * d.post_length  # cut to the tube
    for t in tubes:
        assert common_volume(post, t) <= 1e-6 * post.volume
        assert common_volume(ring, t) <= 1e-6 * ring.volume


def test_covering_design_reaches_every_height():
    heights = [520.0, 560.0, 610.0, 640.0]
    d = FootingDesign.covering(heights, EDGE)
    lo, hi = d.height_range()
    assert lo <= min(heights) - SITE_ALLOWANCE_MM + 1e-9
    assert hi >= max(heights) + SITE_ALLOWANCE_MM - 1e-9
    assert d.sleeve_length == d.post_length and d.sleeve_length % 5 == 0


def test_covering_rejects_too_wide_a_spread():
    with pytest.raises(InputError, match=r"200\.\.900 mm.*split"):
        FootingDesign.covering([200.0, 900.0], EDGE)


@pytest.mark.parametrize("z", [100.0, 5000.0])
def test_height_outside_range_names_footing_height_and_range(design, z):
    lo, hi = design.height_range()
    with pytest.raises(InputError) as e:
        make_footing(design, (0, 0, z), 0.0, [], id="footing-9")
    msg = str(e.value)
    assert "footing-9" in msg and f"{z:.1f}" in msg and f"{lo:.1f}..{hi:.1f}" in msg and "covering" in msg


def test_tube_not_at_support_is_rejected(design):
    lo, hi = design.height_range()
    z = (lo + hi) / 2
    far = edge_tube((0, 500, z), (1, 0, 0))
    with pytest.raises(InputError, match=r"joined_tubes\[0\].*support point"):
        make_footing(design, (0, 0, z), 0.0, [far], id="footing-4")


@pytest.mark.parametrize(
    "change, word",
    [
        ({"sleeve": "48.3x3.2"}, "does not slide"),
        ({"plate_diameter": 50.0}, "plate_diameter"),
        ({"post_length": float("nan")}, "post_length"),
        ({"sleeve_length": -1.0}, "sleeve_length"),
        ({"min_overlap": 300.0, "max_overlap": 200.0}, "min_overlap"),
        ({"max_overlap": 5000.0}, "max_overlap"),
    ],
)
def test_design_validation(change, word):
    args = dict(
        plate_diameter=240.0,
        plate_thickness=10.0,
        sleeve="60.3x5.0",
        sleeve_length=400.0,
        post="48.3x3.2",
        post_length=400.0,
        ring_radius=48.3,
    )
    args.update(change)
    with pytest.raises(InputError, match=word):
        FootingDesign(**args)


def test_edge_size_without_a_table_row():
    with pytest.raises(InputError, match="no row for edge tube od 139.7"):
        FootingDesign.for_edge("139.7x5.0", 400.0, 400.0)


def test_every_edge_size_the_climber_can_choose_has_a_footing():
    """Each edge section the ratio table can snap to, over the whole allowed edge radius,
    gets a footing design whose post slides in its sleeve."""
    from fabkernel.parts.sizing import sizes_for
    from fabkernel.project import parameter_ranges

    rng = parameter_ranges()["structure.edge_radius_mm"]
    lo, hi = rng.min, rng.max
    edges = {sizes_for(float(r), 30.0).edge_lower.name for r in np.linspace(lo, hi, 101)}
    edges |= {sizes_for(float(r), 30.0).edge_upper.name for r in np.linspace(lo, hi, 101)}
    assert len(edges) >= 6
    for name in sorted(edges):
        d = FootingDesign.for_edge(name, 400.0, 400.0)
        assert d.post.od < 2 * d.sleeve.inner_radius, name
        assert 0.9 - 1e-9 <= 2 * d.sleeve.inner_radius - d.post.od <= 6.0 + 1e-9, name


def test_bad_support_point(design):
    with pytest.raises(InputError, match="support_point"):
        make_footing(design, (0, float("nan"), 500), 0.0, [], id="footing-5")
    with pytest.raises(InputError, match="joined_tubes"):
        make_footing(design, (0, 0, sum(design.height_range()) / 2), 0.0, ["tube"], id="footing-5")


@pytest.mark.slow
def test_ring_on_a_swept_bent_tube():
    from build123d import Edge, Vector

    from fabkernel.parts.tube import sweep_tube

    arc = Edge.make_three_point_arc(Vector(-800, 0, 500), Vector(0, 200, 700), Vector(800, 0, 500))
    tube = sweep_tube(arc, EDGE)
    p = arc.position_at(0.5)
    support = (p.X, p.Y, p.Z)
    d = FootingDesign.covering([p.Z], EDGE)
    parts = make_footing(d, support, 0.0, [tube], id="footing-11")
    for part in parts:
        assert shape_is_valid(part.shape)
    for part in parts[2:]:
        assert common_volume(part.shape, tube) <= 1e-6 * part.shape.volume
