"""The surface by repulsion (thesis 3.1.3) and its lip (4.3.2), measured by other routes than
the ones that made them: the moved grid against a plain double loop over grid points and
segments, the surface against its grid by OCC's projection, the lip against the level it is
cut at and against the circle a cosine dent around a ring must give."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.errors import InputError
from fabkernel.forms.repulsion import (DEPTH_LAWS, Repulsion, depth_law, lip_curve, lip_loops, repulsion_grid,
                                       surface_face)


def _ring(radius=2000.0, z=700.0, n=720, wobble=0.0):
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.column_stack([radius * np.cos(t), radius * np.sin(t), z + wobble * np.sin(3.0 * t)])


def _brute(curves, p: Repulsion, x, y):
    """The moved grid by a double loop: every grid point against every segment."""
    segs = [(c[i], c[i + 1]) for c in curves for i in range(len(c) - 1)]
    zs = [q[2] for c in curves for q in c]
    zlo, zhi = min(zs), max(zs)
    out = np.empty((len(x), len(y)))
    for i, px in enumerate(x):
        for j, py in enumerate(y):
            move = 0.0
            for a, b in segs:
                dx, dy = b[0] - a[0], b[1] - a[1]
                L2 = dx * dx + dy * dy
                w = 0.0 if L2 == 0 else min(max(((px - a[0]) * dx + (py - a[1]) * dy) / L2, 0.0), 1.0)
                fx, fy, fz = a[0] + w * dx, a[1] + w * dy, a[2] + w * (b[2] - a[2])
                d = math.hypot(px - fx, py - fy)
                if d > p.width:
                    continue
                t = d / p.width
                if p.law == "step":
                    share = 1.0
                elif p.law == "cosine":
                    share = 0.5 * (1.0 + math.cos(math.pi * t))
                else:
                    s = 1.0 / 3.0
                    e = math.exp(-0.5 / s**2)
                    share = (math.exp(-0.5 * (t / s) ** 2) - e) / (1.0 - e)
                gain = 1.0 - p.follow_height * (fz - zlo) / (zhi - zlo) if zhi > zlo else 1.0
                move = max(move, p.depth * share * gain)
            out[i, j] = p.level - move
    return out


@pytest.mark.parametrize("law,follow", [("step", 0.0), ("cosine", 0.0), ("gaussian", 0.6), ("cosine", 1.0)])
def test_the_moved_grid_is_the_double_loop(law, follow):
    curves = [_ring(900.0, n=40, wobble=150.0), np.array([[-1200.0, -300.0, 400.0], [1300.0, 250.0, 900.0]])]
    p = Repulsion(width=500.0, depth=1200.0, spacing=100.0, level=50.0, law=law, follow_height=follow)
    g = repulsion_grid(curves, p)
    assert g.z.shape == (len(g.x), len(g.y))
    assert np.allclose(g.z, _brute(curves, p, g.x, g.y), rtol=0, atol=1e-9)
    # the grid reaches beyond the deformation: its border stays at the level
    assert np.all(g.z[[0, -1], :] == p.level) and np.all(g.z[:, [0, -1]] == p.level)
    assert g.z.min() >= p.level - p.depth - 1e-9


def test_the_step_law_moves_every_point_within_the_width_by_the_whole_depth():
    p = Repulsion(width=400.0, depth=1000.0, spacing=50.0)
    g = repulsion_grid([_ring(1500.0)], p)
    inside = g.distance <= p.width
    assert inside.any() and (~inside).any()
    assert np.all(g.z[inside] == -1000.0) and np.all(g.z[~inside] == 0.0)


@pytest.mark.parametrize("law", DEPTH_LAWS)
def test_the_laws_fall_from_the_whole_depth_to_nothing(law):
    t = np.linspace(0.0, 1.5, 301)
    v = depth_law(t, law)
    assert v[0] == pytest.approx(1.0) and np.all(v[t > 1.0] == 0.0)
    assert np.all(np.diff(v) <= 1e-15)  # never deeper farther out
    if law != "step":
        assert depth_law(np.array([1.0]), law)[0] == pytest.approx(0.0, abs=1e-12)  # no step at the width


def test_the_surface_passes_through_its_grid():
    """OCC's projection of every grid point onto the face: within 1e-6 mm; and the face is a
    height field, z = f(x, y), between the grid points too."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    p = Repulsion(width=600.0, depth=1500.0, spacing=100.0, law="cosine")
    g = repulsion_grid([_ring(1800.0, wobble=200.0)], p)
    face = surface_face(g)
    assert face.is_valid
    S = BRep_Tool.Surface_s(face.wrapped)
    pts = g.points
    worst = max(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), S).LowerDistance() for q in pts[::7])
    assert worst <= 1e-6
    # between the grid points: the face's point at (u, v) lies at x = u, y = v, at the height
    # of the bicubic that interpolates the grid (scipy's, made here from the grid alone)
    from scipy.interpolate import RectBivariateSpline

    f = RectBivariateSpline(g.x, g.y, g.z, kx=3, ky=3, s=0)
    rng = np.random.default_rng(3)
    for u, v in rng.uniform([g.x[0], g.y[0]], [g.x[-1], g.y[-1]], size=(50, 2)):
        q = S.Value(float(u), float(v))
        assert (q.X(), q.Y(), q.Z()) == pytest.approx((u, v, float(f.ev(u, v))), abs=1e-6)


