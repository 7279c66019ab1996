"""The bowl's coping (thesis 4.3.4): its projections measured on the solids in frames across
the lip (OCC's section of each piece by the frame's plane), its roll table rebuilding the axis
from the first point and tangent alone, its pieces within the stock length."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.errors import InputError
from fabkernel.forms.transition import frames_at
from fabkernel.parts.coping import make_coping, rebuild_axis, roll_table

pytestmark = pytest.mark.slow

FORWARD, UPWARD, TOL, STOCK = 7.0, 15.0, 1.0, 12000.0


def _lip():
    from build123d import Edge, Plane

    return Edge.make_ellipse(5000.0, 3500.0, Plane.XY)


@pytest.fixture(scope="module")
def coping():
    return make_coping(_lip(), section="60.3x4.0", forward=FORWARD, upward=UPWARD, roll_r_min=1500.0, tol=TOL,
                       stock=STOCK)


def _section_points(solids, p, t):
    """Points of the pipe's section by the vertical plane through ``p`` across the lip
    (normal ``t``), from OCC's section of every piece."""
    from build123d import Compound
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Section
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt

    plane = gp_Pln(gp_Pnt(*map(float, p)), gp_Dir(*map(float, t)))
    pts = []
    for s in solids:
        b = s.bounding_box(optimal=False)
        if not (b.min.X - 200 <= p[0] <= b.max.X + 200 and b.min.Y - 200 <= p[1] <= b.max.Y + 200):
            continue  # a piece far from this frame
        sec = BRepAlgoAPI_Section(s.wrapped, plane)
        sec.Build()
        for e in Compound(sec.Shape()).edges():
            c = BRepAdaptor_Curve(e.wrapped)
            for u in np.linspace(c.FirstParameter(), c.LastParameter(), 181):
                q = c.Value(float(u))
                pts.append((q.X(), q.Y(), q.Z()))
    return np.asarray(pts)


def test_the_coping_stands_proud_of_the_lip_by_its_projections_in_every_frame(coping):
    """Forward over the riding surface and up over the deck, within the range EN 14974 allows
    and within the roll-bending tolerance of what was asked, every metre round the lip."""
    lip = _lip()
    n = int(lip.length // 1000.0)
    # (half way between the divisions: the pieces meet at the first)
    P, T, N = frames_at(lip, (np.arange(n) + 0.5) / n, 1.0)  # the ellipse runs counter-clockwise
    for p, t, nn in zip(P, T, N):
        S = _section_points(coping.solids, p, t)
        assert len(S), p
        near = S[np.linalg.norm(S - p, axis=1) < 200.0]  # the pipe at this place, not across the bowl
        forward = float(((near - p) @ nn).max())
        upward = float((near[:, 2] - p[2]).max())
        assert 3.0 <= forward <= 12.0 and 3.0 <= upward <= 30.0, (p, forward, upward)
        assert forward == pytest.approx(FORWARD, abs=TOL + 0.1) and upward == pytest.approx(UPWARD, abs=0.1), p


def test_the_roll_table_rebuilds_the_axis(coping):
    """From the first point and tangent alone, the table's arcs (radius, angle, turn) make a
    closed curve within the roll-bending tolerance of the set-back lip."""
    from fabkernel.curves.bending import dist_to_polyline
    from fabkernel.parts.coping import coping_axis

    rows = roll_table(coping.chain)
    assert all(r["radius_mm"] >= 1500.0 for r in rows) and {r["turn"] for r in rows} <= {"left", "right", "straight"}
    assert sum(r["arc_length_mm"] for r in rows) == pytest.approx(coping.chain.length, rel=1e-9)
    a0 = coping.chain.arcs[0]
    R = rebuild_axis(rows, a0.start, a0.tangent, step=2.0)
    assert np.linalg.norm(R[-1] - R[0]) < 1e-6  # it closes on itself
    A = coping_axis(_lip(), 60.3, FORWARD, UPWARD)
    assert dist_to_polyline(A, R).max() <= TOL + 1e-3
    assert dist_to_polyline(R, A).max() <= TOL + 1e-3


def test_the_pieces_are_stock_lengths_swept_end_to_end(coping):
    from fabkernel.model import precise_volume

    lengths = [p.length for p in coping.pieces]
    assert len(lengths) == math.ceil(coping.chain.length / STOCK) and max(lengths) <= STOCK
    assert sum(lengths) == pytest.approx(coping.chain.length, rel=1e-9)
    area = math.pi / 4.0 * (60.3**2 - (60.3 - 8.0) ** 2)
    for p, s in zip(coping.pieces, coping.solids):
        assert s.is_valid
        assert precise_volume(s, 1e-6) == pytest.approx(area * p.length, rel=5e-3)
    for a, b in zip(coping.solids, coping.solids[1:] + coping.solids[:1]):
        assert a.distance_to(b) < 1e-3  # end to end ...
        common = a.intersect(b)
        assert common is None or precise_volume(common, 1e-6) < 1.0  # ... and no steel shared


@pytest.mark.parametrize("kwargs,match", [
    ({"section": "33.7x4.0"}, r"coping 33.7x4.0: EN 14974 asks a coping of at least 40 mm"),
    ({"forward": 2.0}, r"forward projection 2.0 mm: EN 14974 asks 3-12 mm"),
    ({"upward": 31.0}, r"upward projection 31.0 mm: EN 14974 asks 3-30 mm"),
    ({"stock": 0.0}, "stock length 0.0"),
])
def test_a_coping_outside_the_standard_is_refused_with_its_limit(kwargs, match):
    args = {"section": "60.3x4.0", "forward": FORWARD, "upward": UPWARD, "roll_r_min": 1500.0, "tol": TOL} | kwargs
    with pytest.raises(InputError, match=match):
        make_coping(_lip(), **args)
