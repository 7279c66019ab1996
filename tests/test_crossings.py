"""Crossings of bent tubes resolved by rule (fabkernel.curves.crossings, parts.node), measured
by other routes: OCC distances between the centreline wires, OCC booleans between the solids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel import tables
from fabkernel.curves import centreline_from_ips
from fabkernel.curves.crossings import cut_at, resolve_crossings, sub_centreline
from fabkernel.errors import InputError

LOWER, UPPER = tables.chs("76.1x4.0"), tables.chs("42.4x3.2")
CLR = 3 * LOWER.od


def _cl(ips, sec):
    return centreline_from_ips(np.asarray(ips, float), clr=3 * sec.od, clamp=2 * sec.od, section=sec)


def _wire_distance(a, b) -> float:
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape

    d = BRepExtrema_DistShapeShape(a.wire.wrapped, b.wire.wrapped)
    d.Perform()
    return d.Value()


def _pair(offset: float, angle_deg: float = 90.0):
    """A thick tube along x with two bends far away, and a thin one crossing it at ``angle_deg``
    in plan, its axis ``offset`` mm above the thick one's."""
    thick = _cl([(-3000, 0, 0), (-1500, 0, 0), (1500, 0, 300), (3000, 0, 300)], LOWER)
    a = math.radians(angle_deg)
    d = np.array([math.cos(a), math.sin(a), 0.0])
    z = float(np.interp(0.0, [-1500, 1500], [0, 300])) + offset
    mid = np.array([0.0, 0.0, z])
    up = np.array([0.0, 0.0, 300.0])
    thin = _cl([mid - 2500 * d + up, mid - 1200 * d, mid + 1200 * d, mid + 2500 * d + up], UPPER)
    return {"K": thick, "T": thin}, {"K": LOWER.radius, "T": UPPER.radius}


def test_cut_anywhere_keeps_the_centreline():
    cl = _pair(0.0)[0]["T"]
    for s in (100.0, 0.5 * cl.length, cl.length - 100.0) + tuple(  # on straights, and inside each bend
            float(sum(cl.straights[: k + 1]) + sum(b.arc_length for b in cl.bends[:k]) + 0.37 * cl.bends[k].arc_length)
            for k in range(cl.n_bends)):
        a, b = cut_at(cl, s)
        wa, wb = a.wire, b.wire
        assert wa.length == pytest.approx(s, abs=1e-6) and wb.length == pytest.approx(cl.length - s, abs=1e-6)
        assert (wa.position_at(1.0) - wb.position_at(0.0)).length < 1e-6
        assert (wa.tangent_at(1.0) - wb.tangent_at(0.0)).length < 1e-6
        assert all(x.radius == cl.clr for x in a.bends + b.bends)
    sub = sub_centreline(cl, 500.0, 1500.0)
    assert sub.wire.length == pytest.approx(1000.0, abs=1e-6)
    with pytest.raises(InputError):
        cut_at(cl, cl.length + 1.0)


def test_a_near_miss_is_moved_apart_to_the_gap():
    cls, radii = _pair(70.0)  # clear of each other's steel (59.25 mm), not of the 30 mm gap
    before = _wire_distance(cls["K"], cls["T"])
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=40.0, fade_mm=800.0)
    assert len(res.separated) == 1 and not res.nodes and not res.unresolved
    after = _wire_distance(res.centrelines["K"], res.centrelines["T"])
    assert before < 59.25 + 30.0 <= after < 59.25 + 30.0 + 2.0  # just enough
    for name, cl in res.centrelines.items():
        # bends stay the die's, straights stay clampable, and the far ends did not move
        assert all(b.radius == cls[name].clr for b in cl.bends)
        assert cl.min_inner_straight >= cls[name].clamp - 1e-6
        assert np.allclose(cl.ips[[0, -1]], cls[name].ips[[0, -1]])
        moved = np.linalg.norm(cl.ips - cls[name].ips, axis=1).max()
        assert moved == pytest.approx(res.moved_mm[name]) and moved <= 40.0


def test_a_true_crossing_past_the_limit_becomes_a_seated_node():
    cls, radii = _pair(30.0)  # 30 mm apart: separating needs 30 mm each, seating pulls 15
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=20.0)
    assert not res.separated and not res.unresolved and len(res.nodes) == 1
    n = res.nodes[0]
    assert (n.thin, n.thick) == ("T", "K")
    # the thin tube's section lands inside the thick one's, 2 mm inside its wall
    assert n.distance + UPPER.radius <= LOWER.radius - 2.0 + 0.5
    assert n.pull_mm == pytest.approx(30.0 - (LOWER.radius - UPPER.radius - 2.0), abs=0.6)
    assert _wire_distance(res.centrelines["K"], res.centrelines["T"]) == pytest.approx(n.distance, abs=0.05)
    assert "K" not in res.moved_mm  # only the thin tube moves to a node