def test_the_lip_of_a_cosine_dent_round_a_ring_is_the_circle_it_must_be():
    """Around a ring of radius R the cosine law dents the grid to depth * (1 + cos(pi d / w)) / 2
    at plan distance d: cut s under the level, the lip is the circle of radius R + d*, d* = w /
    pi * acos(2 s / depth - 1), and the ring's inside rises back through the cut on the circle
    R - d*, a loop inside the lip."""
    R, w, depth, s = 2000.0, 800.0, 1500.0, 300.0
    p = Repulsion(width=w, depth=depth, spacing=50.0, law="cosine")
    g = repulsion_grid([_ring(R)], p)
    lip, others = lip_loops(g, s)
    d = w / math.pi * math.acos(2.0 * s / depth - 1.0)
    r = np.linalg.norm(lip.points[:, :2], axis=1)
    # the ring is a polygon of 720 chords (0.03 mm inside the circle) and the surface a
    # bicubic through a 50 mm grid: 1 mm is what both leave
    assert np.abs(r - (R + d)).max() < 1.0
    assert np.allclose(lip.points[:, 2], -s)
    assert not lip.inner and lip.area == pytest.approx(math.pi * (R + d) ** 2, rel=1e-3)
    assert len(others) == 1 and others[0].inner
    assert np.abs(np.linalg.norm(others[0].points[:, :2], axis=1) - (R - d)).max() < 1.0


def test_the_lip_points_lie_on_the_surface_at_the_slice_level():
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    p = Repulsion(width=700.0, depth=1400.0, spacing=100.0, law="gaussian", follow_height=0.5)
    g = repulsion_grid([_ring(1600.0, wobble=300.0), _ring(600.0, z=300.0)], p)
    lip, _ = lip_loops(g, 250.0)
    S = BRep_Tool.Surface_s(surface_face(g).wrapped)
    assert max(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), S).LowerDistance() for q in lip.points[::5]) < 1e-5


def test_the_lip_is_rebuilt_as_a_periodic_design_curve_keeping_r_min():
    from OCP.BRep import BRep_Tool

    p = Repulsion(width=800.0, depth=1500.0, spacing=100.0, law="cosine")
    lip, _ = lip_loops(repulsion_grid([_ring(2500.0, wobble=100.0)], p), 300.0)
    dc = lip_curve(lip, tol=10.0, r_min=1000.0)
    assert dc.periodic and dc.report.min_radius >= 1000.0 and dc.report.max_dev <= 10.0
    curve = BRep_Tool.Curve_s(dc.edge.wrapped, 0.0, 1.0)
    assert curve.IsPeriodic() and dc.report.poles < len(lip.points) / 4


def test_no_closed_loop_names_what_to_change():
    p = Repulsion(width=500.0, depth=400.0, spacing=100.0, law="cosine")
    g = repulsion_grid([_ring(1500.0)], p)
    with pytest.raises(InputError, match=r"no closed loop 600 mm under its level.*depth of 400 mm.*width of 500 mm"):
        lip_loops(g, 600.0)
    with pytest.raises(InputError, match="positive depth"):
        lip_loops(g, 0.0)


@pytest.mark.parametrize("kwargs,match", [
    ({"spacing": 300.0}, r"coarser than the deformation width 500 mm can resolve.*at most 250 mm"),
    ({"law": "linear"}, "use one of step, cosine, gaussian"),
    ({"follow_height": 1.5}, "follow_height=1.5"),
    ({"depth": -1.0}, "depth=-1.0"),
    ({"margin": -5.0}, "margin=-5.0"),
])
def test_bad_parameters_are_refused_with_their_limits(kwargs, match):
    args = {"width": 500.0, "depth": 1000.0, "spacing": 100.0} | kwargs
    with pytest.raises(InputError, match=match):
        Repulsion(**args)


def test_a_recorded_movement_dents_a_grid_with_one_lip():
    """The bundled recording's design markers (cleaned and decimated as the thesis does),
    enlarged three times as the bowl does before placing them: one lip round the dent, its
    points on the slice, the deepest grid point inside it."""
    from shapely.geometry import Point, Polygon

    from fabkernel.motion import thesis_points
    from fabkernel.samples import sample_path

    pts = thesis_points(sample_path())
    curves = [3.0 * P for label, P in pts.items() if label in ("LHEE", "RHEE", "LWRA", "RWRA")]
    p = Repulsion(width=1200.0, depth=1500.0, spacing=150.0, law="cosine")
    g = repulsion_grid(curves, p)
    lip, others = lip_loops(g, 300.0)
    i, j = np.unravel_index(np.argmin(g.z), g.z.shape)
    assert Polygon(lip.points[:, :2]).contains(Point(g.x[i], g.y[j]))
    assert all(o.area < lip.area for o in others)


def test_the_rebuilt_lip_lies_exactly_on_its_slice():
    p = Repulsion(width=800.0, depth=1500.0, spacing=100.0, law="cosine", level=300.0)
    lip, _ = lip_loops(repulsion_grid([_ring(2500.0, wobble=100.0)], p), 300.0)
    dc = lip_curve(lip, tol=10.0, r_min=1000.0)
    assert np.all(dc.poles[:, 2] == 0.0)  # every pole at the slice's height, so the whole curve
    assert dc.report.max_dev <= 10.0
