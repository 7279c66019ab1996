"""Developable strips between two rails (fabkernel.forms.developable), on rails whose answer is
known in closed form: two circles of a cone have torsal rulings (the cone's generators), two
skew straights have none."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.forms.developable import developable_strip, twist_deg


def _circle(radius: float, z: float, degrees: np.ndarray):
    t = np.radians(degrees)
    pts = np.stack([radius * np.cos(t), radius * np.sin(t), np.full_like(t, z)], axis=1)
    tan = np.stack([-np.sin(t), np.cos(t), np.zeros_like(t)], axis=1)
    return radius * t, pts, tan


def _area3(tri: np.ndarray) -> float:
    return 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


def _area2(tri: np.ndarray) -> float:
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return 0.5 * float(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum())


def test_a_cone_is_ruled_along_its_generators():
    """Two circles of a cone (radii 2000 and 1600 mm, 500 mm apart) sampled at different steps:
    the least-twisted strip joins points of equal angle (the generators), twist nil, and its
    development has the cone's area and each ruling's length."""
    sa, a, ta = _circle(2000.0, 0.0, np.arange(0.0, 90.0 + 1e-9, 1.5))
    sb, b, tb = _circle(1600.0, 500.0, np.arange(0.0, 90.0 + 1e-9, 2.25))
    strip = developable_strip(sa, a, ta, sb, b, tb)
    # stations of different steps: a chain that advances one station at a time must pass rulings
    # up to one step of A (1.5 deg) off the generators; none is farther off, nor twists more
    off = np.abs(1.5 * strip.path[:, 0] - 2.25 * strip.path[:, 1])
    assert off.max() <= 1.5 + 1e-9
    _, a1, t1 = _circle(2000.0, 0.0, np.array([1.5]))
    _, b0, t0 = _circle(1600.0, 500.0, np.array([0.0]))
    assert strip.twist.max() <= float(twist_deg(a1[0], t1[0], b0[0], t0[0])) + 1e-9
    # where the stations meet at one angle, the ruling is the generator and its twist vanishes
    same = [k for k, (i, j) in enumerate(strip.path) if abs(1.5 * i - 2.25 * j) < 1e-9]
    assert len(same) >= 10 and strip.twist[same].max() < 1e-6
    l3, l2 = strip.ruling_lengths()
    assert np.allclose(l3, l2, atol=1e-9)
    slant = math.hypot(400.0, 500.0)
    assert np.abs(l3[same] - slant).max() < 1e-9
    # the frustum's quarter: pi/4 * (R1 + R2) * slant, less what the chords cut off
    assert _area2(strip.triangles2()) == pytest.approx(_area3(strip.triangles3()), rel=1e-12)
    assert _area3(strip.triangles3()) == pytest.approx(math.pi / 4 * 3600.0 * slant, rel=2e-3)


def test_skew_straights_have_no_torsal_ruling_and_say_so():
    """Two straights 30 degrees skew: every ruling twists, and the strip reports by how much,
    while still unrolling exactly (it is a chain of plane triangles)."""
    s = np.linspace(0.0, 2000.0, 9)
    a = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)
    d = np.array([math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))])
    b = np.array([0.0, 600.0, 0.0]) + s[:, None] * d
    strip = developable_strip(s, a, np.tile([1.0, 0, 0], (9, 1)), s, b, np.tile(d, (9, 1)))
    assert strip.twist.min() > 5.0
    l3, l2 = strip.ruling_lengths()
    assert np.allclose(l3, l2, atol=1e-9)
    assert _area2(strip.triangles2()) == pytest.approx(_area3(strip.triangles3()), rel=1e-12)


def test_the_twist_of_a_ruling_is_the_angle_between_its_end_normals():
    pa, pb = np.array([0.0, 0, 0]), np.array([0.0, 1000.0, 0])
    ta = np.array([1.0, 0, 0])
    for deg in (0.0, 3.0, 20.0):
        r = math.radians(deg)
        tb = np.array([math.cos(r), 0.0, math.sin(r)])
        assert twist_deg(pa, ta, pb, tb) == pytest.approx(deg, abs=1e-9)


def test_the_development_carries_points_back_onto_the_strip():
    sa, a, ta = _circle(2000.0, 0.0, np.arange(0.0, 60.0 + 1e-9, 2.0))
    sb, b, tb = _circle(1600.0, 500.0, np.arange(0.0, 60.0 + 1e-9, 2.0))
    strip = developable_strip(sa, a, ta, sb, b, tb)
    rng = np.random.default_rng(3)
    t2, t3 = strip.triangles2(), strip.triangles3()
    k = rng.integers(0, len(t2), 50)
    w = rng.dirichlet([1, 1, 1], 50)
    p2 = np.einsum("pk,pkd->pd", w, t2[k])
    p3 = strip.to_3d(p2)
    assert np.abs(p3 - np.einsum("pk,pkd->pd", w, t3[k])).max() < 1e-6
    # distances within one triangle are kept
    for i in range(0, 50, 7):
        q2 = np.einsum("k,kd->d", w[(i + 1) % 50], t2[k[i]])
        assert np.linalg.norm(strip.to_3d(q2)[0] - p3[i]) == pytest.approx(np.linalg.norm(q2 - p2[i]), abs=1e-6)


def _converging_rails():
    """Rail A straight along x; rail B 400 mm beside it for 1.5 m, then closing in to 60 mm."""
    s = np.linspace(0.0, 3000.0, 61)
    a = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)
    y = np.where(s < 1500.0, 400.0, 400.0 - (s - 1500.0) * (340.0 / 1500.0))
    b = np.stack([s, y, np.zeros_like(s)], axis=1)
    tb = np.gradient(b, axis=0)
    tb /= np.linalg.norm(tb, axis=1)[:, None]
    return developable_strip(s, a, np.tile([1.0, 0, 0], (61, 1)), s, b, tb)


def test_a_stretch_where_the_rails_close_in_has_no_panel_and_says_where():
    from fabkernel.parts.panel import PanelRules, panels_between

    strip = _converging_rails()
    panels, notes = panels_between(("LA", "RA"), strip, (20.0, 20.0), joints_at=np.array([0.5]),
                                   rules=PanelRules(min_width_mm=100.0), sheet_size=(1480.0, 2980.0), min_cold_bend_mm=1200.0)
    close = [f for f in notes if f.rule == "panel.rails_close"]
    assert len(close) == 1 and close[0].measured < 100.0 and close[0].location[0] > 2200.0
    assert panels and all(p.outline[:, 0].max() < 2800.0 for p in panels)
    # a panel is planar here: no twist, no thermoforming, and its area is what the offsets leave
    assert max(p.twist_deg for p in panels) < 1e-6


def test_a_hole_that_would_cut_its_edge_is_left_out_with_a_finding():
    from fabkernel.parts.panel import PanelRules, panels_between

    strip = _converging_rails()
    rules = PanelRules(hole_diameter_mm=22.0, edge_distance_mm=5.0, min_width_mm=100.0)
    panels, notes = panels_between(("LA", "RA"), strip, (20.0, 20.0), joints_at=np.array([0.5]), rules=rules,
                                   sheet_size=(1480.0, 2980.0), min_cold_bend_mm=1200.0)
    outside = [f for f in notes if f.rule == "panel.hole_outside"]
    assert outside and all(f.location is not None and f.measured < f.limit for f in outside)
    assert all(len(p.holes) == 0 for p in panels)  # none drilled: each would have cut the edge


def _parallel_rails(apart: float, length: float):
    s = np.linspace(0.0, length, 25)
    a = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)
    b = a + [0.0, apart, 0.0]
    t = np.tile([1.0, 0, 0], (25, 1))
    return developable_strip(s, a, t, s, b, t)


def _rows(panel):
    """A panel's holes, by the row they sit on: the edge they are nearer."""
    y = panel.holes[:, 1] if len(panel.holes) else np.zeros(0)
    lo, hi = panel.outline[:, 1].min(), panel.outline[:, 1].max()
    return panel.holes[np.abs(y - lo) < np.abs(y - hi)], panel.holes[np.abs(y - lo) >= np.abs(y - hi)]


