"""The example's climbing panels and cut sheets, measured on what the build wrote: the panel
solids read back from the STEP file with OCC, the flat patterns and sheets read back from the
DXF files with ezdxf, the layout measured with shapely."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fabkernel.model import precise_volume

pytestmark = pytest.mark.slow

#: the flat pattern's area and edge lengths equal the 3D panel's within this (issue 11)
UNROLL_REL = 5e-4
#: every hole maps between the 3D panel and its flat pattern within this (mm)
HOLE_MAP_MM = 0.5
#: the DXF's area of a part equals its flat pattern's within this
DXF_AREA_REL = 1e-3


@pytest.fixture(scope="module")
def panels(example_built, example_step):
    from build123d import Solid

    build, out, _ = example_built
    solids = {n: Solid(s.wrapped) for n, s in example_step if n.startswith("panel-")}
    return build, out, solids


def _dxf_outline(path):
    """(outline ring, [(x, y, r)] holes, texts) of a part's DXF, by ezdxf's own path flattening."""
    from ezdxf import recover
    from ezdxf.path import make_path

    doc, auditor = recover.readfile(path)
    assert not auditor.has_errors and not auditor.has_fixes, path
    msp = doc.modelspace()
    (outer,) = msp.query('LWPOLYLINE[layer=="CUT_OUTER"]')
    ring = np.asarray([(v.x, v.y) for v in make_path(outer).flattening(0.001)])
    holes = [(c.dxf.center.x, c.dxf.center.y, c.dxf.radius) for c in msp.query('CIRCLE[layer=="DRILL"]')]
    inner = [np.asarray([(v.x, v.y) for v in make_path(e).flattening(0.001)]) for e in msp.query('LWPOLYLINE[layer=="CUT_INNER"]')]
    return ring, holes, [t.dxf.text for t in msp.query("TEXT")], inner


def test_every_pair_has_panels_and_every_stretch_without_one_is_located(panels):
    build, _, solids = panels
    made = build.model.family("panel")
    assert len(made) == build.model.meta["panels"] == len(solids) >= 20
    assert {p.fabrication["pair"] for p in made} == {("LHEE", "RHEE"), ("LKNE", "RKNE"), ("LFWT", "RFWT"),
                                                      ("LSHO", "RSHO"), ("LFHD", "RFHD")}
    for f in build.findings_of("panel.rails_close"):
        assert f.location is not None and f.measured < f.limit
    # the heels step past each other (their crossings moved apart to the gap), so their strip has
    # stretches too narrow for a panel
    assert any("LHEE" in f.parts[0] for f in build.findings_of("panel.rails_close"))


def test_the_flat_patterns_unroll_the_panels_exactly(panels):
    """Per panel: the flat pattern's area equals the STEP solid's volume over the sheet
    thickness (OCC) within 0.05 %, and the area from its DXF (ezdxf's flattening, less the inner
    cuts and drilled circles) equals the flat pattern's within 0.1 %; the DXF outline's
    length equals the length of that outline carried onto the panel (the development's map)
    within 0.05 %, and the carried outline lies on the STEP solid's cut edge."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt
    from shapely.geometry import Polygon

    from fabkernel.drawings.flat import panel_flat

    build, out, solids = panels
    rows = []
    for part in build.model.family("panel"):
        ring, holes, texts, inner = _dxf_outline(out / "dxf" / "parts" / f"{part.id}.dxf")
        assert texts == [part.id]
        assert len(inner) == len(part.fabrication["panel"].cuts)
        t = part.quantities["thickness_mm"]
        area = Polygon(ring).area - sum(Polygon(c).area for c in inner) - sum(math.pi * r * r for _, _, r in holes)
        volume = precise_volume(solids[part.id])
        # the flat pattern (the development's outline) against the 3D panel; the DXF's lines and
        # arcs (within 0.05 mm of that outline) against the flat pattern
        pattern = part.fabrication["panel"].area_mm2()
        if part.quantities["twist_deg"] <= 5.0:
            assert pattern == pytest.approx(volume / t, rel=UNROLL_REL), part.id
        else:  # a failing panel (panel.twist): a 12 mm plate folded by more than 5 degrees per ruling
            # holds less than area x thickness where its faces meet at the folds
            assert pattern == pytest.approx(volume / t, rel=10 * UNROLL_REL), part.id
        assert area == pytest.approx(pattern, rel=DXF_AREA_REL), part.id
        flat = panel_flat(part)
        back = np.linalg.inv(flat.frame)
        import shapely

        ring = np.asarray(shapely.segmentize(shapely.LinearRing(ring), 1.0).coords)  # follow the folds in 3D
        dev = ring @ back[:2, :2].T + back[:2, 2]
        strip = part.fabrication["panel"].strip
        p3 = part.fabrication["panel"].to_3d(dev)
        length2 = float(np.linalg.norm(np.diff(ring, axis=0), axis=1).sum())
        length3 = float(np.linalg.norm(np.diff(p3, axis=0), axis=1).sum())
        assert length3 == pytest.approx(length2, rel=UNROLL_REL), part.id
        # the carried outline is the mid-surface's edge: inside the solid or on its cut edge. The
        # cut edge between two corners is two plane triangles, whose diagonal leaves the mid-surface
        # by up to half the thickness times half the turn of the sheet's normal between them
        k0, k1 = part.fabrication["panel"].rulings
        folds = np.abs(strip.folds()[0][max(k0 - 1, 0):k1 + 1])
        allowed = 0.05 + t / 2 * math.sin(math.radians(float(folds.max(initial=0.0))) / 2)
        far = 0.0
        for q in p3[:: max(1, len(p3) // 40)]:
            d = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, q))).Vertex(), solids[part.id].wrapped)
            far = max(far, d.Value())
        assert far <= allowed, (part.id, far, allowed)
        rows.append((part.id, area, volume / t))
    assert len(rows) == len(solids)


