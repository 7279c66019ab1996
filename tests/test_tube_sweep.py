"""Sweeping a CHS along centrelines."""

from __future__ import annotations

import math

import numpy as np
import pytest
from build123d import Edge, Wire
from OCP.BRepCheck import BRepCheck_Analyzer

from conftest import load_benchmark, mocap_dir
from fabkernel.curves.bending import centreline_from_ips, line_arc_centreline
from fabkernel.errors import GeometryError, InputError
from fabkernel.parts.tube import sweep_tube

R, r = 21.2, 18.0  # 42.4 x 3.2
AREA = math.pi * (R * R - r * r)
CLR = 127.2


def test_straight_tube_volume():
    solid = sweep_tube(Edge.make_line((0, 0, 0), (1000, 200, -50)), "42.4x3.2")
    L = math.sqrt(1000**2 + 200**2 + 50**2)
    assert BRepCheck_Analyzer(solid.wrapped).IsValid()
    assert solid.volume == pytest.approx(AREA * L, rel=1e-6)


@pytest.mark.parametrize("theta_deg", [30.0, 90.0, 150.0])
def test_torus_section_volume(theta_deg):
    th = math.radians(theta_deg)
    arc = Edge.make_three_point_arc(
        (CLR, 0, 0), (CLR * math.cos(th / 2), CLR * math.sin(th / 2), 0), (CLR * math.cos(th), CLR * math.sin(th), 0)
    )
    solid = sweep_tube(arc, "42.4x3.2")
    assert solid.volume == pytest.approx(AREA * CLR * th, rel=1e-6)
    assert {f.geom_type.name for f in solid.faces()} == {"TORUS", "PLANE"}


def test_line_arc_centreline_sweeps_to_cylinders_and_tori():
    ips = [[0, 0, 0], [600, 0, 0], [900, 500, 0], [900, 900, 400], [1500, 1000, 500]]
    cl = centreline_from_ips(ips, clr=CLR, od=42.4)
    solid = sweep_tube(cl, "42.4x3.2")
    assert BRepCheck_Analyzer(solid.wrapped).IsValid()
    kinds = [f.geom_type.name for f in solid.faces()]
    assert set(kinds) == {"CYLINDER", "TORUS", "PLANE"}
    assert kinds.count("PLANE") == 2
    assert kinds.count("TORUS") == 2 * cl.n_bends  # outside and inside skin per bend
    assert solid.volume == pytest.approx(AREA * cl.length, rel=1e-6)


def test_fitted_centreline_sweeps_valid():
    t = np.linspace(0, 2000, 3000)
    D = np.column_stack([t, 300 * np.sin(t / 300), 150 * np.sin(t / 450)])
    cl = line_arc_centreline(D, section="42.4x3.2", tol_bend=10.0, reduce=False)
    solid = sweep_tube(cl, "42.4x3.2", name="wave")
    assert BRepCheck_Analyzer(solid.wrapped).IsValid()
    assert solid.volume == pytest.approx(AREA * cl.length, rel=1e-6)


def test_od_and_wall_instead_of_a_section():
    solid = sweep_tube(Wire([Edge.make_line((0, 0, 0), (0, 0, 500))]), od=30.0, wall=2.0)
    assert solid.volume == pytest.approx(math.pi * (15**2 - 13**2) * 500, rel=1e-6)


def test_arc_tighter_than_the_tube_is_a_geometry_error_naming_the_tube():
    arc = Edge.make_three_point_arc((15, 0, 0), (0, 15, 0), (-15, 0, 0))
    with pytest.raises(GeometryError) as e:
        sweep_tube(arc, "42.4x3.2", name="T7")
    msg = str(e.value)
    assert "T7" in msg and "42.4x3.2" in msg and ("CLR" in msg or "r_min" in msg)


def test_bad_tube_input():
    line = Edge.make_line((0, 0, 0), (100, 0, 0))
    with pytest.raises(InputError):
        sweep_tube(line, "42.4x9.9")
    with pytest.raises(InputError):
        sweep_tube(line)
    with pytest.raises(InputError):
        sweep_tube(line, od=30.0, wall=16.0)
    with pytest.raises(InputError):
        sweep_tube("not a path", "42.4x3.2")


@pytest.mark.slow
def test_real_mocap_marker_sweeps_valid():
    folder = mocap_dir()
    if not (folder / "85_02.c3d").exists():
        pytest.skip("mocap recordings not present")
    bench = load_benchmark("bench_bending")
    pts = bench._thesis_points(folder / "85_02.c3d")
    D = bench._design_curve(pts["RELB"])
    cl = line_arc_centreline(D, section="42.4x3.2", tol_bend=10.0)
    assert cl.deviation.max <= 10.0 and cl.min_inner_straight >= 2 * 42.4 - 1e-6
    solid = sweep_tube(cl, "42.4x3.2", name="RELB")
    assert BRepCheck_Analyzer(solid.wrapped).IsValid()
    assert {f.geom_type.name for f in solid.faces()} == {"CYLINDER", "TORUS", "PLANE"}


def _design_edge(P, r_min=150.0):
    from fabkernel.curves.fit import fit

    return fit(P, tol=0.5, r_min=r_min, name="free").edge


def test_free_form_design_curve_sweeps_to_the_annulus_volume():
    """Along a B-spline design curve (a helix, radius ~400 mm) the tube is valid and its volume
    is the annulus area times the path length (Pappus; the helix never folds the tube)."""
    from fabkernel.model import precise_volume

    t = np.linspace(0.0, 3 * np.pi, 300)
    edge = _design_edge(np.c_[400 * np.cos(t), 400 * np.sin(t), 60 * t])
    solid = sweep_tube(edge, "42.4x3.2", name="helix")
    assert BRepCheck_Analyzer(solid.wrapped).IsValid()
    area = math.pi * (21.2**2 - 18.0**2)
    assert precise_volume(solid, 1e-7) == pytest.approx(area * edge.length, rel=1e-3)


def test_free_form_path_through_its_own_tube_is_refused_with_the_place():
    # a loop whose second pass runs 20 mm beside the first: a 42.4 tube would cross itself
    t = np.linspace(0.0, 2.2 * np.pi, 300)
    P = np.c_[500 * np.cos(t), 500 * np.sin(t), 20 * t / (2 * np.pi)]
    edge = _design_edge(P)
    with pytest.raises(GeometryError, match=r"comes back through its own tube: s=\d+ and s=\d+ mm"):
        sweep_tube(edge, "42.4x3.2", name="loop")
