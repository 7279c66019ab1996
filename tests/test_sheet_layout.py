"""The example's sheet layout: the nester's seeds searched on the workers choose the layout the
seeds give in turn, and a rebuild whose flat parts came out the same keeps its layout."""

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


def test_seeds_on_the_workers_give_the_layout_of_the_seeds_in_turn(example_built, workers):
    """The example's panels with a short search (3 iterations, so that no seed need reach the
    fewest sheets and all three are searched): the same placements with and without workers,
    and every layout passes the independent shapely check."""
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