def test_every_hole_maps_between_the_panel_and_its_flat_pattern(panels):
    """Each DXF circle, carried onto the panel, is a hole in the STEP solid: OCC classifies
    points around it at the radius less 0.5 mm as outside the solid and at the radius plus
    0.5 mm (on the sheet) as inside."""
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.TopAbs import TopAbs_IN, TopAbs_OUT
    from OCP.gp import gp_Pnt

    from fabkernel.drawings.flat import panel_flat

    build, out, solids = panels
    checked = 0
    for part in build.model.family("panel"):
        _, holes, _, _ = _dxf_outline(out / "dxf" / "parts" / f"{part.id}.dxf")
        assert len(holes) == part.quantities["holes"]
        back = np.linalg.inv(panel_flat(part).frame)
        cls = BRepClass3d_SolidClassifier(solids[part.id].wrapped)
        for x, y, r in holes:
            for ang in np.linspace(0.0, 2 * math.pi, 8, endpoint=False):
                for rad, want in ((r - HOLE_MAP_MM, TopAbs_OUT), (r + HOLE_MAP_MM, TopAbs_IN)):
                    q = np.array([x + rad * math.cos(ang), y + rad * math.sin(ang)])
                    p3 = part.fabrication["panel"].to_3d(back[:2, :2] @ q + back[:2, 2])[0]
                    cls.Perform(gp_Pnt(*map(float, p3)), 1e-6)
                    assert cls.State() == want, (part.id, x, y, rad)
            checked += 1
    assert checked == sum(p.quantities["holes"] for p in build.model.family("panel")) > 100


def test_no_two_holes_of_a_panel_come_nearer_than_the_spacing(panels):
    """Read back from each panel's DXF: the drill circles' centres keep the edge distance plus
    a radius between them (panel.hole_spacing), and each hole left out for want of room is a
    located finding."""
    from scipy.spatial.distance import pdist

    build, out, _ = panels
    rules = build.project.section("panels")
    spacing = rules.edge_distance_mm + rules.hole_diameter_mm / 2.0
    nearest = math.inf
    for part in build.model.family("panel"):
        _, holes, _, _ = _dxf_outline(out / "dxf" / "parts" / f"{part.id}.dxf")
        if len(holes) > 1:
            nearest = min(nearest, float(pdist(np.asarray(holes)[:, :2]).min()))
    assert spacing <= nearest < math.inf
    for f in build.findings_of("panel.hole_spacing"):
        assert f.location is not None and f.measured < f.limit == pytest.approx(spacing)


