"""Roll bending: biarc chains."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import load_benchmark, mocap_dir
from fabkernel.curves.biarc import biarc_chain
from fabkernel.errors import GeometryError, InputError

OD = 42.4


def spiral(n=20000):
    u = np.linspace(0, 2 * math.pi, n)
    return np.column_stack([600 * np.cos(u), 400 * np.sin(u), 120 * u + 80 * np.sin(3 * u)])


def dense_chain(chain, step=0.5):
    return chain.sample(step)


def check_g1(arcs, closed):
    for a, b in zip(arcs, arcs[1:] + (arcs[:1] if closed else [])):
        ta = end_tangent(a)
        assert np.linalg.norm(np.asarray(a.end) - np.asarray(b.start)) < 1e-6
        assert np.linalg.norm(ta - np.asarray(b.tangent)) < 1e-6


def end_tangent(a):
    t = np.asarray(a.tangent)
    if a.is_straight:
        return t
    n = np.asarray(a.normal)
    ang = math.radians(a.angle_deg)
    # rotate the start tangent about the plane normal by the arc angle
    return t * math.cos(ang) + np.cross(n, t) * math.sin(ang) + n * (n @ t) * (1 - math.cos(ang))


def test_open_3d_curve_within_tol_and_r_min():
    tol, r_min = 3.0, 150.0
    D = spiral()
    ch = biarc_chain(D, r_min=r_min, tol=tol, od=OD)
    assert not ch.closed
    assert ch.min_radius >= r_min
    assert all(a.radius >= r_min for a in ch.arcs)
    S = dense_chain(ch)
    d1, _ = cKDTree(S).query(D)
    d2, _ = cKDTree(D).query(S)
    assert d1.max() <= tol + 0.01 and d2.max() <= tol + 0.01
    check_g1(list(ch.arcs), closed=False)
    assert np.allclose(ch.arcs[0].start, D[0]) and np.allclose(ch.arcs[-1].end, D[-1])
    w = ch.wire
    assert w.length == pytest.approx(ch.length, rel=1e-9)
    assert {e.geom_type.name for e in w.edges()} <= {"CIRCLE", "LINE"}
    rows = ch.as_rows()
    assert len(rows) == len(ch.arcs) and {"radius_mm", "angle_deg", "arc_length_mm", "centre_x_mm", "normal_z"} <= rows[0].keys()
    for a in ch.arcs:
        if not a.is_straight:
            assert a.length == pytest.approx(a.radius * math.radians(a.angle_deg), rel=1e-9)


def test_closed_circle_is_periodic_and_exact():
    u = np.linspace(0, 2 * math.pi, 4001)
    C = np.column_stack([500 * np.cos(u), 500 * np.sin(u), np.zeros_like(u)])
    ch = biarc_chain(C, r_min=200.0, tol=1.0)
    assert ch.closed
    check_g1(list(ch.arcs), closed=True)
    assert all(abs(a.radius - 500.0) < 0.05 * 500.0 for a in ch.arcs)
    assert max(ch.deviation) <= 1.0
    assert ch.length == pytest.approx(2 * math.pi * 500, rel=1e-3)
    assert ch.wire.is_closed


def test_closed_flag_on_a_closed_spline_edge():
    from build123d import Edge

    u = np.linspace(0, 2 * math.pi, 13)[:-1]
    pts = [(700 * math.cos(a), 450 * math.sin(a), 60 * math.sin(2 * a)) for a in u]
    edge = Edge.make_spline(pts, periodic=True)
    ch = biarc_chain(edge, r_min=150.0, tol=2.0)
    assert ch.closed
    check_g1(list(ch.arcs), closed=True)
    assert ch.min_radius >= 150.0 and max(ch.deviation) <= 2.0


def test_curve_tighter_than_r_min_fails():
    u = np.linspace(0, 2 * math.pi, 3000)
    D = np.column_stack([100 * np.cos(u), 100 * np.sin(u), 30 * u])  # radius ~100 mm
    with pytest.raises(GeometryError) as e:
        biarc_chain(D, r_min=300.0, tol=1.0)
    assert "r_min" in str(e.value)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(r_min=21.0, tol=1.0, od=OD), "r_min 21"),
        (dict(r_min=21.2, tol=1.0, section="42.4x3.2"), "r_min 21.2"),
        (dict(r_min=200.0, tol=0.0), "tol"),
        (dict(r_min=-5.0, tol=1.0), "r_min"),
        (dict(r_min=float("nan"), tol=1.0), "r_min"),
    ],
)
def test_bad_input(kwargs, word):
    with pytest.raises(InputError) as e:
        biarc_chain(spiral(200), **kwargs)
    assert word in str(e.value)


def test_few_points_rejected():
    with pytest.raises(InputError):
        biarc_chain(spiral(3), r_min=200.0, tol=1.0)


@pytest.mark.slow
def test_real_mocap_curve():
    folder = mocap_dir()
    if not (folder / "85_02.c3d").exists():
        pytest.skip("mocap recordings not present")
    bench = load_benchmark("bench_bending")
    pts = bench._thesis_points(folder / "85_02.c3d")
    D = bench._design_curve(pts["LWRA"])
    ch = biarc_chain(D, r_min=3 * OD, tol=5.0, od=OD)
    assert ch.min_radius >= 3 * OD and max(ch.deviation) <= 5.0
    S = ch.sample(0.5)
    d1, _ = cKDTree(S).query(D)
    assert d1.max() <= 5.0 + 0.01
