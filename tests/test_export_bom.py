"""Bill of materials: rows, columns, precision, totals, and agreement with the STEP file."""

from __future__ import annotations

import csv
import json

import pytest

from fabkernel.errors import InputError
from fabkernel.export import write_outputs
from fabkernel.export.atomic import OUTPUT_MARKER, atomic_dir, atomic_open
from fabkernel.export.bom import (
    BASE_COLUMNS,
    bom_json,
    bom_rows,
    format_quantity,
    write_bom_csv,
    write_bom_json,
    write_bom_totals_csv,
)
from fabkernel.export.step import count_solids, read_step, write_step
from fabkernel.model import Model, Part


@pytest.fixture(scope="module")
def model() -> Model:
    from build123d import Box, Cylinder, Face, Pos

    def tube(i, length):
        return Part(
            f"tube{i}",
            "tube",
            "S355",
            Pos(0, 60 * i, 0) * Cylinder(10, length).solid(),
            section="CHS20x2",
            quantities={"cut_length_mm": length + 0.04, "mass_kg": length * 0.000913, "bends": i % 2},
            colour=(0.2, 0.3, 0.8),
        )

    return Model(
        "bom",
        (
            tube(10, 812.3456),
            Part("rope1", "rope", "PP12", None, quantities={"length_mm": 5000.0, "mass_kg": 0.456}),
            tube(2, 400.0),
            Part("plate1", "node", "S235", Pos(500, 0, 0) * Box(100, 80, 8).solid(), section="PL8",
                 quantities={"mass_kg": 0.50240000001, "area_m2": 0.00800049}),
            Part("skin", "cover", "PVC", Pos(0, 0, -50) * Face.make_rect(900, 700), quantities={"area_m2": 0.63}),
            tube(1, 1000.0),
        ),
        meta={"recording": "85_02.c3d"},
    )


def test_rows_sorted_by_family_then_id_with_every_part(model):
    rows = bom_rows(model)
    assert [(r["family"], r["id"]) for r in rows] == [
        ("cover", "skin"),
        ("node", "plate1"),
        ("rope", "rope1"),
        ("tube", "tube1"),
        ("tube", "tube2"),
        ("tube", "tube10"),  # numbers in ids compare as numbers
    ]
    rope = next(r for r in rows if r["id"] == "rope1")
    assert rope["length_mm"] == 5000.0 and rope["mass_kg"] == 0.46 and rope["section"] is None


def test_precision_by_unit():
    assert format_quantity("cut_length_mm", 812.3856) == "812.4"
    assert format_quantity("mass_kg", 0.50240000001) == "0.50"
    assert format_quantity("area_m2", 0.00800049) == "0.008"
    assert format_quantity("volume_m3", 1.23456) == "1.235"
    assert format_quantity("bends", 3) == "3"
    assert format_quantity("ratio", 1 / 3) == "0.333333"
    assert format_quantity("cut_length_mm", -0.01) == "0.0"  # no "-0.0"
    with pytest.raises(InputError, match="finite"):
        format_quantity("mass_kg", float("nan"))


def test_csv_columns_union_and_blank_cells(model, tmp_path):
    path = write_bom_csv(model, tmp_path / "bom.csv")
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames
        rows = list(reader)
    assert header == list(BASE_COLUMNS) + ["area_m2", "bends", "cut_length_mm", "length_mm", "mass_kg"]
    assert len(rows) == len(model)
    by_id = {r["id"]: r for r in rows}
    assert by_id["tube10"]["cut_length_mm"] == "812.4"
    assert by_id["tube10"]["mass_kg"] == "0.74"
    assert by_id["tube10"]["bends"] == "0"
    assert by_id["skin"]["cut_length_mm"] == "" and by_id["skin"]["section"] == ""
    assert by_id["plate1"]["area_m2"] == "0.008"


def test_totals_csv(model, tmp_path):
    path = write_bom_totals_csv(model, tmp_path / "totals.csv")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["family"] for r in rows] == ["cover", "node", "rope", "tube", "ALL"]
    tube = rows[3]
    assert tube["count"] == "3" and tube["solids"] == "3"
    assert float(tube["cut_length_mm"]) == pytest.approx(812.3456 + 400 + 1000 + 3 * 0.04, abs=0.05)
    assert float(tube["mass_kg"]) == pytest.approx((812.3456 + 400 + 1000) * 0.000913, abs=0.005)
    assert rows[0]["cut_length_mm"] == "" and rows[0]["mass_kg"] == ""
    total = rows[-1]
    assert total["count"] == "6" and total["solids"] == "4"
    assert float(total["mass_kg"]) == pytest.approx(float(tube["mass_kg"]) + 0.5024 + 0.456, abs=0.01)


