"""Bars that would share steel: the later one is left out with a finding (details.bars.crowded),
measured against an OCC boolean of the two solids."""

from __future__ import annotations

import numpy as np

from fabkernel.details.bars import crowded
from fabkernel.model import Part
from fabkernel.parts import common_volume, hollow_rod


def _bar(id, p0, p1, r=16.85, with_axis=True):
    fab = {"axis": (tuple(p0), tuple(p1)), "radius_mm": r} if with_axis else {}
    return Part(id, "grid_bar", "S235", hollow_rod(p0, p1, r, r - 4.0), "33.7x4.0", None, {}, fabrication=fab)


def test_a_bar_folded_onto_another_is_left_out():
    a = _bar("a", (0, 0, 0), (1000, 0, 0))
    b = _bar("b", (0, 20, 0), (1000, 40, 0))  # axes 20-40 mm apart: the 33.7 mm bars overlap
    c = _bar("c", (0, 200, 0), (1000, 200, 0))  # clear of both
    assert common_volume(a.shape, b.shape) > 1.0 and common_volume(a.shape, c.shape) == 0.0
    kept, notes = crowded([a, b, c], [])
    assert [p.id for p in kept] == ["a", "c"]
    assert [(f.rule, f.parts) for f in notes] == [("bar.crowded", ("b", "a"))]


def test_a_bar_in_a_footing_is_left_out_and_touching_is_not_sharing():
    footing = _bar("footing-1-ring", (500, -300, 0), (500, 300, 0), r=30.0, with_axis=False)
    through = _bar("through", (0, 0, 0), (1000, 0, 0))
    beside = _bar("beside", (0, 0, 30.0 + 16.85), (1000, 0, 30.0 + 16.85))  # touches its outside
    kept, notes = crowded([through, beside], [footing])
    assert [p.id for p in kept] == ["beside"] and notes[0].parts == ("through", "footing-1-ring")
    assert np.isclose(common_volume(beside.shape, footing.shape), 0.0, atol=1.0)
