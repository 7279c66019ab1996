"""Flat parts, nesting and DXF cut sheets on parts whose answer is known in closed form, each
read back or measured by another route than the one that made it (shapely, ezdxf)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.drawings.dxf import LAYERS, part_document, sheet_document, write_dxf
from fabkernel.drawings.flat import ARC_TOL_MM, Contour, FlatPart, fit_contour
from fabkernel.drawings.nest import Layout, Placement, SheetRules, nest, rectpack_layout, verify
from fabkernel.errors import GeometryError, InputError


def _rounded_rect(w: float, h: float, r: float, per_quarter: int = 40) -> np.ndarray:
    pts = []
    for cx, cy, a0 in ((w - r, r, -90), (w - r, h - r, 0), (r, h - r, 90), (r, r, 180)):
        for t in np.linspace(a0, a0 + 90, per_quarter):
            pts.append((cx + r * math.cos(math.radians(t)), cy + r * math.sin(math.radians(t))))
    return np.asarray(pts)


def _part(pid: str, w: float, h: float, r: float = 40.0, holes=()) -> FlatPart:
    outline = fit_contour(_rounded_rect(w, h, r))
    return FlatPart(pid, pid, "hdpe_recycled_12", 12.0, outline, (), tuple(holes), pid, (w / 2, h / 2), 20.0)


def test_arcs_stay_arcs_within_the_tolerance():
    """A rounded rectangle sampled as 160 points fits as 4 arcs and 4 lines (a span may split
    at the start), within ARC_TOL_MM of the true outline, and its area from the bulges is the
    closed form w h - (4 - pi) r^2 to the sampling's own error."""
    from shapely.geometry import LineString, Polygon

    w, h, r = 800.0, 300.0, 40.0
    dense = _rounded_rect(w, h, r, 400)
    c = fit_contour(_rounded_rect(w, h, r))
    assert c.spans <= 9 and int(np.sum(np.abs(c.bulges) > 1e-9)) >= 4
    assert c.area > 0 and c.area == pytest.approx(w * h - (4 - math.pi) * r * r, rel=1e-5)
    assert LineString(np.vstack([c.sampled(0.001), c.sampled(0.001)[:1]])).hausdorff_distance(
        LineString(np.vstack([dense, dense[:1]]))) <= ARC_TOL_MM
    assert c.reversed().area == pytest.approx(-c.area, rel=1e-12)
    assert c.length == pytest.approx(2 * (w + h) - (8 - 2 * math.pi) * r, rel=1e-5)
    assert Polygon(c.sampled(0.0005)).area == pytest.approx(c.area, rel=1e-6)


def test_a_dxf_part_reads_back_in_millimetres_with_its_layers(tmp_path):
    """R2010, $INSUNITS 4 and $MEASUREMENT 1, no audit errors or fixes, one closed
    counter-clockwise LWPOLYLINE with bulges, holes as circles, the id as text once; the area
    measured by ezdxf's own path flattening equals the closed form."""
    import ezdxf
    from ezdxf import recover
    from ezdxf.path import make_path
    from shapely.geometry import Polygon

    holes = [(100.0 + 150 * k, 60.0, 11.0) for k in range(4)]
    p = _part("panel-T-01", 800.0, 300.0, holes=holes)
    path = write_dxf(part_document(p), tmp_path / "p.dxf")
    doc, auditor = recover.readfile(path)
    assert not auditor.has_errors and not auditor.has_fixes
    assert doc.dxfversion == "AC1024" and doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
    assert {layer.dxf.name for layer in doc.layers} >= set(LAYERS)
    assert len({doc.layers.get(n).dxf.color for n in LAYERS}) == len(LAYERS)
    msp = doc.modelspace()
    kinds = {e.dxftype() for e in msp}
    assert kinds <= {"LWPOLYLINE", "CIRCLE", "TEXT", "LINE"}
    (outer,) = msp.query('LWPOLYLINE[layer=="CUT_OUTER"]')
    assert outer.closed and any(abs(b[0]) > 0 for b in outer.get_points("b"))
    ring = np.asarray([(v.x, v.y) for v in make_path(outer).flattening(0.001)])
    poly = Polygon(ring)
    signed = 0.5 * float(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))
    assert signed > 0  # counter-clockwise
    assert poly.area == pytest.approx(800 * 300 - (4 - math.pi) * 1600, rel=1e-4)
    circles = msp.query('CIRCLE[layer=="DRILL"]')
    assert sorted((round(c.dxf.center.x, 6), round(c.dxf.radius, 6)) for c in circles) == sorted((x, d / 2) for x, _, d in holes)
    assert [t.dxf.text for t in msp.query("TEXT")] == ["panel-T-01"]
    assert doc.units == ezdxf.units.MM


