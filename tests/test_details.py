"""Details: saddle-cut bars (cut length, no overlap) and drilled holes (volume, count)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from fabkernel import tables
from fabkernel.errors import InputError
from fabkernel.model import Part, shape_is_valid
from fabkernel.parts import common_volume, hollow_rod
from fabkernel.details.holes import drill, drill_part
from fabkernel.details.saddle import bar_between

TUBE = tables.chs("48.3x3.2")
BAR = tables.chs("26.9x2.5")


def precise_volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape.wrapped, props, 1e-9)
    return props.Mass()


def tube_along_x(z=0.0, y=0.0, section=TUBE):
    return hollow_rod((-600.0, y, z), (600.0, y, z), section.radius, section.inner_radius)


@pytest.fixture(scope="module")
def tube():
    return tube_along_x()


# --- saddle ------------------------------------------------------------------------------------
# A bar of outer radius r perpendicular onto a tube of outer radius R, axes crossing, p0 at d
# from the tube axis: the generator at angle t (y = r sin t) ends on the tube at
# z = sqrt(R^2 - r^2 sin^2 t); the longest (sin t = +-1) is d - sqrt(R^2 - r^2).


@pytest.mark.parametrize("p1_z", [0.0, TUBE.radius])  # on the tube axis, or on its surface
def test_perpendicular_bar_cut_length_and_no_overlap(tube, p1_z):
    d = 400.0
    bar, cut = bar_between((0.0, 0.0, d), (0.0, 0.0, p1_z), BAR, ends_on=(None, tube))
    assert cut == pytest.approx(d - math.sqrt(TUBE.radius**2 - BAR.radius**2), abs=1e-3)
    assert shape_is_valid(bar) and len(bar.solids()) == 1
    assert common_volume(bar, tube) <= 1e-6 * bar.volume
    bb = bar.bounding_box()
    assert bb.max.Z == pytest.approx(d, abs=1e-6)
    assert bb.min.Z == pytest.approx(math.sqrt(TUBE.radius**2 - BAR.radius**2), abs=1e-3)


def test_bar_between_two_parallel_tubes(tube):
    D = 500.0
    top = tube_along_x(z=D)
    bar, cut = bar_between((100.0, 0.0, 0.0), (100.0, 0.0, D), BAR, ends_on=(tube, top))
    assert cut == pytest.approx(D - 2 * math.sqrt(TUBE.radius**2 - BAR.radius**2), abs=1e-3)
    for t in (tube, top):
        assert common_volume(bar, t) <= 1e-6 * bar.volume
    assert shape_is_valid(bar)


def test_oblique_bar_onto_an_envelope(tube):
    from fabkernel.parts import rod

    envelope = rod((-600.0, 0.0, 0.0), (600.0, 0.0, 0.0), TUBE.radius)
    p1 = np.array([0.0, -TUBE.radius * math.sin(0.5), TUBE.radius * math.cos(0.5)])
    p0 = p1 + np.array([150.0, -120.0, 300.0])
    bar, cut = bar_between(tuple(p0), tuple(p1), BAR, ends_on=(None, envelope))
    assert shape_is_valid(bar)
    assert common_volume(bar, envelope) <= 1e-6 * bar.volume
    length = np.linalg.norm(p0 - p1)
    assert length - 2 * BAR.od < cut < length + 2 * BAR.od


@pytest.mark.slow
def test_bar_onto_a_swept_bent_tube():
    from build123d import Edge, Vector

    from fabkernel.parts.tube import sweep_tube

    arc = Edge.make_three_point_arc(Vector(-800, 0, 500), Vector(0, 200, 700), Vector(800, 0, 500))
    bent = sweep_tube(arc, TUBE)
    q = arc.position_at(0.3)
    bar, cut = bar_between((q.X, q.Y - 300, 0.0), (q.X, q.Y, q.Z), BAR, ends_on=(None, bent))
    assert shape_is_valid(bar)
    assert common_volume(bar, bent) <= 1e-6 * bar.volume
    assert 0 < cut < math.dist((q.X, q.Y - 300, 0.0), (q.X, q.Y, q.Z))


def test_plain_bar_has_its_length_and_volume():
    bar, cut = bar_between((0, 0, 0), (0, 300, 400), BAR)
    assert cut == pytest.approx(500.0)
    assert precise_volume(bar) == pytest.approx(BAR.area_mm2 * 500.0, rel=1e-7)


@pytest.mark.parametrize(
    "args, kw, word",
    [
        (((0, 0, 0), (0, 0, 0), BAR), {}, "coincide"),
        (((0, 0, float("nan")), (0, 0, 1), BAR), {}, "p0"),
        (((0, 0, 0), (0, 0, 100), "30x2"), {}, "30x2"),
        (((0, 0, 0), (0, 0, 100), BAR), {"ends_on": (None,)}, "pair"),
        (((0, 0, 0), (0, 0, 100), BAR), {"ends_on": (None, "tube")}, r"ends_on\[1\]"),
    ],
)
def test_bar_bad_input(args, kw, word):
    with pytest.raises(InputError, match=word):
        bar_between(*args, **kw)


def test_bar_that_misses_its_tube(tube):
    with pytest.raises(InputError, match=r"p1 does not end on ends_on\[1\]"):
        bar_between((0, 500, 400), (0, 500, 100), BAR, ends_on=(None, tube))


@pytest.mark.slow
def test_bar_that_overhangs_its_tube(tube):
    # tilted 30 degrees across the tube, landing on its top: one side of the bar passes beside it
    a = math.radians(30)
    p1 = (0.0, 0.0, TUBE.radius)
    p0 = (0.0, 400 * math.sin(a), TUBE.radius + 400 * math.cos(a))
    with pytest.raises(InputError, match="beside the tube"):
        bar_between(p0, p1, BAR, ends_on=(None, tube))


# --- holes -------------------------------------------------------------------------------------


def hole_volume_through_chs(section: tables.CHS, a: float) -> float:
    """Volume a drill of radius a removes crossing both walls of a CHS, axes at right angles
    and meeting: V(R) - V(ri) with V(R) = 4 * int_{-a}^{a} sqrt((a^2 - y^2)(R^2 - y^2)) dy, the
    intersection of two perpendicular cylinders."""

    def v(radius):
        return 4 * quad(lambda y: math.sqrt((a * a - y * y) * (radius * radius - y * y)), -a, a, epsabs=1e-12)[0]

    return v(section.radius) - v(section.inner_radius)


@pytest.fixture(scope="module")
def grid_bar():
    return hollow_rod((0.0, 0.0, 0.0), (1200.0, 0.0, 0.0), BAR.radius, BAR.inner_radius)


def test_drilled_volume_and_hole_count(grid_bar):
    from build123d import Vector

    n, dia = 5, 8.0
    xs = [150.0 + 200.0 * i for i in range(n)]
    out = drill(grid_bar, [(x, 0.0, 0.0) for x in xs], (0, 0, 1), dia)
    assert shape_is_valid(out)
    removed = precise_volume(grid_bar) - precise_volume(out)
    assert removed == pytest.approx(n * hole_volume_through_chs(BAR, dia / 2), rel=1e-7)
    mid_wall = (BAR.radius + BAR.inner_radius) / 2
    for sign in (1, -1):  # both walls are drilled at every point, the wall between is intact
        assert not any(out.is_inside(Vector(x, 0.0, sign * mid_wall)) for x in xs)
        assert all(out.is_inside(Vector(x + 100.0, 0.0, sign * mid_wall)) for x in xs)
    cyl = [f for f in out.faces() if f.geom_type.name == "CYLINDER" and abs(f.radius - dia / 2) < 1e-6]
    assert len(cyl) == 2 * n


def test_drill_part_counts_holes(grid_bar):
    part = Part("grid-1", "grid_bar", "steel", shape=grid_bar, section=BAR.name, quantities={"mass_kg": 1.0})
    once = drill_part(part, [(100.0, 0, 0), (300.0, 0, 0)], (0, 0, 1), 8.0)
    twice = drill_part(once, [(500.0, 0, 0)], (0, 0, 1), 8.0)
    assert twice.quantities["hole_count"] == 3
    assert twice.quantities["hole_diameter_mm"] == 8.0
    assert twice.quantities["mass_kg"] == pytest.approx(twice.shape.volume * 7.85e-6, abs=1e-4)
    assert twice.id == "grid-1" and part.shape is grid_bar
    with pytest.raises(InputError, match="one hole size"):
        drill_part(twice, [(700.0, 0, 0)], (0, 0, 1), 10.0)


@pytest.mark.parametrize(
    "points, direction, dia, word",
    [
        ([(100.0, 0, 0), (105.0, 0, 0)], (0, 0, 1), 8.0, "would meet"),
        ([(100.0, 0, 100.0)], (1, 0, 0), 8.0, "misses"),
        ([(100.0, 0, 0)], (0, 0, 0), 8.0, "direction"),
        ([(100.0, 0, 0)], (0, 0, 1), -8.0, "diameter"),
        ([(100.0, float("nan"), 0)], (0, 0, 1), 8.0, "point 0"),
        ([], (0, 0, 1), 8.0, "no hole points"),
    ],
)
def test_drill_bad_input(grid_bar, points, direction, dia, word):
    with pytest.raises(InputError, match=word):
        drill(grid_bar, points, direction, dia)