def test_twist_and_thermoforming_follow_the_rules(panels):
    """Per panel, the findings follow its measured twist and bend: over 5 deg fails, over 1 deg
    is thermoformed, a bend tighter than the sheet's cold bend is thermoformed."""
    from fabkernel import tables

    build, _, _ = panels
    material = tables.sheet_materials()["hdpe_recycled_12"]
    cold = float(material["thickness_mm"]) * float(material["min_cold_bend_x_t"])
    by = {}
    for f in build.findings:
        if f.rule.startswith("panel.") and f.parts:
            by.setdefault(f.parts[0], set()).add(f.rule)
    for p in build.model.family("panel"):
        tw = p.quantities["twist_deg"]
        rules = by.get(p.id, set())
        assert ("panel.twist" in rules) == (tw > 5.0), p.id
        assert ("panel.twist_thermoform" in rules) == (1.0 < tw <= 5.0), p.id
        pnl = p.fabrication["panel"]
        share = float(np.mean(pnl.strip.twist[pnl.rulings[0]:pnl.rulings[1] + 1] > 0.1))
        assert ("panel.planar_triangles" in rules) == (share > 0), p.id
        bend = pnl.bend_radius_mm
        assert ("panel.bend_thermoform" in rules) == (bend < cold), p.id
        lo, hi = p.fabrication["gaussian_curvature_per_m2"]
        assert lo <= hi <= 0.0  # a ruled surface's Gaussian curvature is never positive


def test_the_cut_sheets_are_what_the_bom_quotes(panels):
    """Every sheet DXF read back: audit clean, R2010 in mm, every panel id once in the sheet set,
    nothing outside the sheet's margin, no two parts closer than the spacing (shapely), and the
    BOM's sheet rows (parts, utilisation, cut length, pierces) measured from the files."""
    from ezdxf import recover
    from ezdxf.path import make_path
    from shapely.geometry import Polygon, box

    build, out, _ = panels
    bom = json.loads((out / "bom.json").read_text())
    sheets = bom["sheets"]
    files = sorted((out / "dxf").glob("sheet-*.dxf"))
    assert len(files) == sheets["count"] == len(list((out / "dxf").glob("sheet-*.png")))
    spec = build.project.section("sheets")
    inside = box(spec.margin_mm, spec.margin_mm, spec.length_mm - spec.margin_mm, spec.width_mm - spec.margin_mm).buffer(1e-6)
    ids = []
    for path, row in zip(files, sheets["sheets"]):
        doc, auditor = recover.readfile(path)
        assert not auditor.has_errors and not auditor.has_fixes
        assert doc.dxfversion == "AC1024" and doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
        msp = doc.modelspace()
        assert {e.dxftype() for e in msp} <= {"LWPOLYLINE", "CIRCLE", "TEXT", "LINE"}
        outers = [make_path(e) for e in msp.query('LWPOLYLINE[layer=="CUT_OUTER"]')]
        polys = [Polygon([(v.x, v.y) for v in p.flattening(0.001)]) for p in outers]
        circles = msp.query('CIRCLE[layer=="DRILL"]')
        texts = [t.dxf.text for t in msp.query('TEXT[layer=="ENGRAVE"]')]
        ids += texts
        assert sorted(texts) == row["parts"]
        assert all(inside.contains(g) for g in polys)
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].distance(polys[j]) >= spec.spacing_mm - 0.01
        area = sum(g.area for g in polys)
        assert row["utilisation"] == pytest.approx(area / (spec.width_mm * spec.length_mm), abs=2e-4)
        cut = sum(p.length for p in outers) if hasattr(outers[0], "length") else sum(g.length for g in polys)
        cut += sum(2 * math.pi * c.dxf.radius for c in circles)
        assert row["cut_length_mm"] == pytest.approx(cut, rel=DXF_AREA_REL)
        assert row["pierces"] == len(outers) + len(circles)
    assert sorted(ids) == sorted(p.id for p in build.model.family("panel"))  # each id once in the set
    (mat,) = sheets["materials"]
    assert mat["sheets"] == sheets["count"] and 0 < mat["utilisation"] < 1
    assert mat["parts_area_m2"] == pytest.approx(sum(r["parts_area_m2"] for r in sheets["sheets"]), abs=1e-3)