def test_nested_parts_keep_their_spacing_and_margin():
    """Twelve parts nested by the production nester onto 1500 x 3000 sheets: the independent
    check finds nothing, every part is placed once, and shapely measures the spacing."""
    from shapely.geometry import Polygon, box

    parts = [_part(f"p{k:02d}", 600.0 + 150 * (k % 4), 250.0 + 40 * (k % 3)) for k in range(12)]
    rules = SheetRules(search_iterations=10)
    layout = nest(parts, rules)
    assert verify(layout) == []
    assert sorted(p.part_id for p in layout.placements) == sorted(p.id for p in parts)
    inside = box(10, 10, 2990, 1490)
    for sheet in layout.sheets():
        polys = [Polygon(p.outline.sampled(0.01)) for p in sheet]
        assert all(inside.buffer(1e-6).contains(g) for g in polys)
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].distance(polys[j]) >= 5.0 - 1e-6
    total = sum(p.outline.area for p in parts)
    assert layout.utilisation == pytest.approx(total / (layout.sheet_count * 1500 * 3000), rel=1e-12)
    assert rectpack_layout(parts, rules).sheet_count >= layout.sheet_count


def test_the_check_catches_a_layout_that_cannot_be_cut():
    """verify() is not the nester: two parts on one spot, one in the margin, one missing."""
    a, b, c = _part("a", 500, 200), _part("b", 500, 200), _part("c", 500, 200)
    bad = Layout(SheetRules(), (Placement("a", 0, 0.0, 100.0, 100.0), Placement("b", 0, 0.0, 102.0, 100.0),
                                Placement("a", 0, 0.0, 2000.0, 1000.0)), "hand", 0.0, {"a": a, "b": b, "c": c})
    problems = verify(bad)
    assert any("placed 2 times" in p for p in problems)
    assert any("c is not placed" in p for p in problems)
    assert any("a and b" in p or "b and a" in p for p in problems)
    edge = Layout(SheetRules(), (Placement("a", 0, 0.0, 5.0, 100.0),), "hand", 0.0, {"a": a})
    assert any("margin" in p for p in verify(edge))


def test_a_part_larger_than_the_sheet_is_a_fab_error_with_its_name_and_size():
    with pytest.raises(GeometryError, match=r"part huge \(3200 x 400 mm\) fits no 3000 x 1500 mm sheet"):
        nest([_part("ok", 500, 200), _part("huge", 3200, 400)], SheetRules(search_iterations=5))


def test_a_sheet_smaller_than_its_margin_is_refused():
    rules = SheetRules(width_mm=150, length_mm=3000, margin_mm=80)
    assert rules.problems() == ["margin_mm = 80 leaves nothing of a 3000 x 150 mm sheet"]
    with pytest.raises(InputError, match="margin"):
        nest([_part("ok", 50, 20)], rules)


def test_a_sheet_file_keeps_every_part_inside_its_border(tmp_path):
    from ezdxf import recover
    from ezdxf.bbox import extents

    parts = [_part(f"q{k}", 700.0, 300.0, holes=[(100.0, 100.0, 11.0)]) for k in range(5)]
    layout = nest(parts, SheetRules(search_iterations=10))
    for k, placed in enumerate(layout.sheets()):
        path = write_dxf(sheet_document(placed, (3000.0, 1500.0)), tmp_path / f"s{k}.dxf")
        doc, auditor = recover.readfile(path)
        assert not auditor.has_errors and not auditor.has_fixes
        msp = doc.modelspace()
        box = extents(e for e in msp if e.dxf.layer != "SHEET")
        assert box.extmin.x >= 10 - 1e-6 and box.extmin.y >= 10 - 1e-6
        assert box.extmax.x <= 2990 + 1e-6 and box.extmax.y <= 1490 + 1e-6
        ids = [t.dxf.text for t in msp.query("TEXT")]
        assert sorted(ids) == sorted(p.id for p in placed)


def test_contours_round_trip_a_reflection_and_a_turn():
    c = Contour(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]]), np.array([0.0, 0.3, 0.0]))
    turn = np.array([[0.0, -1.0, 10.0], [1.0, 0.0, 5.0], [0.0, 0.0, 1.0]])
    assert c.transformed(turn).area == pytest.approx(c.area, rel=1e-12)
    mirror = np.diag([-1.0, 1.0, 1.0])
    assert c.transformed(mirror).area == pytest.approx(-c.area, rel=1e-12)


def _polygon_part(pid: str, ring) -> FlatPart:
    ring = np.asarray(ring, float)
    outline = fit_contour(ring)
    c = ring.mean(axis=0)
    return FlatPart(pid, pid, "hdpe_recycled_12", 12.0, outline, (), (), pid, (float(c[0]), float(c[1])), 20.0)


