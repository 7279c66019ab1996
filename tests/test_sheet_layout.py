"""The example's sheet layout: fewer sheets than a packing of the parts' boxes, the nester's
seeds searched on the workers choose the layout the seeds give in turn, and a rebuild whose
flat parts came out the same keeps its layout."""

from __future__ import annotations

import dataclasses

import pytest

from fabkernel.drawings import nest as nest_module
from fabkernel.drawings import sheets
from fabkernel.drawings.flat import flat_parts

pytestmark = pytest.mark.slow


def _placements(layout):
    return sorted((p.part_id, p.sheet, round(p.rotation_deg, 9), round(p.dx, 9), round(p.dy, 9))
                  for p in layout.placements)


def test_the_example_is_cut_from_fewer_sheets_than_its_boxes_would_need(example_built):
    """The sheets the example's build wrote (DXF files read back with ezdxf, the parts' outlines
    measured with shapely) are fewer than rectpack needs for the parts' boxes, and hold every
    flat part's area."""
    import ezdxf
    from ezdxf import path as dxf_path
    from shapely.geometry import Polygon

    build, out, _ = example_built
    parts = flat_parts(build.model)
    boxes = nest_module.rectpack_layout(parts, build.project.section("sheets"))
    files = sorted((out / "dxf").glob("sheet-*.dxf"))
    assert 0 < len(files) < boxes.sheet_count
    area = 0.0
    for f in files:
        for e in ezdxf.readfile(f).modelspace().query('LWPOLYLINE[layer=="CUT_OUTER"]'):
            area += Polygon([(v.x, v.y) for v in dxf_path.make_path(e).flattening(0.05)]).area
    assert area == pytest.approx(sum(p.outline.area for p in parts), rel=1e-3)


def test_seeds_on_the_workers_give_the_layout_of_the_seeds_in_turn(example_built, workers):
    """The example's panels with a short search (3 orders a sheet; its parts' area never fills
    the fewest sheets it would allow, so all three seeds are searched): the same placements
    with and without workers, and every layout passes the independent shapely check."""
    build, _, _ = example_built
    parts = flat_parts(build.model)
    rules = dataclasses.replace(build.project.section("sheets"), search_iterations=3)
    alone = nest_module.nest(parts, rules)
    shared = nest_module.nest(parts, rules, workers=workers)
    assert _placements(shared) == _placements(alone)
    assert shared.sheet_count == alone.sheet_count and not nest_module.verify(shared)


def test_a_rebuild_with_the_same_flat_parts_keeps_its_layout(example_built, example_cache, monkeypatch):
    """Another Build of the same Model (what a rebuild that left the panels alone gives) finds
    the example's layout in the cache without nesting; other sheet rules are nested anew."""
    build, _, _ = example_built
    before = sheets.sheet_layout(build, cache=example_cache)
    again = dataclasses.replace(build)
    assert again is not build and again not in sheets._LAYOUTS

    def refuse(*args, **kwargs):
        raise AssertionError("nested again")

    monkeypatch.setattr(sheets, "nest", refuse)
    kept = sheets.sheet_layout(again, cache=example_cache)
    assert [(m, layout) for m, layout in kept] == [(m, layout) for m, layout in before]
    assert all(a is b for (_, a), (_, b) in zip(kept, before))
    wider = build.project.replace(sheets=dataclasses.replace(build.project.section("sheets"),
                                                             margin_mm=build.project.section("sheets").margin_mm + 5.0))
    with pytest.raises(AssertionError, match="nested again"):
        sheets.sheet_layout(dataclasses.replace(build, project=wider), cache=example_cache)
