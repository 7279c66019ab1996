"""The project file: the example loads; wrong values name the field, the value and the range."""

from __future__ import annotations

from pathlib import Path

import pytest

from fabkernel.project import ProjectError, load_project, parameter_ranges, project_from_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "climber.toml"


def _base(**sections):
    data = {"motion": [{"file": "sample"}], "path": {"points": [[0, 0], [5000, 0]]}}
    data.update(sections)
    return data


def test_example_loads():
    p = load_project(EXAMPLE)
    assert p.name == "climber" and len(p.motions) == 1
    assert p.recording(p.motions[0]).name == "85_02.c3d" and p.recording(p.motions[0]).is_file()
    assert p.structure.grid_m % 2 == 0 and p.surface.margin_mm >= 1830


def test_every_range_names_its_source():
    ranges = parameter_ranges()
    assert ranges["structure.grip_diameter_mm"].min == 24 and ranges["structure.grip_diameter_mm"].max == 39
    assert ranges["surface.margin_mm"].min == 1830
    assert all(r.source and r.min <= r.max for r in ranges.values())


@pytest.mark.parametrize(
    "data,match",
    [
        (_base(structure={"grip_diameter_mm": 45}), r"grip_diameter_mm = 45 is outside 24-39 mm"),
        (_base(surface={"margin_mm": 1000}), r"margin_mm = 1000 is outside 1830-10000 mm"),
        (_base(structure={"grid_m": 7}), r"grid_m = 7 must be even"),
        (_base(structure={"grid_n": 2.5}), r"grid_n = 2.5 must be a whole number"),
        (_base(structure={"edge_radius": 30}), r"unknown field\(s\) edge_radius"),
        (_base(clean={"cutoff_hz": "six"}), r"cutoff_hz = 'six' must be a number"),
        ({"motion": [{"file": "x.c3d"}], "path": {"points": [[0, 0]]}}, r"at least 2 points"),
        ({"motion": [], "path": {"points": [[0, 0], [1, 1]]}}, r"at least one \[\[motion\]\]"),
        ({"motion": [{"file": "a.c3d", "start_s": 3, "stop_s": 1}], "path": {"points": [[0, 0], [1, 1]]}},
         r"stop_s = 1 must be after start_s = 3"),
        (_base(path={"points": [[0, 0], [1, 1]], "mode": "spin"}), r"mode = 'spin' must be one of translate, orient"),
        (_base(extras={}), r"unknown section"),
        (_base(panels={"fitting_gap_mm": 12}), r"fitting_gap_mm = 12 is outside 2-8 mm \(EN 1176-1 finger entrapment"),
        (_base(panels={"material": "plywood"}), r"material = 'plywood' must be one of hdpe_recycled_12"),
        (_base(panels={"hole_diameter_mm": 20, "edge_distance_mm": 30}), r"edge_distance_mm = 30 must be at least twice"),
        (_base(sheets={"rotation_step_deg": 7}), r"rotation_step_deg = 7 must divide 360"),
    ],
)
def test_wrong_values_are_named(data, match):
    with pytest.raises(ProjectError, match=match):
        project_from_dict(data, Path("p.toml"))


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(ProjectError, match="not found"):
        load_project(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ProjectError, match="not valid TOML"):
        load_project(bad)