def test_a_profile_holds_the_outline_in_every_column():
    """The drop nester's profile of a triangle, at each turn: in every column the outline's
    lowest and highest points there (computed here from the triangle's edges) lie within the
    profile's, and no farther outside them than the widening reaches at the sharpest corner
    (mitred: the widening over the sine of half its angle)."""
    from fabkernel.drawings.drop import COLUMN_MM, WIDEN_MM, profiles

    w, h = 1200.0, 400.0
    part = _polygon_part("t", [(0, 0), (w, 0), (0, h)])
    shapes = profiles(part, SheetRules())
    assert sorted(p.angle_deg for p in shapes) == [0.0, 90.0, 180.0, 270.0]
    upright = next(p for p in shapes if p.angle_deg == 0.0)
    reach = min(WIDEN_MM / math.sin(math.atan2(h, w) / 2.0), 5.0 * WIDEN_MM)  # the mitre at the sharpest corner
    assert upright.x0 == pytest.approx(-WIDEN_MM, abs=1e-6)
    for j in range(upright.columns):
        a = max(0.0, upright.x0 + j * COLUMN_MM)
        b = min(w, upright.x0 + (j + 1) * COLUMN_MM)
        if b <= a:
            continue
        top = h * (1 - a / w)  # the hypotenuse falls to the right: its highest point is at a
        assert upright.lo[j] <= 0.0 and upright.lo[j] >= -WIDEN_MM - 1e-6
        assert upright.up[j] >= top - 1e-6 and upright.up[j] <= top + 1e-6 + reach
    flipped = next(p for p in shapes if p.angle_deg == 180.0)
    most = 5.0 * WIDEN_MM  # shapely bevels a mitre longer than five widenings
    assert h + 2 * WIDEN_MM - 1e-6 <= flipped.height <= h + WIDEN_MM + most + 1e-6
    assert math.ceil((w + 2 * WIDEN_MM) / COLUMN_MM - 1e-9) <= flipped.columns <= math.ceil((w + WIDEN_MM + most) / COLUMN_MM)
    tall = _polygon_part("tall", [(0, 0), (2000, 0), (2000, 100), (0, 100)])
    assert sorted(p.angle_deg for p in profiles(tall, SheetRules())) == [0.0, 180.0]  # 2000 mm across no sheet


def test_two_wedges_that_fill_a_sheet_together_share_it():
    """Two right triangles 2900 x 1400 mm: their boxes cannot share a 1.5 x 3 m sheet, the
    triangles can, one turned half a turn against the other's long edge. The drop nester puts
    both on one sheet (rectpack on the boxes needs two), shapely measures the spacing between
    them, and the independent check passes."""
    from shapely.geometry import Polygon

    a = _polygon_part("a", [(0, 0), (2900, 0), (0, 1400)])
    b = _polygon_part("b", [(0, 0), (2900, 0), (0, 1400)])
    rules = SheetRules(search_iterations=2)
    layout = nest([a, b], rules)
    assert layout.sheet_count == 1 and rectpack_layout([a, b], rules).sheet_count == 2
    assert verify(layout) == []
    ga, gb = (Polygon(p.outline.sampled(0.01)) for p in layout.sheets()[0])
    assert ga.distance(gb) >= 5.0 - 1e-6
    assert layout.utilisation == pytest.approx(2 * 0.5 * 2900 * 1400 / (1500 * 3000), rel=1e-3)


def test_a_part_as_long_as_the_sheet_allows_is_nested():
    """A strip exactly as long as the sheet inside its margins, and one 0.05 mm shorter: each
    is laid on a sheet, within the margin, as the check measures it."""
    for length in (2980.0, 2979.95):
        part = _polygon_part("long", [(0, 0), (length, 0), (length, 300), (0, 300)])
        layout = nest([part], SheetRules(search_iterations=1))
        assert layout.sheet_count == 1 and verify(layout) == []


def test_the_drop_nester_gives_the_same_sheets_from_the_same_seed():
    """Ten strips of differing slant: the same rules give the same placements twice, and the
    layout from another seed places every part and passes the check too."""
    from fabkernel.drawings.nest import drop_layout

    parts = [_polygon_part(f"s{k}", [(0, 0), (1400 + 90 * k, 0), (1400 + 90 * k, 150 + 20 * k), (200, 250 + 10 * k)])
             for k in range(10)]
    rules = SheetRules(search_iterations=6)
    first, again = drop_layout(parts, rules), drop_layout(parts, rules)
    assert first.placements == again.placements and verify(first) == []
    other = drop_layout(parts, SheetRules(search_iterations=6, seed=7))
    assert verify(other) == [] and sorted(p.part_id for p in other.placements) == sorted(p.id for p in parts)
    assert first.sheet_count <= rectpack_layout(parts, rules).sheet_count