def test_json_solids_match_step(model, tmp_path):
    data = json.loads(write_bom_json(model, tmp_path / "bom.json").read_text(encoding="utf-8"))
    assert data["model"] == "bom" and data["meta"] == {"recording": "85_02.c3d"}
    assert data["parts"] == 6 and len(data["rows"]) == 6
    assert "section" not in data["rows"][0]  # the cover has none
    fam = {f["family"]: f for f in data["families"]}
    assert fam["tube"]["count"] == 3 and fam["rope"]["solids"] == 0
    assert fam["rope"]["mass_kg"] == 0.46 and fam["cover"]["cut_length_mm"] is None
    assert data["totals"]["count"] == 6
    step = write_step(model, tmp_path / "bom.step")
    shapes = [s for _, s in read_step(step)]
    assert data["solids"] == count_solids(shapes) == 4
    assert len(shapes) == 5  # the face is in the STEP, the rope is not


def test_quantity_key_clash_and_bad_total(tmp_path):
    clash = Model("m", (Part("a", "f", "m", quantities={"family": 1}),))
    with pytest.raises(InputError, match="a"):
        bom_rows(clash)
    text_mass = Model("m", (Part("b", "f", "m", quantities={"mass_kg": "heavy"}),))
    with pytest.raises(InputError, match="b"):
        bom_json(text_mass)
    assert not (tmp_path / "x.json").exists()


def test_atomic_open_keeps_old_file_on_error(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_open(target) as fh:
            fh.write("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_atomic_dir_replaces_whole_folder_only_on_success(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / OUTPUT_MARKER).write_text("")  # a folder an earlier build made
    (out / "stale.txt").write_text("stale")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as tmp:
            (tmp / "new.txt").write_text("new")
            raise RuntimeError("second file failed")
    assert sorted(p.name for p in out.iterdir()) == [OUTPUT_MARKER, "stale.txt"]
    with atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
        assert not (out / "new.txt").exists()  # nothing visible until the end
    assert sorted(p.name for p in out.iterdir()) == [OUTPUT_MARKER, "new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temp, old or lock files left


def test_writers_of_a_build(model, tmp_path):
    """The writers a Build names, into one folder; bom.json lists the findings as objects; a
    build whose solids were never checked is refused before anything is written."""
    from fabkernel.designs import Build, Project
    from fabkernel.designs.spec import PathSpec
    from fabkernel.findings import Finding, Severity

    project = Project(None, "t", (), PathSpec(((0.0, 0.0), (1.0, 0.0))))
    note = Finding("tube.overlap", Severity.WARNING, 12.0, 20.0, "mm", ("tube1", "tube2"), (0, 1, 2), "reroute")
    build = Build(project, model, (note,), writers=("step", "bom"), checked=frozenset(p.id for p in model))
    paths = write_outputs(build, tmp_path / "out")
    assert set(paths) == {"step", "bom_csv", "bom_totals_csv", "bom_json"}
    assert all(p.is_file() for p in paths.values())
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == sorted([OUTPUT_MARKER] + [p.name for p in paths.values()])  # the folder is marked as a build's
    data = json.loads(paths["bom_json"].read_text())
    assert data["solids"] == 4 == len([s for _, s in read_step(paths["step"]) if type(s).__name__ == "Solid"])
    assert [Finding.from_dict(f) for f in data["findings"]] == [note]
    assert data["finding_counts"] == {"info": 0, "warning": 1, "fail": 0}
    unchecked = Build(project, model, writers=("step",))
    with pytest.raises(InputError, match="never checked"):
        write_outputs(unchecked, tmp_path / "out2")
    assert not (tmp_path / "out2").exists()
    with pytest.raises(InputError, match="no writer 'ifc'"):
        write_outputs(build, tmp_path / "out3", writers=("ifc",))


def test_writers_on_the_workers_write_what_this_process_would(model, tmp_path, workers):
    """With Workers, the STEP file and the preview are written on them: the same files are
    there, the STEP file read back holds the same named solids of the same volumes and colours
    as the one written here, and an unchecked build is still refused with nothing written."""
    from fabkernel.designs import Build, Project
    from fabkernel.designs.spec import PathSpec
    from fabkernel.model import precise_volume

    if workers.n < 2:
        pytest.skip("one worker: every writer runs here")
    project = Project(None, "t", (), PathSpec(((0.0, 0.0), (1.0, 0.0))))
    build = Build(project, model, writers=("step", "bom", "preview"), checked=frozenset(p.id for p in model))
    here = write_outputs(build, tmp_path / "here", size=(320, 200))
    away = write_outputs(build, tmp_path / "away", workers=workers, size=(320, 200))
    assert list(away) == list(here)
    assert all(p.is_file() and p.stat().st_size > 0 for p in away.values())

    def solids(path):
        return {n: round(precise_volume(s), 6) for n, s in read_step(path) if type(s).__name__ == "Solid"}

    assert solids(away["step"]) == solids(here["step"]) and len(solids(here["step"])) == 4
    def colours(path):
        return sorted((n, tuple(round(c, 4) for c in col)) for n, _, col in read_step(path, with_colours=True))

    assert colours(away["step"]) == colours(here["step"])
    import matplotlib.image as mpimg

    a, b = mpimg.imread(away["preview"]), mpimg.imread(here["preview"])
    assert a.shape == b.shape and abs(a - b).max() < 0.05
    with pytest.raises(InputError, match="never checked"):
        write_outputs(Build(project, model, writers=("step", "preview")), tmp_path / "refused", workers=workers)
    assert not (tmp_path / "refused").exists()
