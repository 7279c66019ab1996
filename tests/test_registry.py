"""A design of the test's own, added through the registry alone: two bent tubes on a frame and
one welded bar between them. It is found by the name its project file gives, built, checked
and exported by the same calls the climber goes through, with no change anywhere else. The
outputs are read back and measured by other routes than the ones that made them."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from fabkernel import designs
from fabkernel.errors import InputError
from fabkernel.project import ProjectError, project_from_dict

pytestmark = pytest.mark.slow


@dataclass(frozen=True)
class FrameSpec:
    span_mm: float = 1200.0
    height_mm: float = 900.0
    tube: str = "48.3x3.2"
    bar: str = "26.9x2.5"


def _build(project, *, cache=None, workers=None, progress=None):
    """Two portal frames (up, across, down) 800 mm apart, bent on the default die, and a bar
    across the middle of their tops, saddle-cut onto both: composed from the kernel's parts."""
    from fabkernel import tables
    from fabkernel.curves import centreline_from_ips
    from fabkernel.details.bars import BarJob, make_bar
    from fabkernel.model import Model, Part
    from fabkernel.parts.tube import sweep_tube
    from fabkernel.parts.tube_index import TubeIndex

    f = project.section("frame")
    sec, bar_sec = tables.chs(f.tube), tables.chs(f.bar)
    centrelines, parts = {}, []
    for name, y in (("A", 0.0), ("B", 800.0)):
        ips = [(0, y, 0), (0, y, f.height_mm), (f.span_mm, y, f.height_mm), (f.span_mm, y, 0)]
        cl = centreline_from_ips(ips, clr=sec.clr_default, section=sec)
        centrelines[name] = cl
        parts.append(Part(f"tube-{name}", "edge_tube", tables.material("steel_chs").name, sweep_tube(cl, sec),
                          sec.name, cl.wire, {"developed_length_mm": cl.length, "bends": cl.n_bends},
                          tables.colour("edge_tube"), {"bend_table": cl.bend_table()}))
    index = TubeIndex(centrelines, {"A": sec, "B": sec})
    mid = f.span_mm / 2
    bar = SimpleNamespace(id="bar-A-B", p0=(mid, 0.0, f.height_mm), p1=(mid, 800.0, f.height_mm), rails=("A", "B"),
                          drill_points=(), length=800.0)
    (made,) = (workers or __import__("fabkernel.parallel").parallel.Workers(1)).map(
        make_bar, [BarJob(bar, bar_sec, "grid_bar")], context=index)
    parts.append(made.part)
    return designs.Build(project, Model(project.name, tuple(parts)), made.findings, extras={"centrelines": centrelines})


TWO_TUBES = designs.Design("two-tubes", _build, sections={"frame": FrameSpec}, writers=("step", "bom", "bender"),
                           uses_motion=False)


@pytest.fixture(scope="module")
def registered():
    designs.register(TWO_TUBES, replace=True)
    yield TWO_TUBES


def test_found_by_name_and_unknown_names_listed(registered):
    assert designs.design("two-tubes") is TWO_TUBES
    assert {"two-tubes", "climber", "bowl"} <= set(designs.names())
    with pytest.raises(InputError, match="no design named 'pavilion'.*bowl.*climber.*two-tubes"):
        designs.design("pavilion")
    with pytest.raises(ProjectError, match="no design named 'pavilion'"):
        project_from_dict({"design": "pavilion"})
    with pytest.raises(ProjectError, match=r"unknown section\(s\) structure"):
        project_from_dict({"design": "two-tubes", "structure": {}})
    with pytest.raises(ProjectError, match="span_mm = 'wide' must be a number"):
        project_from_dict({"design": "two-tubes", "frame": {"span_mm": "wide"}})


def test_built_checked_and_exported_through_the_registry(registered, tmp_path, workers):
    from build123d import Solid

    from fabkernel.export import read_step, write_outputs
    from fabkernel.model import precise_volume

    project = project_from_dict({"design": "two-tubes", "name": "frames", "frame": {"span_mm": 1000.0}})
    build = designs.run(project, workers=workers)
    assert build.writers == ("step", "bom", "bender")
    assert build.checked == {"tube-A", "tube-B", "bar-A-B"}  # every solid checked once, by run
    files = write_outputs(build, tmp_path / "out")
    assert {"step", "bom_json", "bender"} <= set(files)
    solids = {name: s for name, s in read_step(files["step"]) if type(s).__name__ == "Solid"}
    assert set(solids) == {"tube-A", "tube-B", "bar-A-B"}
    # the tubes against their closed form: ring area x (straights + quarter tori)
    sec = build.model.part("tube-A")
    ro, ri = 48.3 / 2, 48.3 / 2 - 3.2
    clr = 3 * 48.3
    length = (900 - clr) * 2 + (1000 - 2 * clr) + 2 * (math.pi / 2) * clr
    for name in ("tube-A", "tube-B"):
        assert precise_volume(solids[name]) == pytest.approx(math.pi * (ro**2 - ri**2) * length, rel=1e-6), name
    assert sec.quantities["bends"] == 2
    # the bar is welded between the tubes, not into them: it shares no steel with either
    bar = Solid(solids["bar-A-B"].wrapped)
    for name in ("tube-A", "tube-B"):
        common = bar.intersect(Solid(solids[name].wrapped))
        shared = sum(s.volume for s in common.solids()) if common is not None else 0.0
        assert shared <= 1e-6 * bar.volume, name
    # its saddle-cut length lies between the clear distance and the axis distance
    rows = {r["id"]: r for r in csv.DictReader(open(files["bom_csv"], newline=""))}
    assert 800 - 2 * ro < float(rows["bar-A-B"]["cut_length_mm"]) < 800
    data = json.loads(files["bom_json"].read_text())
    assert data["solids"] == 3 and data["findings"] == []
    tables = sorted(p.name for p in files["bender"].iterdir())
    assert tables == ["bender_summary.csv", "tube-A.csv", "tube-B.csv"]


def test_a_design_that_returns_no_build_is_refused(registered):
    bad = designs.Design("no-build", lambda project, **kw: None, uses_motion=False)
    designs.register(bad, replace=True)
    with pytest.raises(InputError, match="returned NoneType, not a Build"):
        designs.run(project_from_dict({"design": "no-build"}))
    with pytest.raises(InputError, match="exists already"):
        designs.register(bad)
