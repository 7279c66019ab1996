"""The structure checks on small models whose answers are known: a part joined to nothing, a
chain to the ground broken in the middle, a tube longer than its stock, parts in the surfacing,
a tube too close above it, a footing whose telescope is buried, tubes that run through each
other."""

from __future__ import annotations

import pytest

from fabkernel.checks import ground_clearance, load_path, stock_lengths, tube_overlaps
from fabkernel.designs import Build, Project
from fabkernel.model import GROUND, Joint, Model, Part


def _box(x, y, z, dx=100.0, dy=100.0, dz=100.0):
    from build123d import Box, Pos

    return Pos(x + dx / 2, y + dy / 2, z + dz / 2) * Box(dx, dy, dz).solid()


def _build(parts, joints=(), limits=None):
    project = Project(None, "t", (), None, design="test")
    return Build(project, Model("t", tuple(parts), {}, tuple(joints)), extras={"limits": limits or {}})


def test_joints_name_parts_of_the_model():
    from fabkernel.errors import InputError

    a = Part("a", "edge_tube", "steel", _box(0, 0, 0))
    with pytest.raises(InputError, match="names no part 'b'"):
        Model("m", (a,), {}, (Joint("a", "b"),))
    with pytest.raises(InputError, match="kind 'glue'"):
        Joint("a", GROUND, "glue")


def test_load_path_reaches_through_every_joint_kind_and_no_further():
    parts = [Part(n, "edge_tube", "steel", _box(300 * i, 0, 200)) for i, n in enumerate("abcde")]
    joints = [Joint("a", GROUND, "bears"), Joint("a", "b", "slide"), Joint("b", "c", "weld"), Joint("d", "e", "weld")]
    found = load_path(_build(parts, joints))
    assert sorted(f.parts[0] for f in found) == ["d", "e"]
    for f in found:
        assert f.rule == "structure.load_path" and f.severity.value == "fail"
        assert f.location[2] == pytest.approx(200.0)  # placed at the part's lowest point
    # one more weld and everything stands
    assert load_path(_build(parts, joints + [Joint("c", "d")])) == []
    # a part without a solid (a rope) is not a structural part
    rope = Part("rope", "rope", "polyester")
    assert load_path(_build(parts + [rope], joints + [Joint("c", "d")])) == []


def test_stock_length():
    tubes = [Part(f"t{i}", "edge_tube", "steel", _box(0, 300 * i, 200), quantities={"cut_length_mm": cut})
             for i, cut in enumerate((5999.0, 6000.0, 6000.5, 13000.0))]
    found = stock_lengths(_build(tubes, limits={"stock_length_mm": 6000.0}))
    assert [(f.parts[0], f.measured, f.limit) for f in found] == [("t2", 6000.5, 6000.0), ("t3", 13000.0, 6000.0)]
    # without a project choice the longest stock length of the table holds
    assert [f.parts[0] for f in stock_lengths(_build(tubes))] == ["t3"]


def test_ground_clearance_and_buried_parts():
    parts = [
        Part("deep", "edge_tube", "steel", _box(0, 0, -35)),        # 35 mm into the fill
        Part("low", "grid_bar", "steel", _box(300, 0, 60)),          # 60 mm above it
        Part("high", "edge_tube", "steel", _box(600, 0, 150)),       # clear
        Part("cap", "cap", "steel", _box(900, 0, 10)),               # above, not a tube: no clearance rule
        Part("f-plate", "footing_plate", "steel", _box(1200, 0, -400, dz=20)),  # footings may go down
        Part("f-sleeve", "footing_sleeve", "steel", _box(1200, 0, -380, dz=300)),  # top at -80: buried
        Part("g-sleeve", "footing_sleeve", "steel", _box(1500, 0, -380, dz=500)),  # top at +120: reachable
    ]
    found = {(f.rule, f.parts[0]): f for f in ground_clearance(_build(parts, limits={"tube_clearance_mm": 100.0}))}
    assert set(found) == {("ground.below_surface", "deep"), ("tube.ground_clearance", "low"),
                          ("footing.adjustable", "f-sleeve")}
    assert found[("ground.below_surface", "deep")].measured == pytest.approx(-35.0, abs=1e-6)
    assert found[("ground.below_surface", "deep")].location[2] == pytest.approx(-35.0, abs=1e-6)
    assert found[("tube.ground_clearance", "low")].measured == pytest.approx(60.0, abs=1e-6)
    assert found[("footing.adjustable", "f-sleeve")].measured == pytest.approx(-80.0, abs=1e-6)
    # the surfacing top is the design's, not always z = 0
    moved = ground_clearance(_build(parts, limits={"tube_clearance_mm": 100.0, "surfacing_top_z": -100.0}))
    assert {(f.rule, f.parts[0]) for f in moved} == {("tube.ground_clearance", "deep")}


def test_tube_overlaps_are_the_tubes_that_share_steel():
    """Straight tubes at known axis distances: those closer than the sum of their radii are
    reported, once per passage, and share steel (OCC's Common of the swept tubes); those
    farther apart are not reported and share none. A node's own overlap is not a finding."""
    import numpy as np
    from build123d import Edge, Solid, Vector

    from fabkernel.parts.tube import sweep_tube

    t = np.linspace(-1000.0, 1000.0, 401)[:, None]
    axes = {
        "a": np.c_[t, 0 * t, 0 * t],  # along x
        "b": np.c_[t * np.cos(0.5), t * np.sin(0.5), 0 * t + 70.0],  # 70 mm above a (radii 62.2), at 29 degrees
        "c": np.c_[0 * t + 400.0, t, 0 * t - 70.0],  # 70 mm under a, square to it (radii 76.1)
        "d": np.c_[t, 0 * t + 120.0, 0 * t - 90.0],  # 20 mm under c (radii 62.2), 150 mm from a
    }
    radii = {"a": 38.05, "b": 24.15, "c": 38.05, "d": 24.15}
    found = tube_overlaps(axes, radii)
    pairs = {frozenset(f.parts) for f in found}
    assert pairs == {frozenset(("tube-a", "tube-c")), frozenset(("tube-c", "tube-d"))}
    assert all(f.measured < f.limit for f in found) and len(found) == len(pairs)

    def solid(name):
        P = axes[name]
        return Solid(sweep_tube(Edge.make_line(Vector(*P[0]), Vector(*P[-1])), od=2 * radii[name], wall=3.2).wrapped)

    def shared(x, y):
        common = solid(x).intersect(solid(y))
        pieces = [] if common is None else (list(common) if isinstance(common, list) else [common])
        return sum(p.volume for p in pieces)

    for x, y in (("a", "c"), ("c", "d")):
        assert shared(x, y) > 1.0, (x, y)
    for x, y in (("a", "b"), ("a", "d"), ("b", "c")):
        assert shared(x, y) < 1e-6, (x, y)
    # a node of a and c at their crossing: welded there on purpose
    node = ("c", "a", (400.0, 0.0, -35.0), 200.0)
    assert {frozenset(f.parts) for f in tube_overlaps(axes, radii, nodes=[node])} == {frozenset(("tube-c", "tube-d"))}
