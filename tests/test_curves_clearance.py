"""Tests of fabkernel.curves.clearance.find_clashes on constructed cases."""

from __future__ import annotations

import numpy as np
import pytest

from fabkernel.curves.clearance import Clash, find_clashes
from fabkernel.curves.fit import fit
from fabkernel.errors import InputError


def _line(y, z=0.0, n=50, length=1000.0):
    x = np.linspace(0, length, n)
    return np.c_[x, np.full(n, y), np.full(n, z)]


def test_parallel_lines_known_distance():
    a = fit(_line(0.0), tol=0.1, name="a")
    b = fit(_line(80.0, z=60.0), tol=0.1, name="b")  # 100 mm apart
    assert find_clashes([a, b], 90.0) == []
    clashes = find_clashes([a, b], 120.0)
    assert len(clashes) == 1  # one passage, not one clash per sample pair
    c = clashes[0]
    assert isinstance(c, Clash) and not c.is_self and (c.a, c.b) == (0, 1)
    assert c.distance == pytest.approx(100.0, abs=1e-3)
    assert np.linalg.norm(np.subtract(c.point_a, c.point_b)) == pytest.approx(c.distance, abs=1e-6)
    assert "a" in str(c) and "b" in str(c)


def test_crossing_lines_point_and_arc_length():
    a = fit(_line(0.0), tol=0.1, name="a")
    y = np.linspace(-500, 500, 40)
    b = fit(np.c_[np.full(40, 300.0), y, np.full(40, 30.0)], tol=0.1, name="b")
    (c,) = find_clashes([a, b], 50.0)
    assert c.distance == pytest.approx(30.0, abs=1e-3)
    assert c.point_a == pytest.approx((300.0, 0.0, 0.0), abs=0.05)
    assert c.s_a == pytest.approx(300.0, abs=0.5)
    assert c.s_b == pytest.approx(500.0, abs=0.5)


def test_curve_looping_back_on_itself():
    # goes out along x, turns in a wide U (r = 400) and comes back 60 mm above and beside
    t1 = np.linspace(0, 2000, 40)
    out = np.c_[t1, np.zeros(40), np.zeros(40)]
    th = np.linspace(-np.pi / 2, np.pi / 2, 40)[1:-1]
    turn = np.c_[2000 + 400 * np.cos(th), 400 + 400 * np.sin(th), 30 * (th + np.pi / 2) / np.pi]
    back = np.c_[t1[::-1], np.full(40, 800.0), np.full(40, 30.0)]
    # bend the return leg down to pass 60 mm from the start of the outgoing leg
    back[:, 1] = 800 - 740 * np.clip((1000 - back[:, 0]) / 500, 0, 1)
    P = np.r_[out, turn, back]
    c = fit(P, tol=0.5, r_min=150.0, name="loop")
    clashes = find_clashes([c], 100.0)
    assert clashes and all(k.is_self for k in clashes)
    k = clashes[0]
    # brute force on 1 mm samples, pairs more than pi * d apart along the arc
    X = c.sample(6000)
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))]
    D = np.linalg.norm(X[:, None, :] - X[None, ::3, :], axis=2)
    far = np.abs(s[:, None] - s[None, ::3]) > np.pi * 100.0
    brute = D[far].min()
    assert k.distance == pytest.approx(brute, abs=0.5)
    assert k.distance <= brute + 1e-6 or k.distance == pytest.approx(brute, abs=0.5)
    assert abs(k.s_a - k.s_b) > np.pi * 100.0
    assert 40.0 < k.distance < 80.0
    assert find_clashes([c], 100.0, self_check=False) == []


def test_own_neighbourhood_is_ignored():
    th = np.linspace(0, np.pi, 60)  # a half circle r=300: neighbours are close, not clashes
    P = np.c_[300 * np.cos(th), 300 * np.sin(th), 0 * th]
    c = fit(P, tol=0.2)
    assert find_clashes([c], 50.0) == []


def test_accepts_edges_and_arrays():
    a = fit(_line(0.0), tol=0.1)
    clashes = find_clashes([a.edge, _line(40.0)], 50.0)
    assert len(clashes) == 1 and clashes[0].distance == pytest.approx(40.0, abs=1e-3)


def test_bad_min_distance():
    with pytest.raises(InputError, match="min_distance"):
        find_clashes([_line(0.0)], 0.0)


def _brute_polyline_distance(P, Q, n=400):
    """Closest distance of two polylines by dense sampling of every segment (for checking)."""
    def dense(X):
        t = np.linspace(0.0, 1.0, n)[:, None, None]
        return (X[:-1][None] + t * np.diff(X, axis=0)[None]).reshape(-1, 3)

    from scipy.spatial import cKDTree

    d, _ = cKDTree(dense(Q)).query(dense(P))
    return float(d.min())


def test_polylines_refined_exactly():
    """Arrays are polylines: the clash distance is their true closest distance (between segment
    interiors here, where no vertex or sample lies), to well under the sampling step."""
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 1000.0, 9)  # 125 mm segments: samples alone would miss by millimetres
    for _ in range(5):
        P = np.c_[x, rng.normal(0, 20, 9), rng.normal(0, 20, 9)]
        Q = np.c_[rng.normal(500, 20, 9), x - 500.0, 60.0 + rng.normal(0, 20, 9)]
        (c,) = find_clashes([P, Q], 120.0, self_check=False)
        brute = _brute_polyline_distance(P, Q)
        assert c.distance <= brute + 1e-9
        assert c.distance == pytest.approx(brute, abs=0.02)
        assert np.linalg.norm(np.subtract(c.point_a, c.point_b)) == pytest.approx(c.distance, abs=1e-6)
