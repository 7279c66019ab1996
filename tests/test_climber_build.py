"""The climber end to end: `fabkernel build examples/climber.toml` writes every output, and
the outputs agree with each other and with the model (one build, many checks)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from fabkernel.cli import main
from fabkernel.errors import FabError
from fabkernel.model import precise_volume
from fabkernel.project import project_from_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "climber.toml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stage_cache(example_cache):
    return example_cache


@pytest.fixture(scope="module")
def built(example_built):
    return example_built


def test_all_outputs_written(built):
    _, out, files = built
    for name in ("model.step", "bom.csv", "bom_totals.csv", "bom.json", "preview.png", "bender/bender_summary.csv",
                 "plan.png", "elevation.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temp folders left


def test_step_matches_model_and_bom(built, example_step):
    build, out, _ = built
    model = build.model
    shapes = example_step
    solids = {name: s for name, s in shapes if type(s).__name__ == "Solid"}
    bom = json.loads((out / "bom.json").read_text())
    assert bom["solids"] == len(model.solids) == len(solids)
    assert set(solids) == {p.id for p in model.solids}
    for p in model.solids:  # footing rings included: spheres cut by the tubes they join
        assert precise_volume(solids[p.id]) == pytest.approx(precise_volume(p.shape), rel=1e-6), p.id
    with open(out / "bom.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(model)
    assert sum(1 for r in rows if r["family"] == "edge_tube") == len(model.family("edge_tube"))


def test_counts_follow_the_design_rules(built):
    build, out, _ = built
    m = build.model
    st = build.project.structure
    tubes = m.family("edge_tube")
    # 14 design curves, each one edge tube, cut into pieces no longer than the stock and spliced
    assert {p.fabrication["tube"] for p in tubes} == set(build.curves) and len(build.curves) == 14
    assert len(m.family("cap")) == 2 * len(build.curves)  # the open ends only, not the splices
    assert len(m.family("splice_sleeve")) == len(tubes) - len(build.curves) > 0
    stock = build.project.structure.stock_length_mm
    with open(out / "bender" / "bender_summary.csv", newline="") as fh:  # the shop's figures, read back
        cuts = {r["id"]: float(r["cut_length_mm"]) for r in csv.DictReader(ln for ln in fh if not ln.startswith("#"))}
    assert set(cuts) == {p.id for p in tubes} and max(cuts.values()) <= stock
    assert not build.findings_of("tube.stock_length")
    for bar in m.family("grid_bar"):  # drilled for every rope ring; a split bar's halves share them
        if "-via-" in bar.id:
            assert bar.quantities.get("hole_count", 0) <= st.grid_n
        else:
            assert bar.quantities["hole_count"] == st.grid_n
    # two grids of three bays, grid_n ropes each: hung through the holes of the bars made, or
    # listed as not hung; a rope's rings are holes of made bars, its length the polyline's
    ropes = m.family("rope")
    assert len(ropes) + len(build.findings_of("rope.not_hung")) == 2 * 3 * st.grid_n
    holes = {h for b in m.family("grid_bar") for h in b.fabrication.get("holes", ())}
    assert sum(b.quantities.get("hole_count", 0) for b in m.family("grid_bar")) == len(holes)
    for r in ropes:
        pts = np.asarray(r.fabrication["points"])
        assert {tuple(p) for p in pts} <= holes and r.quantities["rope_rings"] == len(pts) >= 2, r.id
        assert r.quantities["length_mm"] == pytest.approx(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum(), rel=1e-12)
    plates = m.family("footing_plate")
    # one footing per division of the path, and one more under each piece of steel the bars
    # leave standing on nothing: every solid reaches the ground
    assert build.project.footings.count <= len(plates) <= build.project.footings.count + len(build.centrelines)
    assert not build.findings_of("structure.load_path")
    assert len(m.family("footing_ring")) == len(plates) == len(m.family("footing_post"))
    lo, hi = (float(x) for x in m.meta["footing_height_range_mm"].split("-"))
    for post in m.family("footing_post"):
        assert lo <= post.quantities["height_mm"] <= hi
    # every bar planned is made whole, split at a tube it would cross into two halves (each
    # made or left out), or left out with a finding of the rule it breaks, by its planned id
    planned = 2 * 3 * (st.grid_m - 1) + 2 * 3 * (st.support_divisions - 1)
    bars = m.family("grid_bar") + m.family("vertical_bar")
    made = len(bars)
    left_out = [f for f in build.findings if f.rule in ("bar.passage", "bar.min_angle", "bar.min_clear", "bar.not_made", "bar.crowded")]
    split = [f.parts[0] for f in build.findings_of("bar.split")]
    halves = {h for f in build.findings_of("bar.split") for h in f.parts[1:3]}
    assert all(h.startswith(f.parts[0] + "-via-") for f in build.findings_of("bar.split") for h in f.parts[1:3])
    ids = [b.id for b in bars] + [f.parts[0] for f in left_out]
    assert len(ids) == len(set(ids))  # nothing made and left out, nothing twice
    assert {i for i in ids if "-via-" in i} == halves  # both halves of every split bar accounted for
    whole = {i for i in ids if "-via-" not in i}
    assert not whole & set(split) and len(whole) + len(split) == planned == m.meta["planned_bars"]
    assert m.meta["omitted_bars"] == planned - len({i.split("-via-")[0] for i in (b.id for b in bars)})
    for f in left_out:
        assert f.severity.value == "warning" and f.location is not None
        if f.rule == "bar.passage":  # the bar's axis comes closer to another tube than the radii
            assert f.parts[1].startswith("tube-") and f.measured < f.limit
        elif f.rule == "bar.min_angle":
            assert f.measured < f.limit == 25.0
        elif f.rule == "bar.min_clear":
            assert f.measured < f.limit == 2.0
    # a welder's bars: at least 90 % of those planned are made (whole, or as split halves), and
    # both grids and both sides keep bars
    assert planned - m.meta["omitted_bars"] >= 0.9 * planned
    for prefix in ("grid-lower", "grid-upper", "support-lower", "support-upper"):
        assert any(p.id.startswith(prefix) for p in m.family("grid_bar") + m.family("vertical_bar")), prefix


def test_flat_rungs_are_slid_onto_steeper_ends_not_dropped(built):
    """Every bar whose ends were slid (bar.ends_slid) is made, within the window, and meets both
    of its tubes at bar.min_angle or more, measured from its solid's axis against the bent
    centrelines; the ropes run through its holes where they were moved to."""
    from fabkernel import tables

    build, _, _ = built
    m = build.model
    slid = build.findings_of("bar.ends_slid")
    window, least = tables.rule_limit("bar.ends_slid"), tables.rule_limit("bar.min_angle")
    bars = {p.id: p for p in m.family("grid_bar") + m.family("vertical_bar")}
    rings = {tuple(q) for r in m.family("rope") for q in r.fabrication["points"]}
    for f in slid:
        assert f.parts[0] in bars and 0 < f.measured <= f.limit == window, f.parts[0]
        bar = bars[f.parts[0]]
        a, b = (np.asarray(q, float) for q in bar.fabrication["axis"])
        u = (b - a) / np.linalg.norm(b - a)
        for end, tube in zip((a, b), bar.id.split("-")[2:4]):
            axis = build.centrelines[tube].sample()
            k = int(np.argmin(np.linalg.norm(axis - end, axis=1)))
            t = axis[min(k + 1, len(axis) - 1)] - axis[max(k - 1, 0)]
            angle = np.degrees(np.arccos(abs(float(u @ t)) / np.linalg.norm(t)))
            assert angle >= least - 0.05, (bar.id, tube, angle)
        if bar.family == "grid_bar":  # drilled: the ropes pass where its holes went
            holes = {tuple(h) for h in bar.fabrication["holes"]}
            assert len(bar.fabrication["planned_holes"]) == len(holes) > 0 and holes & rings, bar.id


def test_sections_follow_the_ratio_table(built):
    build, _, _ = built
    sizes = build.extras["sizes"]
    assert sizes.edge_lower.od == 76.1 and sizes.edge_upper.od == 42.4  # 2 x 40 and 2 x 20 snapped
    for bar in build.model.family("grid_bar"):
        od = float(bar.section.split("x")[0])
        assert 24.0 <= od <= 39.0  # hand-gripping range


def test_tubes_follow_their_design_curves(built):
    build, _, _ = built
    tol = build.project.curves.bend_tol_mm
    moved = {f.parts[0].removeprefix("tube-"): f.measured for f in build.findings_of("tube.moved")}
    for name, cl in build.centrelines.items():
        # within the bending tolerance, plus what the crossings moved it (reported per tube)
        assert cl.deviation.max <= tol + moved.get(name, 0.0) + 1e-9, name
        design = build.curves[name].sample(2000)
        from scipy.spatial import cKDTree

        d, _ = cKDTree(cl.sample(5.0)).query(design)
        assert d.max() <= tol + moved.get(name, 0.0) + 5.0  # sampled at 5 mm: chord error below that


def test_bars_end_on_their_tubes_and_enter_none(built, example_shared):
    """Every bar ends on the outside of both tubes it joins (thesis 4.2.4: welded on the main
    structure) and shares no volume with any tube: not its own (the bars are cut with short
    pieces of the tubes' envelopes; here they meet the whole bent tubes, read back from the
    STEP file and intersected by OCC), and not a third one it would run through (such bars are
    left out and listed)."""
    from fabkernel.curves import dist_to_polyline
    from fabkernel.parts import section_of

    build, _, _ = built
    tubes = {p.id: p for p in build.model.parts if p.family == "edge_tube"}
    bars = build.model.family("grid_bar") + build.model.family("vertical_bar")
    assert bars

    for bar in bars:
        own = [j.b for j in build.model.joints if j.a == bar.id]  # the pieces it is welded to
        # one piece of each of its two tubes, or both pieces where it lands on a splice (and says so)
        spliced = {p for f in build.findings_of("bar.on_splice") if f.parts[0] == bar.id for p in f.parts[1:]}
        assert len(own) == 2 + (len(spliced) > 0) and all(n in tubes for n in own), bar.id
        assert len({tubes[n].fabrication["tube"] for n in own}) == 2, bar.id
        assert {tubes[n].fabrication["tube"] for n in own} <= {n for n in bar.id.split("-") if n in build.curves}
        corners = np.array([tuple(v.center()) for v in bar.shape.vertices()])
        for name in own:  # the cut ends lie on the tube's outer surface
            cl = build.centrelines[tubes[name].fabrication["tube"]]
            radius = section_of(tubes[name].section, name).radius
            gap = np.abs(dist_to_polyline(corners, cl.sample()) - radius).min()
            assert gap < 0.05, (bar.id, name, gap)
        for name in tubes:
            shared = example_shared.get((bar.id, name), example_shared.get((name, bar.id), 0.0))
            assert shared <= 1e-6 * bar.shape.volume, (bar.id, name, shared)


def test_no_edge_tubes_run_through_each_other(built):
    """The example's crossings are all resolved: no tube overlap is reported, the model counts
    none, and every pair of edge tubes (but a node's own) keeps its axes at least the sum of
    the radii apart (what the check reports on constructed tubes: tests/test_checks.py)."""
    build, _, _ = built
    assert not build.findings_of("tube.overlap")
    assert build.model.meta["tube_overlaps"] == 0
    welded = {frozenset(p.removeprefix("tube-") for p in f.parts) for f in build.findings_of("crossing.joined")}
    # pairs never reported: their sampled axes stay at least the sum of the radii apart
    from scipy.spatial import cKDTree

    names = sorted(build.centrelines)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if frozenset((a, b)) in welded:
                continue
            ra = build.pieces[a][1][0].od / 2
            rb = build.pieces[b][1][0].od / 2
            d, _ = cKDTree(build.centrelines[a].sample(2.0)).query(build.centrelines[b].sample(2.0))
            assert d.min() >= ra + rb - 2.0, (a, b, d.min())


def test_bender_tables_round_trip(built):
    build, out, _ = built
    for part in build.model.family("edge_tube"):
        table = part.fabrication["bend_table"]
        assert np.allclose(table.to_ips(), part.fabrication["centreline"].ips, atol=1e-6)
        with open(out / "bender" / f"{part.id}.csv") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
        assert len(rows) == 1 + part.quantities["bends"] + 1  # header, bends, final straight


def test_preview_is_a_picture(built):
    import matplotlib.image as mpimg

    _, out, _ = built
    img = mpimg.imread(out / "preview.png")
    assert img.shape[:2] == (1000, 1600) and img[..., :3].std() > 0.02
    for name in ("plan.png", "elevation.png"):  # drawn, not blank: steel, footings and marks on a light ground
        img = mpimg.imread(out / name)[..., :3]
        assert img.mean() > 0.8 and (img.sum(axis=-1) < 1.5).mean() > 0.005, name


def test_a_rebuild_is_the_build(built, stage_cache, workers):
    """After the edge radius changes, the rebuild reuses the motion and curve stages and the
    unchanged tubes, and makes exactly the parts a fresh build of the changed project makes:
    no part depends on what was built before."""
    import dataclasses

    from fabkernel.designs import run

    build, _, _ = built
    project = build.project
    # (a short nesting search: both builds nest alike, and this test does not measure the sheets)
    changed = project.replace(structure=dataclasses.replace(project.structure, edge_radius_mm=35.0),
                              sheets=dataclasses.replace(project.sheets, search_iterations=3))
    warm = run(changed, cache=stage_cache, workers=workers)
    assert warm.curves is build.curves and warm.motion is build.motion  # reused, not refitted
    cold = run(changed, workers=workers)
    assert warm.curves is not cold.curves
    # the change reaches the tubes: the upper edges take a smaller section, the lower keep theirs
    before = {p.id: p.section for p in build.model.parts if p.family == "edge_tube"}
    after = {p.id: p.section for p in warm.model.parts if p.family == "edge_tube"}
    assert any(before[k] != after[k] for k in after) and any(before[k] == after[k] for k in after)
    assert [p.id for p in warm.model.parts] == [p.id for p in cold.model.parts]
    assert warm.findings == cold.findings
    for a, b in zip(warm.model.parts, cold.model.parts):
        assert (a.family, a.section) == (b.family, b.section), a.id
        assert set(a.quantities) == set(b.quantities), a.id
        for k, v in a.quantities.items():
            if isinstance(v, float):
                assert v == pytest.approx(b.quantities[k], rel=1e-9, abs=1e-9), (a.id, k)
            elif isinstance(v, (int, str)):
                assert v == b.quantities[k], (a.id, k)
        if a.shape is not None:
            assert precise_volume(a.shape) == pytest.approx(precise_volume(b.shape), rel=1e-9), a.id
    for name, cl in warm.centrelines.items():
        assert np.array_equal(cl.ips, cold.centrelines[name].ips) and cl.clr == cold.centrelines[name].clr, name


def test_bars_and_panels_are_kept_when_their_tubes_are(built, stage_cache, workers):
    """A rebuild after a change that leaves the tubes as they were (the sheets' margin) keeps
    the bars cut for them and the solids of the panels laid out as before: the same objects,
    not cut or made again."""
    import dataclasses

    from fabkernel.designs import run

    build, _, _ = built
    project = build.project
    sheets = project.section("sheets")
    changed = project.replace(sheets=dataclasses.replace(sheets, margin_mm=sheets.margin_mm + 1.0))
    warm = run(changed, cache=stage_cache, workers=workers)
    families = ("grid_bar", "vertical_bar")
    before = {p.id: p for f in families for p in build.model.family(f)}
    after = {p.id: p for f in families for p in warm.model.family(f)}
    assert before and after.keys() == before.keys()
    assert all(after[k] is before[k] for k in before)  # kept, not cut again
    panels_before = {p.id: p for p in build.model.family("panel")}
    same = 0
    for p in warm.model.family("panel"):
        q = panels_before.get(p.id)
        a, b = p.fabrication["panel"], q.fabrication["panel"] if q is not None else None
        if b is not None and np.array_equal(a.outline, b.outline) and np.array_equal(a.holes, b.holes):
            assert p.shape is q.shape, p.id  # the same flat pattern on the same strip: its solid kept
            same += 1
    assert same >= 0.8 * len(panels_before), (same, len(panels_before))


def test_a_panel_solid_is_made_again_when_its_pattern_changes():
    """The key a panel's solid is kept under changes with its outline, its holes, its sheet and
    its strip, and with nothing else a rebuild may keep."""
    import dataclasses

    from fabkernel.designs.panels import solid_key

    @dataclasses.dataclass(frozen=True)
    class P:  # the fields of a Panel that its solid is made from
        id: str = "panel-LHEE-RHEE-1"
        rulings: tuple = (3, 40)
        hole_diameter_mm: float = 11.0
        tube_radii: tuple = (21.3, 21.3)
        outline: np.ndarray = dataclasses.field(default_factory=lambda: np.array([[0.0, 0.0], [900.0, 0.0], [900.0, 400.0]]))
        holes: np.ndarray = dataclasses.field(default_factory=lambda: np.array([[50.0, 20.0]]))
        cuts: tuple = ()

    p = P()
    k = solid_key(p, 12.0, "strip-a-b")
    assert solid_key(P(), 12.0, "strip-a-b") == k
    moved = p.outline.copy()
    moved[1, 0] += 0.001
    for other in (solid_key(dataclasses.replace(p, outline=moved), 12.0, "strip-a-b"),
                  solid_key(dataclasses.replace(p, holes=p.holes + 1.0), 12.0, "strip-a-b"),
                  solid_key(dataclasses.replace(p, cuts=(p.outline * 0.1,)), 12.0, "strip-a-b"),
                  solid_key(p, 10.0, "strip-a-b"), solid_key(p, 12.0, "strip-a-c")):
        assert other != k


def test_bad_project_leaves_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text().replace('file = "sample"', 'file = "missing.c3d"'))
    out = tmp_path / "out"
    assert main(["build", str(bad), "-o", str(out), "-q"]) == 2
    assert not out.exists()
    with pytest.raises(FabError, match="unknown marker|not a marker"):
        project = project_from_dict({"motion": [{"file": "sample", "labels": {"Male:LHEE": "NOSE"}}],
                                     "path": {"points": [[0, 0], [5000, 0]]}})
        from fabkernel.designs import run

        run(project)


def test_a_bar_through_a_third_tube_is_refused_with_the_place():
    """The passage check on constructed tubes: a straight bar between two parallel tubes runs
    inside each for the sum of the radii from its ends (the reach its cutting piece covers);
    a third tube across its middle is steel it would pass through."""
    from types import SimpleNamespace

    from fabkernel.details.bars import bar_passage
    from fabkernel.findings import Finding
    from fabkernel.tables import figure

    step = figure("bar_axis_step_mm")

    x = np.linspace(0.0, 1000.0, 501)
    line = lambda y, z=0.0: np.c_[x, np.full_like(x, y), np.full_like(x, z)]  # noqa: E731
    rails = {"A": line(0.0), "B": line(800.0)}
    radii = {"A": 38.05, "B": 21.2}
    bar = SimpleNamespace(id="bar-1", rails=("A", "B"), p0=(500.0, 0.0, 0.0), p1=(500.0, 800.0, 0.0))
    reach = bar_passage(bar, 13.45, rails, radii)
    for got, r in zip(reach, (radii["A"], radii["B"])):
        assert 2 * (r + 13.45) <= got <= 2 * (r + 13.45) + step
    # a tube along z through (500, 400) crosses the bar's middle
    rails["C"] = np.c_[np.full_like(x, 500.0), np.full_like(x, 400.0), x - 500.0]
    radii["C"] = 21.2
    why = bar_passage(bar, 13.45, rails, radii)
    assert isinstance(why, Finding) and why.rule == "bar.passage" and why.parts == ("bar-1", "tube-C")
    # the closest approach: the bar's axis runs through tube C's axis at (500, 400, 0)
    assert why.measured == pytest.approx(0.0, abs=1e-6) and why.limit == pytest.approx(21.2 + 13.45)
    assert why.location == pytest.approx((500.0, 400.0, 0.0), abs=step)
    # one beside it, clear of the bar's surface, is no obstacle
    rails["C"][:, 0] += 13.45 + 21.2 + 1.0
    assert not isinstance(bar_passage(bar, 13.45, rails, radii), Finding)


#: Shop tolerances of a quantity, by the unit its name ends in: what a fabricator measures,
#: far above what two machines' float kernels or two releases of a dependency move.
SHOP_TOLERANCE = {"_mm": {"abs": 0.01}, "_m": {"abs": 1e-5}, "_kg": {"abs": 1e-3}, "_deg": {"abs": 0.01},
                  "_m2": {"rel": 1e-4}, "_m3": {"rel": 1e-4}}
#: A solid's volume is held as its area is: to 0.01 %.
SHOP_VOLUME_REL = 1e-4
#: A radius of curvature (a sheet's tightest bend, metres long) is a second derivative, not a
#: length a shop cuts: held to 0.01 mm per metre (two float kernels move a 1.6 m one 0.013 mm).
SHOP_RADIUS_REL = 1e-5


def _at_shop_tolerance(key: str, value):
    """What a stored quantity must equal: counts, names and flags exactly, measures at the
    shop tolerance of their unit."""
    if not isinstance(value, float):
        return value
    if "radius" in key and key.endswith("_mm"):
        return pytest.approx(value, rel=SHOP_RADIUS_REL, abs=0.01)
    for unit, tol in SHOP_TOLERANCE.items():
        if key.endswith(unit):
            return pytest.approx(value, **tol)
    raise AssertionError(f"quantity {key!r} has no unit the summary knows a shop tolerance for")


def example_summary(build) -> dict:
    """The invariants of the example's build: ids in order, families, sections, materials,
    quantities and volumes per part, every joint, the bars left out and the tube overlaps."""
    return {
        "parts": [{"id": p.id, "family": p.family, "section": p.section, "material": p.material,
                   "quantities": dict(p.quantities),
                   "volume_mm3": precise_volume(p.shape) if p.shape is not None and p.is_solid else None}
                  for p in build.model.parts],
        "joints": [[j.a, j.b, j.kind] for j in build.model.joints],
        "omitted_bars": build.model.meta["omitted_bars"],
        "tube_overlaps": len(build.findings_of("tube.overlap")),
    }


def test_the_example_builds_the_parts_it_built_before(built):
    """The example builds the parts stored in ``tests/data/climber_summary.json``
    (``python tests/store_climber_summary.py`` stores them when the example changes on
    purpose): ids in the same order, families, sections, materials and joints exactly,
    counts exactly, quantities and volumes at shop tolerance (0.01 mm, 1 g, 0.01 % of an area
    or a volume, 0.01 deg), so that no float kernel of a machine or release of a dependency
    moves it, while any change a shop would see does."""
    build, _, _ = built
    ref = json.loads((Path(__file__).parent / "data" / "climber_summary.json").read_text())
    got = example_summary(build)
    assert [p["id"] for p in got["parts"]] == [r["id"] for r in ref["parts"]]
    for p, r in zip(got["parts"], ref["parts"]):
        assert (p["family"], p["section"], p["material"]) == (r["family"], r["section"], r["material"]), p["id"]
        assert set(p["quantities"]) == set(r["quantities"]), p["id"]
        for k, v in r["quantities"].items():
            assert p["quantities"][k] == _at_shop_tolerance(k, v), (p["id"], k)
        if r["volume_mm3"] is None:
            assert p["volume_mm3"] is None, p["id"]
        else:
            assert p["volume_mm3"] == pytest.approx(r["volume_mm3"], rel=SHOP_VOLUME_REL), p["id"]
    assert got["joints"] == ref["joints"]
    assert got["omitted_bars"] == ref["omitted_bars"]
    assert got["tube_overlaps"] == ref["tube_overlaps"]


def test_shop_tolerances_see_what_a_shop_would():
    """The summary's tolerances are tight enough to fail on a change a shop would see: a
    tenth of a millimetre, 2 g, 0.02 % of an area; and loose enough for a rounding."""
    assert 1000.0 == _at_shop_tolerance("length_mm", 1000.0 + 1e-6)
    assert 1000.0 != _at_shop_tolerance("length_mm", 1000.1)
    assert 12.345 != _at_shop_tolerance("mass_kg", 12.347)
    assert 2.0 != _at_shop_tolerance("area_m2", 2.0 * (1 + 2e-4))
    assert 2.0 == _at_shop_tolerance("area_m2", 2.0 * (1 + 6e-5))
    assert 3 == _at_shop_tolerance("bends", 3) and 3 != _at_shop_tolerance("bends", 4)
    assert 1640.0 == _at_shop_tolerance("min_bend_radius_mm", 1640.013)
    assert 1640.0 != _at_shop_tolerance("min_bend_radius_mm", 1640.05)
    with pytest.raises(AssertionError, match="no unit"):
        _at_shop_tolerance("mystery", 1.0)


def test_every_joint_is_a_contact_in_the_step_file(built, example_solids, workers):
    """The Model's joints, measured on the solids read back from the STEP file: welded parts
    touch (OCC's distance between them under 0.05 mm), a post slides in its sleeve with the
    sliding clearance of the footing table (0.9-6 mm), plates stand on the base of the surfacing,
    a panel stands off its tube by no more than the fitting gap (its fins bridge it)."""
    from _solids import distances
    from fabkernel.model import GROUND

    build, out, _ = built
    solids = example_solids
    joints = build.model.joints
    assert {j.kind for j in joints} == {"weld", "slide", "bears", "bolt"}
    gap = build.project.section("panels").fitting_gap_mm
    bars = {p.id for p in build.model.family("grid_bar") + build.model.family("vertical_bar")}
    assert {j.a for j in joints if j.a in bars} == bars  # every bar made is welded at both ends
    spliced = {f.parts[0] for f in build.findings_of("bar.on_splice")}
    assert all(sum(j.a == b for j in joints) == 2 + (b in spliced) for b in bars)
    surf = build.project.surface
    base = -(surf.ewf_mm + surf.geotextile_mm + surf.gravel_mm)
    # OCC's distance between the faces that come within reach of each other (farther than
    # each bound below, the distance is infinite and fails it), measured on the workers
    between = [j for j in joints if j.b != GROUND]
    reach = [max(build.model.part(j.a).fabrication["panel"].edge_gaps) + 2.0 if j.kind == "bolt" else 10.0
             for j in between]
    measured = dict(zip(map(id, between), distances([(j.a, j.b, r) for j, r in zip(between, reach)], solids, workers)))
    for j in joints:
        if j.b == GROUND:
            assert solids[j.a].solid.bounding_box().min.Z == pytest.approx(base, abs=1e-3), j
            continue
        value = measured[id(j)]
        sleeve = build.model.part(j.a) if j.a.startswith("splice-") else None
        if sleeve is not None:  # plug welds bridge the sleeve's play in the bore
            assert value <= sleeve.quantities["play_mm"] / 2 + 0.01, (j, value)
        elif j.kind == "weld":
            assert value < 0.05, (j, value)
        elif j.kind == "bolt":  # a panel on the fins of its tube: clear of it, within its edge's standoff
            standoff = max(build.model.part(j.a).fabrication["panel"].edge_gaps)
            assert standoff >= gap - 1e-9
            assert 1.0 <= value <= standoff + 1.0, (j, value, standoff)
        else:
            assert 0.9 / 2 - 1e-6 <= value <= 6.0, (j, value)


def test_nothing_but_the_footings_goes_into_the_surfacing(built, example_step):
    """Measured on the STEP file by OCC's distance to the surfacing's top plane (z = 0), not by
    the build's own check: every tube and bar keeps the clearance above it, every other part
    but the footings stays above it, and every footing's sleeve top stands out of the fill."""
    from build123d import Face, Plane
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape

    build, out, _ = built
    clearance = build.project.surface.tube_clearance_mm
    assert build.model.meta["lift_mm"] > 0 and len(build.findings_of("ground.lift")) == 1
    assert not build.findings_of("ground.below_surface") and not build.findings_of("tube.ground_clearance")
    assert not build.findings_of("footing.adjustable")
    families = {p.id: p.family for p in build.model.parts}
    top = Face.make_rect(40000, 40000, Plane(origin=(4500, 500, 0)))
    from build123d import Solid

    for name, s in example_step:
        if type(s).__name__ != "Solid":
            continue
        s = Solid(s.wrapped)
        fam = families[name]
        if fam.startswith("footing_"):
            if fam == "footing_sleeve":
                assert s.bounding_box().max.Z >= 50.0 - 1e-6, name  # the clamp out of the fill
            continue
        d = BRepExtrema_DistShapeShape(s.wrapped, top.wrapped)
        assert d.IsDone() and d.Value() > 0, name  # no contact, no crossing
        low = min(d.PointOnShape1(i).Z() for i in range(1, d.NbSolution() + 1))
        assert low > 0, name
        if fam in ("edge_tube", "grid_bar", "vertical_bar"):
            assert d.Value() >= clearance - 1e-6, (name, d.Value())


def test_a_flat_rung_slides_its_ends_until_it_meets_both_rails_steeply_enough():
    """steeper_ends on two parallel straight rails 800 mm apart: a rung leaning 24.0 deg onto
    them (under bar.min_angle, 25 deg) needs its ends 84.4 mm closer along x; on a 10 mm step
    the least larger slide is 50 mm. The rung stays on its rails, its drill points keep their
    fractions along it, and a rung needing more than the window is refused."""
    import dataclasses
    from types import SimpleNamespace

    from fabkernel.details.bars import bar_ends, steeper_ends

    @dataclasses.dataclass(frozen=True)
    class Rung:
        id: str
        p0: tuple
        p1: tuple
        rails: tuple
        drill_points: tuple

    x = np.linspace(-3000.0, 6000.0, 4501)
    axes = {"A": np.c_[x, np.zeros_like(x), np.zeros_like(x)], "B": np.c_[x, np.full_like(x, 800.0), np.zeros_like(x)]}
    index = SimpleNamespace(axes=axes, sections={"A": SimpleNamespace(od=76.1), "B": SimpleNamespace(od=42.4)},
                            tangent=lambda name, p: np.array([1.0, 0.0, 0.0]))
    p0, p1 = np.array([500.0, 0.0, 0.0]), np.array([2300.0, 800.0, 0.0])
    drills = tuple(tuple(map(float, p0 + f * (p1 - p0))) for f in (0.25, 0.5, 0.75))
    lean = lambda a, b: np.degrees(np.arctan2(abs(b[1] - a[1]), abs(b[0] - a[0])))  # noqa: E731
    assert lean(p0, p1) < 25.0
    moved, (s0, s1) = steeper_ends(Rung("b", tuple(p0), tuple(p1), ("A", "B"), drills), index, 25.0, 200.0)
    q0, q1 = np.array(moved.p0), np.array(moved.p1)
    assert lean(q0, q1) >= 25.0
    assert q0[1] == pytest.approx(0.0) and q1[1] == pytest.approx(800.0)  # still on the rails
    assert max(abs(s0), abs(s1)) == pytest.approx(50.0)
    assert abs(s0) + abs(s1) >= 1800.0 - 800.0 / np.tan(np.radians(25.0))
    assert q0[0] - p0[0] == pytest.approx(s0) and q1[0] - p1[0] == pytest.approx(s1)
    for f, d in zip((0.25, 0.5, 0.75), moved.drill_points):
        assert np.asarray(d) == pytest.approx(q0 + f * (q1 - q0))
    far = Rung("c", tuple(p0), (4000.0, 800.0, 0.0), ("A", "B"), ())
    assert steeper_ends(far, index, 25.0, 200.0) is None
    # what the panels keep clear of is where the bar will be welded: slid, or as planned
    assert bar_ends(Rung("b", tuple(p0), tuple(p1), ("A", "B"), drills), index) == (moved.p0, moved.p1)
    steep = Rung("d", tuple(p0), (1500.0, 800.0, 0.0), ("A", "B"), ())
    assert bar_ends(steep, index) == (steep.p0, steep.p1) and bar_ends(far, index) == (far.p0, far.p1)