def test_the_holes_of_a_narrow_panel_keep_their_spacing_by_sliding_along_their_rows():
    """80 mm of sheet between rails 130 mm apart: the two rows of holes run 20 mm apart, so the
    holes opposite each other would leave 9 mm of sheet between them; each of the second row
    slides along it until it keeps the spacing, and none is lost."""
    from scipy.spatial.distance import pdist

    from fabkernel.parts.panel import PanelRules, panels_between

    rules = PanelRules(min_width_mm=70.0)
    assert rules.hole_spacing_mm == rules.edge_distance_mm + rules.hole_diameter_mm / 2.0
    panels, notes = panels_between(("LA", "RA"), _parallel_rails(130.0, 1200.0), (20.0, 20.0), joints_at=np.array([]),
                                   rules=rules, sheet_size=(1480.0, 2980.0), min_cold_bend_mm=1200.0)
    (panel,) = panels
    assert np.ptp(panel.outline[:, 1]) == pytest.approx(80.0, abs=0.1)
    a, b = _rows(panel)
    # each row as the pitch lays it out: 1200 mm less the ends' half joint gaps and edge
    # distances, at most 300 mm apart
    length = 1200.0 - 2 * (rules.joint_gap_mm / 2.0 + rules.edge_distance_mm)
    want = math.ceil(length / rules.hole_pitch_mm) + 1
    assert len(a) == len(b) == want
    assert np.ptp(a[:, 1]) < 1e-6 and abs(a[0, 1] - b[0, 1]) == pytest.approx(20.0, abs=0.1)
    assert pdist(panel.holes).min() >= rules.hole_spacing_mm - 1e-6
    assert not [f for f in notes if f.rule == "panel.hole_spacing"]


def test_a_hole_with_no_room_along_its_row_is_left_out_with_a_finding():
    """The same rails over 100 mm: each row (30 mm) is shorter than the spacing and takes one
    hole at its middle; the second row's, 20 mm from the first, has nowhere to go and is left
    out, with its place."""
    from scipy.spatial.distance import pdist

    from fabkernel.parts.panel import PanelRules, panels_between

    rules = PanelRules(min_width_mm=70.0)
    panels, notes = panels_between(("LA", "RA"), _parallel_rails(130.0, 100.0), (20.0, 20.0), joints_at=np.array([]),
                                   rules=rules, sheet_size=(1480.0, 2980.0), min_cold_bend_mm=1200.0)
    (panel,) = panels
    assert len(panel.holes) == 1
    crowded = [f for f in notes if f.rule == "panel.hole_spacing"]
    assert len(crowded) == 1 and crowded[0].measured == pytest.approx(20.0, abs=0.1) and crowded[0].location is not None
    assert crowded[0].location[0] == pytest.approx(50.0, abs=0.5)  # the rows' middle, on the strip
    assert len(pdist(panel.holes)) == 0
