"""STEP output: names, colours, volumes and units survive a write/read round trip."""

from __future__ import annotations

import math

import pytest

from fabkernel.errors import FabError, FileError, GeometryError, InputError
from fabkernel.export.step import count_solids, read_step, step_length_units, write_step
from fabkernel.model import Model, Part

TUBE_R, TUBE_WALL, LINE_L, ARC_R = 20.0, 4.0, 200.0, 70.0


def _model() -> Model:
    from build123d import Box, Cylinder, Edge, Face, Plane, Pos, Wire, sweep

    box = Pos(-200, 0, 0) * Box(100, 50, 20)
    path = Wire(
        [
            Edge.make_line((0, 0, 0), (LINE_L, 0, 0)),
            Edge.make_three_point_arc((LINE_L, 0, 0), (LINE_L + ARC_R, ARC_R, 0), (LINE_L, 2 * ARC_R, 0)),
        ]
    )
    plane = Plane(origin=path @ 0, z_dir=path % 0)
    ring = Face(Wire.make_circle(TUBE_R, plane)) - Face(Wire.make_circle(TUBE_R - TUBE_WALL, plane))
    tube = sweep(ring, path)
    node = Pos(0, -150, 0) * (Cylinder(30, 80) - Pos(12, 0, 0) * Cylinder(5, 100) - Pos(-12, 0, 0) * Cylinder(4, 100))
    skin = Pos(0, 0, -60) * Face.make_rect(600, 400)
    return Model(
        "roundtrip",
        (
            Part("frame-1", "frame", "S235", box.solid(), section="100x50x20", colour=(0.9, 0.1, 0.1)),
            Part("tube-1", "tube", "S355", tube.solid(), section="CHS40x4", colour=(0.1, 0.7, 0.2)),
            Part("node-1", "node", "AlMg3", node.solid(), colour=(0.1, 0.2, 0.9)),
            Part("skin-1", "surface", "PVC", skin, colour=(0.95, 0.85, 0.2)),
            Part("rope-1", "rope", "PP", None, quantities={"length_mm": 1234.5}),
        ),
    )


@pytest.fixture(scope="module")
def model() -> Model:
    return _model()