@pytest.mark.parametrize("rule", ["separate", "join", "auto"])
def test_a_crossing_no_rule_resolves_is_unresolved_with_the_reason(rule):
    cls, radii = _pair(30.0, angle_deg=12.0)  # too flat for a saddle weld
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=20.0, rule=rule)
    assert not res.nodes and not res.separated and len(res.unresolved) == 1
    why = res.unresolved[0][1]
    # separating moves each tube 30 mm; steepening the thin one onto the thick moves it more
    assert "more than the limit of 20 mm" in why
    assert "pulls" not in why  # the pull (15 mm) is within the limit: only the angle stops a node
    assert ("too flat" in why) == ("cannot be steepened" in why) == (rule != "separate")


def test_a_flat_crossing_is_welded_with_the_thin_tube_turned_onto_the_thick():
    """15 degrees is too flat for a saddle weld, and separating needs 45 mm each (limit 40):
    the thin tube gets a bend on each side, and its arms run onto the thick tube at 26 degrees.
    Measured on the pieces split_sweep makes: two valid pieces, each meeting the thick tube's
    axis at 25 degrees or more on a straight longer than its cope, sharing no steel with the
    thick tube and touching it (OCC), and nowhere farther from the thin tube as it was than
    the limit (OCC's distance to the old wire)."""
    from build123d import Vertex
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape

    from fabkernel.model import precise_volume, shape_is_valid
    from fabkernel.parts.edge_tube import NodeCut, split_sweep
    from fabkernel.parts.node import touch_window_mm
    from fabkernel.parts.tube import sweep_tube

    cls, radii = _pair(0.0, angle_deg=15.0)
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=40.0)
    assert not res.unresolved and not res.separated and len(res.nodes) == 1
    (n,) = res.nodes
    assert (n.thin, n.thick) == ("T", "K") and n.span is not None and n.angle_deg >= 25.0
    K, T = res.centrelines["K"], res.centrelines["T"]
    assert np.allclose(K.ips, cls["K"].ips)  # the thick tube stays
    assert T.n_bends == cls["T"].n_bends + 4  # a bend each side, and two inside the thick tube
    half = touch_window_mm(K, n.s_thick, T, n.s_thin, LOWER.radius + UPPER.radius) + LOWER.radius
    cut = NodeCut(n.span[0], "K", sub_centreline(K, n.s_thick - half, n.s_thick + half), LOWER.radius, n.point, n.span[1])
    _, pieces, solids, links, ends = split_sweep(("T", T, UPPER, 12000.0, (cut,), ()))
    assert len(pieces) == 2 and links == ["K"] and ends == ["cap", "cap"]
    thick = sweep_tube(K, LOWER)
    kw = K.wire
    for k, (piece, solid) in enumerate(zip(pieces, solids)):
        assert shape_is_valid(solid)
        assert precise_volume(type(solid)(BRepAlgoAPI_Common(solid.wrapped, thick.wrapped).Shape())) < 1.0
        d = BRepExtrema_DistShapeShape(solid.wrapped, thick.wrapped)
        d.Perform()
        assert d.Value() < 0.05
        w = piece.wire
        end, tangent = (w.position_at(1.0), w.tangent_at(1.0)) if k == 0 else (w.position_at(0.0), w.tangent_at(0.0))
        on = BRepExtrema_DistShapeShape(Vertex(end).wrapped, kw.wrapped)
        on.Perform()
        assert on.Value() <= LOWER.radius - UPPER.radius - 2.0 + 0.5  # its section lands on the thick tube
        u = kw.tangent_at(kw.param_at_point(on.PointOnShape2(1)))
        assert math.degrees(math.acos(min(1.0, abs(tangent.dot(u))))) >= 25.0 - 1e-6
        arm = piece.straights[-1] if k == 0 else piece.straights[0]
        angle = math.radians(n.angle_deg)
        assert arm >= LOWER.radius / math.sin(angle) + UPPER.radius / math.tan(angle) - 1e-6  # the cope is on the straight
        far = 0.0
        for t in np.linspace(0.0, 1.0, 200):
            dd = BRepExtrema_DistShapeShape(Vertex(w.position_at(t)).wrapped, cls["T"].wire.wrapped)
            dd.Perform()
            far = max(far, dd.Value())
        assert far <= 40.0 + 0.1 and far == pytest.approx(n.pull_mm, abs=1.0)


