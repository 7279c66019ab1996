"""Forms on rails with known answers: grid counts and lengths, drill points, ropes, supports,
ruled surface area."""

from __future__ import annotations

import numpy as np
import pytest

from fabkernel.errors import InputError
from fabkernel.forms import Rail, ladder_grid, ruled_surface, supports


def _line(label, z, length=4000.0, y=0.0):
    x = np.linspace(0.0, length, 9)
    return Rail.from_points(label, np.column_stack([x, np.full_like(x, y), np.full_like(x, z)]))


def test_rail_arc_length_fractions():
    r = Rail.from_points("A", np.array([[0, 0, 0], [3000, 0, 0], [3000, 4000, 0]], float))
    assert r.length == pytest.approx(7000.0)
    assert np.allclose(r.at(3 / 7), [3000, 0, 0]) and np.allclose(r.at(0.5), [3000, 500, 0])


def test_ladder_grid_counts_lengths_and_drill_points():
    rails = [_line("RHEE", 0.0), _line("RKNE", 500.0), _line("RFWT", 1100.0)]
    g = ladder_grid("grid-lower", rails, m=4, n=3, body="lower")
    assert len(g.bars) == 2 * 3  # 2 bays x (m - 1) inner stations
    assert len(g.ropes) == 2 * 3  # 2 bays x n levels
    lengths = sorted(b.length for b in g.bars)
    assert np.allclose(lengths, [500] * 3 + [600] * 3)
    bar = g.bars[0]
    assert bar.p0 == (1000.0, 0.0, 0.0) and len(bar.drill_points) == 3
    assert np.allclose([p[2] for p in bar.drill_points], [125, 250, 375])
    assert all(r.length == pytest.approx(2000.0) for r in g.ropes)  # stations at x = 1000..3000
    with pytest.raises(InputError, match="must be even"):
        ladder_grid("g", rails, m=3, n=2, body="lower")
    with pytest.raises(InputError, match="at least 2 rails"):
        ladder_grid("g", rails[:1], m=4, n=2, body="lower")


def test_supports():
    rails = [_line("LHEE", 0.0), _line("LKNE", 450.0)]
    bars = supports("sup", rails, divisions=3, body="lower")
    assert len(bars) == 2 and all(b.role == "support" and b.length == pytest.approx(450.0) for b in bars)
    assert [b.p0[0] for b in bars] == pytest.approx([4000 / 3, 8000 / 3])


def test_ruled_surface_area():
    from build123d import Edge

    a = Edge.make_line((0, 0, 0), (4000, 0, 0))
    b = Edge.make_line((0, 300, 500), (4000, 300, 500))
    face = ruled_surface(a, b)
    assert face.area == pytest.approx(4000 * np.hypot(300, 500), rel=1e-9)
