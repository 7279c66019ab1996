"""The bowl's concrete (thesis 4.3.3): the transition and flat bottom as one shell, and the deck.

Round a circular lip everything has a closed form (Pappus): the shell's volume, the riding
areas, the torus the riding face must follow. The solids are read back from a STEP file and
measured there, by OCC's integration and distances, not by the code that lofted them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.errors import GeometryError, InputError
from fabkernel.forms.transition import transition_frames
from fabkernel.parts.shell import concrete_shell, deck_slab

pytestmark = pytest.mark.slow

R, Z0, RADIUS, T = 4000.0, 0.0, 1500.0, 200.0  # lip radius, lip height, transition radius, thickness
LOFT_TOL = 2.0


def _circle(radius=R, z=Z0):
    from build123d import Axis, Edge, Plane

    return Edge.make_circle(radius, Plane.XY.offset(z))


@pytest.fixture(scope="module")
def bowl(tmp_path_factory):
    """The shell and the deck round a circular lip, written to STEP and read back."""
    from build123d import Compound, Solid

    from fabkernel.export import read_step
    from fabkernel.model import Model, Part, write_step_document  # noqa: F401 (the writer the export uses)
    from fabkernel.export.step import write_step

    shell = concrete_shell(_circle(), radius=RADIUS, thickness=T, spacing=800.0, loft_tol=LOFT_TOL)
    deck = deck_slab(shell, width=1000.0, depth=150.0, edge_round=10.0)
    model = Model("bowl", (Part("shell", "concrete_shell", "concrete", shell.solid),
                           Part("deck", "concrete_deck", "concrete", deck)))
    path = tmp_path_factory.mktemp("bowl") / "bowl.step"
    write_step(model, path, check=False)
    back = {name: Solid(s.wrapped) for name, s in read_step(path)}
    return shell, deck, back


def _volume(s) -> float:
    from fabkernel.model import precise_volume

    return precise_volume(s, 1e-7)


def test_the_shell_is_one_valid_solid_of_the_volume_pappus_gives(bowl):
    shell, _, back = bowl
    s = back["shell"]
    assert s.is_valid and len(s.solids()) == 1
    a, b = RADIUS, RADIUS + T
    area = math.pi / 4.0 * (b * b - a * a)  # the wall's profile: a quarter annulus
    centroid = (R - RADIUS) + 4.0 * (b**3 - a**3) / (3.0 * math.pi * (b * b - a * a))
    expected = 2.0 * math.pi * centroid * area + math.pi * (R - RADIUS) ** 2 * T
    assert _volume(s) == pytest.approx(expected, rel=1e-3)


def test_the_riding_surface_is_the_torus_and_the_flat_within_the_loft_tolerance(bowl):
    """Points of the exact quarter torus (between the frames too) and of the flat bottom lie on
    the read-back shell within the loft's tolerance; the riding areas are Pappus's to 0.1 %."""
    from build123d import Vector

    shell, _, back = bowl
    s = back["shell"]
    assert shell.loft_deviation_mm <= LOFT_TOL
    rng = np.random.default_rng(5)
    for phi, th in zip(rng.uniform(0, 2 * math.pi, 40), rng.uniform(0.02, math.pi / 2 - 0.02, 40)):
        rho = (R - RADIUS) + RADIUS * math.cos(th)
        p = Vector(rho * math.cos(phi), rho * math.sin(phi), Z0 - RADIUS * math.sin(th))
        assert s.distance_to(p) <= LOFT_TOL + 1e-6
    for rho, phi in zip(rng.uniform(0, R - RADIUS - 1.0, 10), rng.uniform(0, 2 * math.pi, 10)):
        assert s.distance_to(Vector(rho * math.cos(phi), rho * math.sin(phi), Z0 - RADIUS)) < 1e-6
    riding = [f for f in s.faces() if f.distance_to(Vector(R, 0, Z0 - 1e-3)) < 1e-3 and f.geom_type.name != "PLANE"]
    assert len(riding) == 1
    torus = 2.0 * math.pi * ((R - RADIUS) + 2.0 * RADIUS / math.pi) * (math.pi * RADIUS / 2.0)
    assert riding[0].area == pytest.approx(torus, rel=1e-3)
    flat = [f for f in s.faces() if f.geom_type.name == "PLANE" and abs(f.center().Z - (Z0 - RADIUS)) < 1e-6]
    assert len(flat) == 1 and flat[0].area == pytest.approx(math.pi * (R - RADIUS) ** 2, rel=1e-3)


def test_the_deck_stands_round_the_wall_sharing_no_concrete(bowl):
    from build123d import Vector

    _, _, back = bowl
    shell, deck = back["shell"], back["deck"]
    assert deck.is_valid and len(deck.solids()) == 1
    assert deck.bounding_box().max.Z == pytest.approx(Z0, abs=1e-6)
    assert deck.bounding_box().min.Z == pytest.approx(Z0 - 150.0, abs=1e-6)
    common = shell.intersect(deck)
    assert common is None or _volume(common) < 1.0  # mm^3
    assert shell.distance_to(deck) < 1e-3  # it starts at the wall's back
    # its plan area: the ring from the wall's back (R + T) to 1000 mm beyond, less the round
    outer = R + T + 1000.0
    full = math.pi * (outer**2 - (R + T) ** 2) * 150.0
    assert _volume(deck) == pytest.approx(full, rel=2e-3)
    assert _volume(deck) < full  # the round takes a little off the outer top edge
    # the outer top edge is rounded: nothing of the deck at its outer top corner
    assert deck.distance_to(Vector(outer, 0.0, Z0)) > 10.0 * (math.sqrt(2) - 1) - 0.05


def test_a_lip_tighter_than_the_transition_is_refused_with_its_place():
    from build123d import Edge, Plane

    lip = Edge.make_ellipse(3000.0, 1200.0, Plane.XY)  # radius 480 mm at the ends of its long axis
    with pytest.raises(GeometryError, match=r"turns towards the bowl on a radius of 48\d mm at \((-?)3000, -?0\) mm"):
        transition_frames(lip, 1000.0, 400.0)


def test_a_neck_narrower_than_two_radii_is_refused_with_its_place():
    """Two round ends joined by a waist 1.5 m across: arcs of 1 m from both sides would meet."""
    from build123d import Edge
    from fabkernel.curves.fit import fit

    t = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    x = 6000.0 * np.cos(t)
    y = 3000.0 * np.sin(t) * (0.25 + 0.75 * np.cos(t) ** 2)
    lip = fit(np.column_stack([x, y, np.zeros_like(x)]), tol=1.0, periodic=True, name="neck").edge
    assert isinstance(lip, Edge)
    with pytest.raises(GeometryError, match=r"comes within 2000 mm of itself across the bowl near \(-?\d+, -?\d+\) mm"):
        transition_frames(lip, 1000.0, 300.0)


@pytest.mark.parametrize("kwargs,match", [
    ({"edge_round": 2.0}, r"edge round 2.0 mm: EN 14974 asks at least 3 mm"),
    ({"width": 0.0}, "width 0.0"),
    ({"edge_round": 200.0}, "less than the deck's depth 150 mm"),
])
def test_bad_deck_parameters_are_refused(bowl, kwargs, match):
    shell, _, _ = bowl
    args = {"width": 1000.0, "depth": 150.0, "edge_round": 10.0} | kwargs
    with pytest.raises(InputError, match=match):
        deck_slab(shell, **args)


def test_bad_shell_parameters_are_refused():
    with pytest.raises(InputError, match="thickness -5"):
        concrete_shell(_circle(), radius=RADIUS, thickness=-5.0, spacing=800.0, loft_tol=LOFT_TOL)
    with pytest.raises(InputError, match="rises and falls"):
        from build123d import Edge, Plane

        concrete_shell(Edge.make_circle(R, Plane.XZ), radius=RADIUS, thickness=T, spacing=800.0, loft_tol=LOFT_TOL)


def test_the_bundled_recordings_lip_makes_a_shell_and_a_deck():
    """The lip of the bundled recording's dent (its design markers cleaned and decimated as
    the thesis does, enlarged three times), rebuilt keeping 1.1 x the transition radius: the
    shell and the deck are valid single solids, the loft within its tolerance, and they share
    no concrete."""
    from fabkernel.forms.repulsion import Repulsion, lip_curve, lip_loops, repulsion_grid
    from fabkernel.model import round_trips
    from fabkernel.motion import thesis_points
    from fabkernel.samples import sample_path

    pts = thesis_points(sample_path())
    curves = [3.0 * pts[m] for m in ("LHEE", "RHEE", "LWRA", "RWRA", "LKNE", "RKNE") if m in pts]
    lip, _ = lip_loops(repulsion_grid(curves, Repulsion(width=1200.0, depth=1500.0, spacing=100.0, law="cosine")),
                       300.0)
    curve = lip_curve(lip, tol=50.0, r_min=1.1 * RADIUS)
    shell = concrete_shell(curve, radius=RADIUS, thickness=T, spacing=600.0, loft_tol=LOFT_TOL)
    deck = deck_slab(shell, width=1000.0, depth=150.0, edge_round=10.0)
    assert shell.loft_deviation_mm <= LOFT_TOL
    for s in (shell.solid, deck):
        assert s.is_valid and len(s.solids()) == 1 and round_trips(s, rel=1e-4, eps=None)
    common = shell.solid.intersect(deck)
    assert common is None or _volume(common) < 1.0
    # and the coping along it: roll-bent pieces within the stock length, each a valid tube
    from fabkernel.parts.coping import make_coping

    coping = make_coping(curve, section="60.3x4.0", forward=7.0, upward=15.0, roll_r_min=RADIUS, tol=1.0)
    assert coping.chain.min_radius >= RADIUS and max(p.length for p in coping.pieces) <= 12000.0
    assert all(s.is_valid for s in coping.solids)


def test_mesh_measures_are_the_closed_forms_of_a_cylinder():
    """mesh_volume and mesh_area (what the bowl's BOM counts concrete by) against pi r^2 h and
    pi r^2, and OCC's own integration of a shape it handles well."""
    from build123d import Solid

    from fabkernel.model import mesh_area, mesh_volume, precise_volume

    cyl = Solid.make_cylinder(2000.0, 300.0)
    assert mesh_volume(cyl) == pytest.approx(math.pi * 2000.0**2 * 300.0, rel=1e-3)
    assert mesh_volume(cyl) == pytest.approx(precise_volume(cyl), rel=1e-3)
    top = [f for f in cyl.faces() if abs(f.center().Z - 300.0) < 1e-6]
    assert mesh_area(cyl, top) == pytest.approx(math.pi * 2000.0**2, rel=1e-3)
    assert mesh_area(cyl, []) == 0.0