def test_bad_rules_are_refused():
    cls, radii = _pair(70.0)
    with pytest.raises(InputError):
        resolve_crossings(cls, radii, gap=30.0, limit_mm=40.0, rule="weld")
    with pytest.raises(InputError):
        resolve_crossings(cls, radii, gap=float("nan"), limit_mm=40.0)


def test_node_pieces_are_coped_onto_the_thick_tube():
    """The thin tube cut at the node: two pieces, each sharing no steel with the thick tube and
    touching it (the weld), and every piece valid."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape

    from fabkernel.model import precise_volume, shape_is_valid
    from fabkernel.parts.edge_tube import NodeCut, split_sweep
    from fabkernel.parts.node import touch_window_mm
    from fabkernel.parts.tube import sweep_tube

    cls, radii = _pair(0.0, angle_deg=60.0)
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=20.0)
    (n,) = res.nodes
    K, T = res.centrelines["K"], res.centrelines["T"]
    half = touch_window_mm(K, n.s_thick, T, n.s_thin, LOWER.radius + UPPER.radius) + LOWER.radius
    cut = NodeCut(n.s_thin, "K", sub_centreline(K, n.s_thick - half, n.s_thick + half), LOWER.radius, n.point)
    _, pieces, solids, links, ends = split_sweep(("T", T, UPPER, 12000.0, (cut,), ()))
    assert len(pieces) == 2 and links == ["K"] and ends == ["cap", "cap"]
    thick = sweep_tube(K, LOWER)
    for s in solids:
        assert shape_is_valid(s)
        common = BRepAlgoAPI_Common(s.wrapped, thick.wrapped)
        assert precise_volume(type(s)(common.Shape())) < 1.0
        d = BRepExtrema_DistShapeShape(s.wrapped, thick.wrapped)
        d.Perform()
        assert d.Value() < 0.05
    # the cope takes away steel only near the node: each piece lost less than a thick diameter of tube
    whole = sum(precise_volume(sweep_tube(p, UPPER)) for p in pieces)
    lost = whole - sum(precise_volume(s) for s in solids)
    assert 0.0 < lost < UPPER.area_mm2 * 2 * LOWER.od / math.sin(math.radians(60.0))


def test_a_smaller_hold_is_taken_where_the_limit_resolves_less(monkeypatch):
    """The greedy rounds are not monotone in the limit: resolve_crossings tries the limit first,
    then smaller holds down to half of it, and takes the first hold that resolves every crossing
    (else the one leaving fewest unresolved). Here the rounds are replaced by a stand-in whose
    outcome depends on the hold only, so the choice is what is measured."""
    from fabkernel.curves import crossings as X

    cls, radii = _pair(70.0)
    seen = []

    def rounds(unresolved_at):
        def fake(original, radii, gap, limit, rule, fade, min_angle):
            seen.append(limit)
            left = tuple((None, f"left at {limit:g}") for _ in range(unresolved_at(limit)))
            return X.Resolution(dict(original), (), (), left, {"T": 0.9 * limit})
        return fake

    # only holds between 45 and 50 mm resolve everything; the largest such is taken, the rest not tried
    monkeypatch.setattr(X, "_resolve", rounds(lambda h: 0 if 45.0 <= h <= 50.0 else 2))
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=76.0)
    holds = [76.0 * (1 - 0.5 * k / X.HOLD_STEPS) for k in range(X.HOLD_STEPS + 1)]
    assert seen == [h for h in holds if h >= 45.0][: len(seen)] and seen[0] == 76.0
    assert not res.unresolved and res.held_mm == max(h for h in holds if 45.0 <= h <= 50.0)
    assert res.moved_mm["T"] <= res.held_mm
    # nothing resolves all: every hold down to half the limit is tried, the fewest left is taken
    seen.clear()
    monkeypatch.setattr(X, "_resolve", rounds(lambda h: 1 if h < 60.0 else 3))
    res = X.resolve_crossings(cls, radii, gap=30.0, limit_mm=76.0, map_fn=lambda fn, xs, context: [fn(x, context) for x in xs],
                              batch=2)
    assert sorted(seen, reverse=True) == holds and min(seen) == 38.0
    assert len(res.unresolved) == 1 and res.held_mm == max(h for h in holds if h < 60.0)


def test_the_limit_is_the_hold_when_it_resolves():
    cls, radii = _pair(70.0)
    res = resolve_crossings(cls, radii, gap=30.0, limit_mm=40.0, fade_mm=800.0)
    assert not res.unresolved and res.held_mm == 40.0
