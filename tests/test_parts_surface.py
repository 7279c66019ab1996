"""Protective surface: area against closed forms, planarity, 1.83 m clearance, layers, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.errors import InputError
from fabkernel.model import shape_is_valid
from fabkernel.parts.surface import (
    MARGIN_MM,
    SurfaceLayer,
    default_layers,
    distance_to_polyline,
    protective_surface,
    simplify,
)


def polyline_band_area(path: np.ndarray, w: float) -> float:
    """Area of all points within w of an open polyline whose inner corners do not interact:
    rectangles + end semicircles + at each vertex of turn a the outer sector w^2 a/2 less the
    inner overlap of the two rectangles w^2 tan(a/2)."""
    seg = np.diff(path, axis=0)
    length = np.linalg.norm(seg, axis=1).sum()
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    turns = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)
    return 2 * w * length + math.pi * w * w + (w * w * (turns / 2 - np.tan(turns / 2))).sum()


def clearance_ok(face, points_xy, z, margin):
    from build123d import Vector

    boundary = face.outer_wire()
    for x, y in points_xy:
        p = Vector(x, y, z)
        assert face.is_inside(p)
        assert boundary.distance_to(p) >= margin - 1e-6


@pytest.mark.parametrize("d", [0.0, 350.0, 1200.0])
def test_straight_path_area_and_perimeter(d):
    L = 7000.0
    path = [(0.0, 0.0), (2500.0, 0.0), (L, 0.0)]
    moves = np.array([[1000.0, d, 900.0], [4000.0, -0.5 * d, 100.0], [L, 0.0, 0.0]])
    part = protective_surface(path, moves)
    w = d + MARGIN_MM
    assert part.shape.area == pytest.approx(2 * w * L + math.pi * w * w, rel=1e-9)
    assert part.quantities["area_m2"] == pytest.approx((2 * w * L + math.pi * w * w) * 1e-6, rel=1e-6)
    assert part.quantities["perimeter_m"] == pytest.approx((2 * L + 2 * math.pi * w) * 1e-3, rel=1e-6)
    assert part.quantities["max_distance_mm"] == pytest.approx(d)
    assert part.quantities["offset_mm"] == pytest.approx(w)
    clearance_ok(part.shape, moves[:, :2], 0.0, MARGIN_MM)
    from build123d import Vector

    # the farthest movement point is exactly the margin from the edge: the offset is tight
    assert part.shape.outer_wire().distance_to(Vector(1000.0, d, 0.0)) == pytest.approx(MARGIN_MM, abs=1e-6)


def test_oblique_straight_path_with_3d_points():
    u = np.array([3.0, 4.0]) / 5.0
    path = np.array([[10.0, 20.0, 5.0], [10 + 3000 * u[0], 20 + 3000 * u[1], 0.0]])
    moves = np.array([[10 + 1000 * u[0] - 400 * u[1], 20 + 1000 * u[1] + 400 * u[0], 1500.0]])
    part = protective_surface(path, moves, ground_z=-12.5)
    w = 400.0 + MARGIN_MM
    assert part.shape.area == pytest.approx(2 * w * 3000 + math.pi * w * w, rel=1e-6)
    clearance_ok(part.shape, moves[:, :2], -12.5, MARGIN_MM)


def test_curved_path_area_matches_polyline_band():
    R, n = 6000.0, 48
    th = np.linspace(0.0, 0.6 * math.pi, n + 1)
    path = np.c_[R * np.cos(th), R * np.sin(th)]
    k = np.linspace(0.0, 0.6 * math.pi, 97)
    off = 300.0 * np.sin(5 * k)
    moves = np.c_[(R + off) * np.cos(k), (R + off) * np.sin(k), 1000 + 0 * k]
    part = protective_surface(path, moves, simplify_tol=0.0)
    d = distance_to_polyline(moves[:, :2], path).max()
    assert part.quantities["max_distance_mm"] == pytest.approx(d, abs=1e-3)
    assert part.shape.area == pytest.approx(polyline_band_area(path, d + MARGIN_MM), rel=1e-6)


def test_face_is_planar_valid_at_ground_and_clear_of_movement():
    rng = np.random.default_rng(7)
    t = np.linspace(0, 1, 40)
    path = np.c_[8000 * t, 1500 * np.sin(2 * math.pi * t)]
    moves = np.c_[rng.uniform(-300, 8300, 60), rng.uniform(-2500, 2500, 60), rng.uniform(0, 2000, 60)]
    z = 123.0
    part = protective_surface(path, moves, ground_z=z)
    face = part.shape
    assert type(face).__name__ == "Face" and shape_is_valid(face)
    assert face.geom_type.name == "PLANE"
    assert abs(abs(face.normal_at().Z) - 1.0) < 1e-12
    bb = face.bounding_box()
    assert bb.min.Z == pytest.approx(z, abs=1e-6) and bb.max.Z == pytest.approx(z, abs=1e-6)
    clearance_ok(face, moves[:, :2], z, MARGIN_MM)


def test_dense_spline_samples_are_thinned_and_still_clear():
    t = np.linspace(0.0, 1.0, 3000)
    path = np.c_[20000 * t, 3000 * np.sin(3 * t)]
    rng = np.random.default_rng(3)
    moves = np.c_[path[::25] + rng.uniform(-400, 400, (120, 2)), np.zeros(120)]
    part = protective_surface(path, moves)
    assert shape_is_valid(part.shape)
    clearance_ok(part.shape, moves[:, :2], 0.0, MARGIN_MM)
    thin = simplify(path, 1.0)
    assert len(thin) < 300
    assert distance_to_polyline(path, thin).max() <= 1.0 + 1e-9


def test_nearly_straight_path_is_a_stadium():
    part = protective_surface([(0, 0), (3000, 1e-5), (6000, 0)], [(100, 100, 0)])
    w = 100 + MARGIN_MM
    assert part.shape.area == pytest.approx(2 * w * 6000 + math.pi * w * w, rel=1e-9)


def test_tight_curve_still_gives_one_valid_face():
    th = np.linspace(0, 1.5 * math.pi, 80)
    path = np.c_[900 * np.cos(th), 900 * np.sin(th)]
    moves = np.c_[path, np.zeros(len(path))]
    part = protective_surface(path, moves)
    assert shape_is_valid(part.shape)
    clearance_ok(part.shape, path[::7], 0.0, MARGIN_MM)


def test_layers_default_from_csv_and_volumes():
    layers = default_layers()
    assert [layer.key for layer in layers] == ["ewf", "geotextile", "gravel"]
    thick = {layer.key: layer.thickness_mm for layer in layers}
    assert thick["ewf"] == 300.0 and 80.0 <= thick["gravel"] <= 150.0  # thesis Fig. 122: 8-15 cm
    part = protective_surface([(0, 0), (4000, 0)], [(2000, 100, 0)])
    q = part.quantities
    for key, t in thick.items():
        assert q[f"{key}_thickness_mm"] == t
        assert q[f"{key}_area_m2"] == pytest.approx(q["area_m2"])
        assert q[f"{key}_volume_m3"] == pytest.approx(q["area_m2"] * t * 1e-3, rel=1e-6)
    assert part.family == "protective_surface" and "wood fibre" in part.material


def test_custom_margin_and_layers():
    layers = [SurfaceLayer("sand", "washed sand", 400.0)]
    part = protective_surface([(0, 0), (1000, 0)], [(0, 0, 0)], margin=2500.0, layers=layers)
    assert part.quantities["sand_volume_m3"] == pytest.approx(part.quantities["area_m2"] * 0.4, rel=1e-6)
    assert part.shape.area == pytest.approx(2 * 2500 * 1000 + math.pi * 2500**2, rel=1e-9)


@pytest.mark.parametrize(
    "path, moves, kw, word",
    [
        ([(0, 0), (1000, 0)], [(0, float("nan"), 0)], {}, r"movement_points\[0\]"),
        ([(0, 0)], [(0, 0, 0)], {}, "coincide"),
        ([(5, 5), (5, 5 + 1e-9)], [(0, 0, 0)], {}, "coincide"),
        ([(0, 0), (float("inf"), 0)], [(0, 0, 0)], {}, r"path_points_xy\[1\]"),
        ([(0, 0), (1000, 0)], [(0, 0, 0)], {"margin": -1.0}, "margin"),
        ([(0, 0), (1000, 0)], [(0, 0, 0)], {"margin": float("nan")}, "margin"),
        ([(0, 0), (1000, 0)], [(0, 0, 0)], {"simplify_tol": -1.0}, "simplify_tol"),
        ([(0, 0), (1000, 0)], [], {}, "shape"),
        ([(0, 0), (1000, 0), (500, 800), (0, 0)], [(0, 0, 0)], {}, "closed"),
        ([0, 1, 2], [(0, 0, 0)], {}, "shape"),
        ([(0, 0), (1000, 0)], [(0, 0, 0)], {"layers": [SurfaceLayer("a", "x", 1), SurfaceLayer("a", "y", 2)]}, "repeat"),
    ],
)
def test_bad_input(path, moves, kw, word):
    with pytest.raises(InputError, match=word):
        protective_surface(path, moves, **kw)


def test_layer_validation():
    with pytest.raises(InputError, match="thickness"):
        SurfaceLayer("ewf", "EWF", 0.0)
    with pytest.raises(InputError, match="key"):
        SurfaceLayer("e w f", "EWF", 300.0)