@pytest.fixture(scope="module")
def written(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("step") / "roundtrip.step"
    assert write_step(model, path) == path
    return path, read_step(path, with_colours=True)


def test_sweep_is_a_hollow_tube(model):
    # Pappus: ring area times the centreline length (line + half circle)
    expected = math.pi * (TUBE_R**2 - (TUBE_R - TUBE_WALL) ** 2) * (LINE_L + math.pi * ARC_R)
    assert model.part("tube-1").shape.volume == pytest.approx(expected, rel=1e-6)
    assert len(model.solids) == 3


def test_names_and_count(model, written):
    path, items = written
    names = [name for name, _, _ in items]
    # the rope has no shape and is not in the file; the order is the model's
    assert names == ["frame-1", "tube-1", "node-1", "skin-1"]
    assert count_solids(shape for _, shape, _ in items) == len(model.solids) == 3
    kinds = {name: type(shape).__name__ for name, shape, _ in items}
    assert kinds["tube-1"] == "Solid" and kinds["skin-1"] in ("Face", "Shell")
    # the plain 2-tuple form
    assert [n for n, _ in read_step(path)] == names


def test_volumes_and_area(model, written):
    _, items = written
    got = {name: shape for name, shape, _ in items}
    for part in model.solids:
        assert got[part.id].Volume() == pytest.approx(part.shape.volume, rel=1e-6), part.id
    assert got["skin-1"].Area() == pytest.approx(600 * 400, rel=1e-9)
    # placed where they were: the box centre is at x=-200
    c = got["frame-1"].Center()
    assert (c.x, c.y, c.z) == pytest.approx((-200, 0, 0), abs=1e-6)


def test_colours(model, written):
    _, items = written
    for name, _, rgb in items:
        assert rgb is not None, name
        assert rgb == pytest.approx(model.part(name).colour, abs=1e-4), name


def test_units_are_mm(written):
    path, _ = written
    units = step_length_units(path)
    assert units and set(units) == {"millimetre"}
    text = path.read_text(encoding="ascii", errors="replace")
    length_units = [line for line in text.splitlines() if "LENGTH_UNIT()" in line]
    assert length_units and all("SI_UNIT(.MILLI.,.METRE.)" in line for line in length_units)


def test_invalid_shape_names_the_part_and_leaves_old_file(tmp_path):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
    from OCP.gp import gp_Pnt
    from build123d import Box, Face

    bow_tie = BRepBuilderAPI_MakePolygon(gp_Pnt(0, 0, 0), gp_Pnt(10, 10, 0), gp_Pnt(10, 0, 0), gp_Pnt(0, 10, 0), True)
    bad = Face(BRepBuilderAPI_MakeFace(bow_tie.Wire(), True).Face())
    model = Model("bad", (Part("ok", "frame", "S235", Box(1, 1, 1).solid()), Part("bowtie-7", "surface", "PVC", bad)))
    target = tmp_path / "bad.step"
    target.write_text("old")
    with pytest.raises(GeometryError, match="bowtie-7"):
        write_step(model, target)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.step"]


def test_a_shape_found_valid_is_not_checked_again_and_an_invalid_one_always_is(monkeypatch):
    """check_parts_valid with a record of shapes seen: a second check of the same parts runs
    BRepCheck on none of them, a new shape object is checked, and an invalid shape is never
    recorded (it fails every time)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
    from OCP.gp import gp_Pnt
    from build123d import Box, Face

    from fabkernel import model as model_module

    calls = []
    real = model_module.shape_is_valid
    monkeypatch.setattr(model_module, "shape_is_valid", lambda s: calls.append(s) or real(s))
    parts = [Part(f"b{k}", "frame", "S235", Box(1 + k, 1, 1).solid()) for k in range(3)]
    seen: dict = {}
    model_module.check_parts_valid(parts, seen)
    assert len(calls) == 3 and len(seen) == 3
    model_module.check_parts_valid(parts, seen)
    assert len(calls) == 3
    model_module.check_parts_valid(parts + [Part("new", "frame", "S235", Box(5, 1, 1).solid())], seen)
    assert len(calls) == 4
    bow_tie = BRepBuilderAPI_MakePolygon(gp_Pnt(0, 0, 0), gp_Pnt(10, 10, 0), gp_Pnt(10, 0, 0), gp_Pnt(0, 10, 0), True)
    bad = Part("bowtie", "surface", "PVC", Face(BRepBuilderAPI_MakeFace(bow_tie.Wire(), True).Face()))
    for _ in range(2):
        with pytest.raises(GeometryError, match="bowtie"):
            model_module.check_parts_valid([bad], seen)
    assert len(calls) == 6 and len(seen) == 4


def test_refuses_nothing_to_write_and_non_shapes(tmp_path):
    with pytest.raises(InputError, match="no part with a shape"):
        write_step(Model("ropes", (Part("r1", "rope", "PP"),)), tmp_path / "x.step")
    with pytest.raises(InputError, match="p1"):
        write_step(Model("odd", (Part("p1", "frame", "S235", shape="box"),)), tmp_path / "x.step")
    assert not (tmp_path / "x.step").exists()


def test_read_step_errors(tmp_path):
    with pytest.raises(FileError):
        read_step(tmp_path / "missing.step")
    junk = tmp_path / "junk.step"
    junk.write_text("this is not ISO-10303-21\n")
    with pytest.raises(FabError, match="junk.step"):
        read_step(junk)


def test_root_name_clash_with_part_id(tmp_path):
    from build123d import Box

    model = Model("same", (Part("same", "frame", "S235", Box(2, 2, 2).solid(), colour=(0.5, 0.5, 0.5)),))
    items = read_step(write_step(model, tmp_path / "same.step"))
    assert [n for n, _ in items] == ["same"]
    assert items[0][1].Volume() == pytest.approx(8.0)


def test_non_ascii_and_quoted_ids_survive(tmp_path):
    from build123d import Box, Pos

    ids = ["träger-1", "tube'2", "节点-3"]
    model = Model("names", tuple(Part(i, "frame", "S235", Pos(3 * k, 0, 0) * Box(1, 1, 1).solid()) for k, i in enumerate(ids)))
    path = write_step(model, tmp_path / "names.step")
    assert [n for n, _ in read_step(path)] == ids
    # written once as UTF-8, not as UTF-8 read as Latin-1 and encoded again
    raw = path.read_bytes()
    assert "träger-1".encode() in raw and "trÃ¤ger".encode() not in raw


def test_compound_of_solids_is_refused_so_bom_and_step_agree(tmp_path):
    from build123d import Box, Pos

    two = Box(1, 1, 1) + Pos(5, 0, 0) * Box(1, 1, 1)  # a build123d Part: a compound of two solids
    model = Model("c", (Part("pair-1", "frame", "S235", two),))
    assert not model.part("pair-1").is_solid
    with pytest.raises(InputError, match="pair-1.*2 solid"):
        write_step(model, tmp_path / "c.step")


def test_read_step_places_nested_instances(tmp_path):
    # a file made by plain cadquery, with a sub-assembly and two placed instances of one box
    import cadquery as cq

    box = cq.Workplane().box(2, 2, 2).val()
    # the sub-assembly is turned 90 degrees about Z, so the order of placements matters
    sub = cq.Assembly(name="sub", loc=cq.Location(cq.Vector(0, 100, 0), cq.Vector(0, 0, 1), 90))
    sub.add(box, name="a", loc=cq.Location(cq.Vector(10, 0, 0)))
    sub.add(box, name="b", loc=cq.Location(cq.Vector(-10, 0, 0)))
    top = cq.Assembly(name="top").add(sub)
    path = tmp_path / "nested.step"
    top.export(str(path))
    centres = {name: shape.Center().toTuple() for name, shape in read_step(path)}
    assert set(centres) == {"a", "b"}
    assert centres["a"] == pytest.approx((0, 110, 0), abs=1e-6)
    assert centres["b"] == pytest.approx((0, 90, 0), abs=1e-6)


def test_a_shape_placed_many_times_is_written_once_and_read_back_at_every_place(tmp_path):
    """Parts that are one solid moved (the bowl's ribs) share one product in the file: its
    geometry once (one MANIFOLD_SOLID_BREP, counted in the text), one named instance per part,
    each read back where its part is, with its volume; a part of its own stays its own."""
    from build123d import Location, Solid

    proto = Solid.make_box(30, 20, 10)
    places = [(0, 0, 0), (100, 0, 0), (0, 250, 40)]
    parts = [Part(f"rib-{k}", "rib", "plywood", proto.moved(Location(p)), colour=(0.8, 0.6, 0.4))
             for k, p in enumerate(places)]
    parts.append(Part("block", "rib", "plywood", Solid.make_box(5, 5, 5).moved(Location((7, 7, 7))),
                      colour=(0.8, 0.6, 0.4)))
    path = write_step(Model("m", tuple(parts)), tmp_path / "inst.step")
    assert path.read_text().count("MANIFOLD_SOLID_BREP") == 2
    back = {name: shape for name, shape in read_step(path)}
    assert sorted(back) == sorted(p.id for p in parts)
    for k, p in enumerate(places):
        assert back[f"rib-{k}"].Center().toTuple() == pytest.approx((p[0] + 15, p[1] + 10, p[2] + 5), abs=1e-9)
        assert back[f"rib-{k}"].Volume() == pytest.approx(6000.0, rel=1e-9)
    assert back["block"].Center().toTuple() == pytest.approx((9.5, 9.5, 9.5), abs=1e-9)
