"""The skate bowl built from its shipped project (examples/skatebowl.toml), once for the module,
with every output written; each test reads the outputs back (STEP by OCC, CSVs, PNGs) and
measures them by another route than the one that made them: the concrete by the parallel-body
formulas (Pappus and Steiner on the lip), the coping by OCC's booleans and the roll tables
replayed, the thesis's Fig. 150 distances by shapely."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("bowl")]

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "skatebowl.toml"


@pytest.fixture(scope="module")
def bowl(tmp_path_factory, workers):
    from fabkernel.designs import run
    from fabkernel.export import read_step, write_outputs
    from fabkernel.project import load_project

    from build123d import Solid

    out = tmp_path_factory.mktemp("bowl") / "out"
    build = run(load_project(EXAMPLE), workers=workers)
    files = write_outputs(build, out, workers=workers)
    solids = {name: Solid(s.wrapped) for name, s in read_step(out / "model.step")}
    return build, out, files, solids


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _lip_plan(build, n=4000):
    from shapely.geometry import Polygon

    L = build.lip.sample(n)
    return L, Polygon(L[:, :2])


def test_every_output_is_written_and_the_step_holds_every_part(bowl):
    import matplotlib.image as mpimg

    build, out, files, solids = bowl
    for key in ("step", "bom_csv", "bom_json", "bom_totals_csv", "preview", "plan", "section", "coping", "sheets_csv",
                "parts", "sheet-01"):
        assert Path(files[key]).exists(), key
    bom = _rows(out / "bom.csv")
    assert sorted(solids) == sorted(r["id"] for r in bom) == sorted(p.id for p in build.model.parts)
    assert all(s.is_valid and len(s.solids()) == 1 for s in solids.values())
    fam = {r["id"]: r["family"] for r in bom}
    assert sorted(set(fam.values())) == ["batten", "concrete_deck", "concrete_shell", "coping", "rib", "splice_sleeve"]
    for png in ("preview.png", "plan.png", "section.png"):
        img = mpimg.imread(out / png)
        assert img.shape[0] > 400 and img.shape[1] > 600 and img[..., :3].std() > 0.05, png  # drawn, not blank
    # the choreography of two dancers: two paths, three movements (two on the first)
    meta = json.loads((out / "bom.json").read_text())
    assert build.model.meta["paths"] == 2 and build.model.meta["movements"] == 3
    assert [len(ch.movements) for ch in build.motion.choreographies] == [2, 1]
    assert len(meta["findings"]) == len(build.findings)


def test_the_lip_is_one_level_closed_curve_no_tighter_than_what_the_transition_and_coping_need(bowl):
    build, *_ = bowl
    lip, meta = build.lip, build.model.meta
    r_min = meta["lip_r_min_mm"]
    assert r_min >= 1.1 * meta["transition_radius_mm"] - 1e-9
    from fabkernel.designs.bowl import roll_radius

    assert r_min >= roll_radius(build.project.section("coping").section)
    # by OCC's curvature of the edge, not the fit's report
    e = lip.edge.wrapped
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepLProp import BRepLProp_CLProps

    c = BRepAdaptor_Curve(e)
    props = BRepLProp_CLProps(c, 2, 1e-9)
    k = []
    for u in np.linspace(c.FirstParameter(), c.LastParameter(), 4000):
        props.SetParameter(float(u))
        k.append(props.Curvature())
    assert 1.0 / max(k) >= r_min * (1 - 1e-6)
    P = lip.sample(500)
    assert np.ptp(P[:, 2]) < 1e-9 and abs(P[0, 2]) < 1e-9  # at z = 0: the deck's top
    # within lip_tol of the slice wherever no forced stretch is reported
    from shapely.geometry import LineString, Point

    loop = LineString(np.vstack([build.lip_loop.points, build.lip_loop.points[:1]])[:, :2])
    d = np.array([loop.distance(Point(p[:2])) for p in P])
    tol = build.project.section("bowl").lip_tol_mm
    forced = [f for f in build.findings if f.rule == "bowl.lip_forced"]
    assert max(f.measured for f in forced) >= d.max() - 1.0 if forced else d.max() <= tol + 1e-6


def _profile(build):
    """The wall's profile as one frame cuts it (x inward of the lip, z up), as a shapely
    polygon: the quarter annulus of the transition, less the coping's groove."""
    from shapely.geometry import Point, Polygon

    spec, cop = build.project.section("bowl"), build.project.section("coping")
    r, t = spec.radius_mm, spec.thickness_mm
    th = np.linspace(0.0, np.pi / 2, 2000)
    ride = np.column_stack([r - r * np.cos(th), -r * np.sin(th)])
    back = np.column_stack([r - (r + t) * np.cos(th), -(r + t) * np.sin(th)])
    annulus = Polygon(np.vstack([ride, back[::-1]]))
    seat = Seat_of(build)
    groove = Point(cop.forward_mm - seat.od / 2.0, cop.upward_mm - seat.od / 2.0).buffer(seat.radius, quad_segs=256)
    return annulus.difference(groove), r, t


def test_the_shell_has_the_volume_and_riding_area_of_its_profile_swept_along_the_lip(bowl):
    """The wall is the profile swept along a plane curve no tighter than its offsets: its volume
    is the profile's area times the length its centroid travels (Pappus), L - 2 pi x (x the
    centroid's inward offset); the flat bottom is the lip's area shrunk by r (Steiner:
    A - r L + pi r^2) times the thickness."""
    from fabkernel.model import mesh_area, mesh_volume

    build, out, _, solids = bowl
    shell = solids["shell"]
    prof, r, t = _profile(build)
    _, plan = _lip_plan(build)
    L, A = plan.length, plan.area
    x_c = prof.centroid.x
    wall = prof.area * (L - 2.0 * math.pi * x_c)
    flat = A - r * L + math.pi * r * r
    assert mesh_volume(shell) == pytest.approx(wall + flat * t, rel=2e-3)
    # the riding face: the arc below the groove swept (its own Pappus) plus the flat
    from fabkernel.parts.shell import ShellSolid, riding_faces

    faces = riding_faces(ShellSolid(None, build.extras["frames"], 0.0, Seat_of(build)), shell)
    th0 = Seat_of(build).cuts(r, t)[1]
    th = np.linspace(th0, np.pi / 2, 4000)
    arc_len = r * (np.pi / 2 - th0)
    x_arc = float(np.mean(r - r * np.cos(th)))  # equal steps of angle: equal steps of length
    expected = arc_len * (L - 2.0 * math.pi * x_arc) + flat
    measured = mesh_area(shell, faces)
    assert measured == pytest.approx(expected, rel=2e-3)
    bom = {row["id"]: row for row in _rows(out / "bom.csv")}
    assert float(bom["shell"]["volume_m3"]) == pytest.approx((wall + flat * t) / 1e9, rel=3e-3)
    assert float(bom["shell"]["riding_area_m2"]) == pytest.approx(expected / 1e6, rel=3e-3)
    assert float(bom["shell"]["mass_kg"]) == pytest.approx(float(bom["shell"]["volume_m3"]) * 2500.0, rel=1e-3)


def Seat_of(build):
    from fabkernel import tables
    from fabkernel.parts.shell import Seat

    spec, cop = build.project.section("bowl"), build.project.section("coping")
    return Seat(tables.chs(cop.section).od, cop.forward_mm, cop.upward_mm,
                max(tables.figure("coping_bed_mm"), cop.tol_mm + spec.loft_tol_mm))


def test_the_deck_is_the_ring_of_its_width_round_the_wall_sharing_no_concrete(bowl):
    from shapely.geometry import Polygon

    from fabkernel.model import mesh_volume

    build, out, _, solids = bowl
    deck, shell = solids["deck"], solids["shell"]
    spec = build.project.section("bowl")
    assert deck.bounding_box().max.Z == pytest.approx(0.0, abs=1e-6)
    assert deck.bounding_box().min.Z == pytest.approx(-spec.deck_depth_mm, abs=1e-6)
    L, _ = _lip_plan(build)
    # the wall's back: the lip offset outward by the thickness (the frames' normals)
    fr = build.extras["frames"]
    from fabkernel.forms.transition import lip_edge, loop_frames

    P, _, N, _ = loop_frames(lip_edge(build.lip), np.arange(4000) / 4000)
    back = Polygon((P - spec.thickness_mm * N)[:, :2])
    ring = back.buffer(spec.deck_width_mm, quad_segs=64).difference(back)
    rho = spec.edge_round_mm
    outer_len = back.buffer(spec.deck_width_mm, quad_segs=64).exterior.length
    expected = ring.area * spec.deck_depth_mm - (1.0 - math.pi / 4.0) * rho * rho * outer_len
    assert mesh_volume(deck) == pytest.approx(expected, rel=2e-3)
    common = shell.intersect(deck)
    assert common is None or sum(s.volume for s in common.solids()) < 1.0  # mm3
    bom = {row["id"]: row for row in _rows(out / "bom.csv")}
    assert float(bom["deck"]["volume_m3"]) == pytest.approx(expected / 1e9, rel=3e-3)
    assert fr.level == 0.0


def test_the_coping_stands_proud_by_its_projections_and_shares_no_steel_or_concrete(bowl):
    build, out, _, solids = bowl
    cop = build.project.section("coping")
    pieces = sorted(n for n in solids if n.startswith("coping-"))
    sleeves = sorted(n for n in solids if n.startswith("splice-"))
    assert len(pieces) == len(sleeves) == build.model.meta["coping_pieces"] >= 2
    top = max(solids[n].bounding_box().max.Z for n in pieces)
    assert top == pytest.approx(cop.upward_mm, abs=cop.tol_mm + 0.05)  # above the deck's top at z = 0
    # no concrete: OCC's distances on the lofted shell take about 25 s a piece, so the piece
    # rolled tightest is measured against the groove's face (a positive distance: they do not
    # meet) with one of its points outside the shell (so it is not inside either); every
    # piece's surface lies within the wall's thickness of the lip in plan, where the deck,
    # which begins at the wall's back, is not
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.TopAbs import TopAbs_OUT
    from OCP.gp import gp_Pnt
    from shapely.geometry import LineString, Point

    shell = solids["shell"]
    tight = min(pieces, key=lambda n: build.model.family("coping")[pieces.index(n)].quantities["min_radius_mm"])
    groove = [f for f in shell.faces() if f.geom_type.name != "PLANE" and f.bounding_box().max.Z < 1e-6
              and -cop.upward_mm - 60.3 < f.bounding_box().min.Z < -1.0]
    assert len(groove) == 1
    assert solids[tight].distance_to(groove[0]) > 0.1
    probe = solids[tight].faces()[0].position_at(0.5, 0.5)
    cls = BRepClass3d_SolidClassifier(shell.wrapped, gp_Pnt(*tuple(probe)), 1e-6)
    assert cls.State() == TopAbs_OUT
    L, _ = _lip_plan(build)
    lip = LineString(np.vstack([L, L[:1]])[:, :2])
    t = build.project.section("bowl").thickness_mm
    for n in pieces:
        pts = [f.position_at(u, v) for f in solids[n].faces() for u in (0.1, 0.5, 0.9) for v in (0.0, 0.25, 0.5, 0.75)]
        assert max(lip.distance(Point(p.X, p.Y)) for p in pts) < t - 1.0, n
    for s in sleeves:  # in the bore of the pieces it joins, touching no steel
        near = [n for n in pieces if _boxes_meet(solids[s], solids[n])]
        assert len(near) == 2 and all(solids[s].distance_to(solids[n]) > 1.0 for n in near), s
    # forward: the pipe's front stands forward of the riding face by the projection, measured
    # in the frames: the nearest point of the pipe to the lip's vertical, towards the bowl
    from build123d import Vector

    fr = build.extras["frames"]
    for i in np.linspace(0, len(fr.s) - 1, 12).astype(int):
        p, n = fr.points[i], fr.inward[i]
        probe = p + 500.0 * n + np.array([0.0, 0.0, -5.0])  # inside the bowl, 5 mm under the lip
        d = min(solids[k].distance_to(Vector(*probe)) for k in pieces)
        # the pipe's front reaches inward by about `forward` (a chord of the pipe at 5 mm down)
        assert 500.0 - d == pytest.approx(cop.forward_mm, abs=cop.tol_mm + 3.0)


def _boxes_meet(a, b) -> bool:
    p, q = a.bounding_box(optimal=False), b.bounding_box(optimal=False)
    return all(getattr(p.min, c) <= getattr(q.max, c) and getattr(q.min, c) <= getattr(p.max, c) for c in "XYZ")


def test_the_roll_tables_rebuild_each_piece(bowl):
    from fabkernel.parts.coping import rebuild_axis

    build, out, _, solids = bowl
    folder = out / "coping"
    summary = _rows(folder / "roll_summary.csv")
    pieces = {p.id: p for p in build.model.family("coping")}
    assert sorted(r["id"] for r in summary) == sorted(pieces)
    for r in summary:
        text = (folder / f"{r['id']}.csv").read_text().splitlines()
        head = {k.strip("# "): v.strip() for k, v in (l.split(":", 1) for l in text if l.startswith("# ") and ":" in l)}
        start = np.array([float(x) for x in head["start_mm"].split(",")])
        tangent = np.array([float(x) for x in head["direction"].split(",")])
        rows = [{"arc_length_mm": float(x["arc_length_mm"]), "angle_deg": float(x["angle_deg"]), "turn": x["turn"],
                 "radius_mm": math.inf if x["radius_mm"] == "straight" else float(x["radius_mm"])}
                for x in _rows(folder / f"{r['id']}.csv")]
        axis = rebuild_axis(rows, start, tangent, step=20.0)
        assert float(r["cut_length_mm"]) == pytest.approx(sum(x["arc_length_mm"] for x in rows), abs=0.05)
        assert min(x["radius_mm"] for x in rows) >= 10.0 * 60.3 - 0.01  # the roll radius of the table
        # the replayed axis lies on the piece's axis: the read-back pipe's surface is a radius off it
        from build123d import Vector

        solid = solids[r["id"]]
        od = 60.3
        for q in axis[:: max(len(axis) // 25, 1)]:
            assert solid.distance_to(Vector(*q)) == pytest.approx(od / 2.0 - 4.0, abs=0.05)  # in the bore, at its wall


def test_the_splices_close_the_loop(bowl):
    from fabkernel.model import joined

    build, *_ = bowl
    pieces = [p.id for p in build.model.family("coping")] + [p.id for p in build.model.family("splice_sleeve")]
    groups = joined([j for j in build.model.joints if j.a in pieces and j.b in pieces], pieces)
    assert len(groups) == 1  # one ring of steel
    butt = [j for j in build.model.joints if j.a.startswith("coping-") and j.b.startswith("coping-")]
    assert len(butt) == len(build.model.family("coping"))  # a closed loop: as many cuts as pieces
    sleeve = build.model.family("splice_sleeve")[0]
    from fabkernel.parts.splice import splice_size

    size = splice_size("60.3x4.0")
    from fabkernel.model import precise_volume

    assert precise_volume(sleeve.shape, 1e-7) == pytest.approx(size.volume_mm3, rel=1e-3)


def test_the_fig_150_distances_are_the_lips_divisions_to_the_spines_paths(bowl):
    from shapely.geometry import LineString, MultiLineString, Point

    build, *_ = bowl
    r = build.project.section("bowl").radius_mm
    paths = MultiLineString([LineString(t) for t in build.extras["tracks"]])
    P, _, d = build.extras["flat_reach"]
    exact = np.array([paths.distance(Point(p[:2])) for p in P])
    assert np.all(d >= exact - 1e-6) and np.all(d <= exact + 5.0 + 1e-6)  # sampled every 10 mm: within 5
    flagged = [f for f in build.findings if f.rule == "bowl.flat_reach"]
    short = exact < r / 2.0 - 5.0
    assert len(flagged) >= int(short.sum()) and all(f.measured < r / 2.0 for f in flagged)
    assert len(flagged) == build.model.meta["flat_reach_short"]


def _dxf_polygon(path: Path):
    """A part's flat pattern read back with ezdxf: its closed outline as a shapely polygon."""
    import ezdxf
    from ezdxf import path as dxfpath
    from shapely.geometry import Polygon

    doc = ezdxf.readfile(path)
    rings = []
    for e in doc.modelspace().query("LWPOLYLINE"):
        if e.closed:
            pts = [(v.x, v.y) for v in dxfpath.make_path(e).flattening(0.05)]
            rings.append(Polygon(pts))
    return max(rings, key=lambda p: p.area)


def test_the_ribs_cut_sheets_hold_every_rib_piece_as_the_bom_counts_them(bowl):
    build, out, _, solids = bowl
    bom = {r["id"]: r for r in _rows(out / "bom.csv")}
    flat = sorted(i for i, r in bom.items() if r["family"] == "rib")
    assert len(flat) == build.model.meta["ribs"] * len(
        [p for p in build.model.parts if p.id.startswith("rib-001")])
    assert sorted(p.stem for p in (out / "dxf" / "parts").glob("*.dxf")) == flat
    sheets = _rows(out / "sheets.csv")
    placed = sorted(i for r in sheets for i in r["parts"].split())
    assert placed == flat  # every flat part on exactly one sheet
    assert len(list((out / "dxf").glob("sheet-*.dxf"))) == len(sheets)
    spec = build.project.section("sheets")
    for r in sheets:
        assert float(r["utilisation"]) <= 1.0
    for pid in flat[:: max(len(flat) // 12, 1)]:  # the read-back outline's area is the BOM's
        poly = _dxf_polygon(out / "dxf" / "parts" / f"{pid}.dxf")
        assert poly.area / 1e6 == pytest.approx(float(bom[pid]["area_m2"]), abs=5e-4)  # the BOM's 0.001 m2
        bounds = poly.bounds
        assert bounds[2] - bounds[0] <= spec.length_mm - 2 * spec.margin_mm + 0.1
        assert bounds[3] - bounds[1] <= spec.width_mm - 2 * spec.margin_mm + 0.1
        # the plywood solid in the STEP: its volume is the area times the thickness
        assert solids[pid].volume == pytest.approx(poly.area * 18.0, rel=1e-3)


def test_the_ribs_stand_under_the_deck_and_the_battens_sit_in_their_slots(bowl):
    build, out, _, solids = bowl
    deck = build.project.section("bowl").deck_depth_mm
    ribs = [p.id for p in build.model.family("rib")]
    assert max(solids[i].bounding_box().max.Z for i in ribs) <= -deck + 1e-6
    # on their base line, under the shell's foot
    spec = build.model.meta
    base = -(build.project.section("bowl").radius_mm + build.project.section("bowl").thickness_mm
             + build.project.section("ribs").base_mm)
    assert min(solids[i].bounding_box().min.Z for i in ribs) == pytest.approx(base, abs=1e-3)
    battens = [p.id for p in build.model.family("batten")]
    assert len(battens) == build.model.meta["ribs"] * build.model.meta["battens_per_bay"]
    by_batten: dict[str, list[str]] = {}
    for j in build.model.joints:
        if j.a.startswith("batten-"):
            by_batten.setdefault(j.a, []).append(j.b)
    for bid in battens[:: max(len(battens) // 10, 1)]:
        held = by_batten[bid]
        assert len(held) == 2
        # in both ribs' slots, sharing no wood with them: on the slot's bottom, or where the
        # batten runs askew of the rib, within the slot's widening (packed on site)
        room = max(spec["slot_width_mm"] - 18.0, spec["slot_depth_mm"] - build.project.section("ribs").batten_height_mm)
        for rid in held:
            assert solids[bid].distance_to(solids[rid]) <= room + 0.05
            common = solids[bid].intersect(solids[rid])
            assert common is None or sum(x.volume for x in common.solids()) < 1.0, (bid, rid)
    bom = {r["id"]: r for r in _rows(out / "bom.csv")}
    for bid in battens[:5]:
        # the stock a batten is cut from: no shorter than the longest of its edges between its
        # two seats (the seats' rectangles are 18 x the batten's height)
        hb = build.project.section("ribs").batten_height_mm
        longest = max(e.length for e in solids[bid].edges() if min(abs(e.length - 18.0), abs(e.length - hb)) > 1e-6)
        assert float(bom[bid]["cut_length_mm"]) >= longest - 0.1
        assert float(bom[bid]["mass_kg"]) == pytest.approx(solids[bid].volume / 1e9 * 420.0, abs=0.006)  # 0.01 kg


def _shell_hits(shell, origin, direction) -> list[float]:
    """Distances from ``origin`` along ``direction`` at which the line crosses the read-back
    shell's faces (OCC's curve-surface intersection)."""
    from OCP.BRepIntCurveSurface import BRepIntCurveSurface_Inter
    from OCP.gp import gp_Dir, gp_Lin, gp_Pnt

    inter = BRepIntCurveSurface_Inter()
    inter.Init(shell.wrapped, gp_Lin(gp_Pnt(*map(float, origin)), gp_Dir(*map(float, direction))), 1e-7)
    hits = []
    while inter.More():
        if inter.W() > 0:
            hits.append(inter.W())
        inter.Next()
    return sorted(hits)


def test_every_rib_stands_on_the_shells_back_and_outside_the_shell(bowl):
    """For ribs round the lip, read back: each curved edge of the rib (the circles on its two
    faces) is met by the shell's section in its plane within 1 mm: lines from the circle's centre
    through points of the edge cross the shell's riding face and its back, and the back is
    where the edge is (never beyond it: no concrete in the rib)."""
    build, out, _, solids = bowl
    bowl_spec = build.project.section("bowl")
    r_in = bowl_spec.radius_mm + bowl_spec.thickness_mm
    k = build.model.meta["ribs"]
    # a rib in every frame of the transition but where it would meet its neighbour's
    assert k + build.model.meta["frames_without_rib"] == build.model.meta["frames"]
    assert build.model.meta["frames_without_rib"] < 0.1 * k
    # neighbouring ribs come nearest at the arc's foot, where the frames' planes converge on the
    # lip's tight turns: read back, every corner of each rib's lower piece lies beyond the face
    # of the next one's that looks at it (so the two share no wood), by the clearance the bom says
    lower = [f"rib-{i:03d}-2" for i in range(1, k + 1)]
    gaps = []
    for a, b in zip(lower, lower[1:] + lower[:1]):
        corners = np.array([tuple(v) for v in solids[b].vertices()])
        towards = corners.mean(axis=0)
        faces = sorted(solids[a].faces(), key=lambda f: -f.area)[:2]  # its two faces, the sheet's sides
        face = min(faces, key=lambda f: np.linalg.norm(np.array(tuple(f.center())) - towards))
        normal, origin = np.array(tuple(face.normal_at())), np.array(tuple(face.center()))
        normal *= np.sign((towards - origin) @ normal)
        gaps.append(float(((corners - origin) @ normal).min()))
    assert min(gaps) > 0.0
    # (to half a mm: the neighbouring frames turn by up to 15 degrees there, which tilts the faces)
    assert min(gaps) == pytest.approx(build.model.meta["rib_clearance_mm"], abs=0.5)
    checked = 0
    # spread round the lip, and the two beside the seam where the loft closes on itself
    for i in sorted(set(range(1, k + 1, max(k // 6, 1))) | {k}):
        for pid in (p.id for p in build.model.family("rib") if p.id.startswith(f"rib-{i:03d}-")):
            edges = [e for e in solids[pid].edges() if e.geom_type.name == "CIRCLE" and abs(e.radius - r_in) < 1.0]
            assert edges, pid
            for e in edges:
                c = e.arc_center
                for s in (0.1, 0.5, 0.9):
                    p = e.position_at(s)
                    d = p - c
                    hits = _shell_hits(solids["shell"], (c.X, c.Y, c.Z), (d.X, d.Y, d.Z))
                    assert len(hits) >= 2, (pid, hits)
                    assert hits[0] == pytest.approx(bowl_spec.radius_mm, abs=1.0)  # the riding face
                    # the back, at the rib: the lofted shell passes through the frame's profile within
                    # its B-spline approximation (measured up to 11 micrometres here), far under a
                    # router's tolerance
                    assert d.length - 1.0 <= hits[1] <= d.length + 0.05, (pid, hits[1], d.length)
                    checked += 1
    assert checked >= 6 * 2 * 3


def test_the_battens_stay_out_of_the_shell_set_down_as_the_bom_says(bowl):
    """Points along the four long edges of sampled battens, read back, lie outside the shell
    (OCC's classifier); the set-down in bom.json is the finding's, which warns exactly when it
    passes its limit, a tenth of the shell's thickness."""
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.TopAbs import TopAbs_IN
    from OCP.gp import gp_Pnt

    build, out, _, solids = bowl
    meta = json.loads((out / "bom.json").read_text())["meta"]
    shell = solids["shell"]
    classifier = BRepClass3d_SolidClassifier(shell.wrapped)
    battens = [p.id for p in build.model.family("batten")]
    for bid in battens[:: max(len(battens) // 6, 1)]:
        hb = build.project.section("ribs").batten_height_mm
        long = [e for e in solids[bid].edges() if min(abs(e.length - 18.0), abs(e.length - hb)) > 1e-6]
        assert len(long) == 4  # the seats' rectangles are 18 x hb; the four edges between them
        for e in long:
            for s in np.linspace(0.0, 1.0, 6):
                p = e.position_at(s)
                classifier.Perform(gp_Pnt(p.X, p.Y, p.Z), 1e-6)
                assert classifier.State() != TopAbs_IN, (bid, p)
    (found,) = [f for f in build.findings if f.rule == "bowl.batten_set_down"]
    assert found.measured == meta["batten_set_down_mm"] > 0.0
    assert found.limit == pytest.approx(0.1 * build.project.section("bowl").thickness_mm)
    assert found.severity.value == ("warning" if found.measured > found.limit else "info")


def test_the_ribs_dxf_files_audit_clean_in_mm_with_closed_outlines_only(bowl):
    from ezdxf import recover

    build, out, _, _ = bowl
    files = sorted((out / "dxf" / "parts").glob("rib-*.dxf"))[::20] + sorted((out / "dxf").glob("sheet-*.dxf"))[::10]
    assert files
    for path in files:
        doc, auditor = recover.readfile(path)
        assert not auditor.has_errors and not auditor.has_fixes, path
        assert doc.header["$INSUNITS"] == 4
        msp = doc.modelspace()
        assert {e.dxftype() for e in msp} <= {"LWPOLYLINE", "CIRCLE", "TEXT"}, path
        assert all(e.closed for e in msp.query("LWPOLYLINE")), path
        ids = [t.dxf.text for t in msp.query("TEXT")]
        assert ids and all(t.startswith("rib-") for t in ids)  # each piece engraved with its id


BOWL_CHECKS = ("bowl.flat_width", "bowl.free_fall", "bowl.coping_forward", "bowl.coping_upward", "bowl.coping_od",
               "bowl.edge_round", "bowl.arc_radius", "bowl.arc_radius_thesis")


def test_every_bowl_check_is_reported_with_its_places_in_the_findings_and_the_bom(bowl):
    """Each check of fabkernel.checks.bowl shows: its breaches, each with a place, or one info
    finding with its worst value; the example breaks no rule that fails (its flat is narrower
    than the radius near the lobes' tips: warnings)."""
    build, out, _, _ = bowl
    listed = json.loads((out / "bom.json").read_text())["findings"]
    for rule in BOWL_CHECKS:
        got = [f for f in build.findings if f.rule == rule]
        assert got, rule
        assert all(f.location is not None and f.parts and f.measured is not None for f in got), rule
        assert len(got) == 1 if got[0].severity.value == "info" else all(f.severity.value != "info" for f in got)
        assert all(f.severity.value != "fail" for f in got), [f.line() for f in got]
        assert len([f for f in listed if f["rule"] == rule]) == len(got), rule
    by = {f.rule: f for f in build.findings if f.rule in BOWL_CHECKS and f.severity.value == "info"}
    spec, cop = build.project.section("bowl"), build.project.section("coping")
    assert by["bowl.arc_radius"].measured == pytest.approx(spec.radius_mm, rel=5e-3)
    assert by["bowl.coping_od"].measured == pytest.approx(60.3, abs=0.01)
    assert by["bowl.edge_round"].measured == pytest.approx(spec.edge_round_mm, abs=0.05)
    assert by["bowl.free_fall"].measured == pytest.approx(0.0, abs=1e-6)  # 1 m out is the deck's top
    assert by["bowl.coping_upward"].measured == pytest.approx(cop.upward_mm, abs=cop.tol_mm + 0.05)
    narrow = [f for f in build.findings if f.rule == "bowl.flat_width"]
    assert all(f.measured < spec.radius_mm and f.location[2] == pytest.approx(-spec.radius_mm) for f in narrow)


def _outline_area(face) -> float:
    """A planar face's area from its wires discretised to 0.05 mm (shapely), holes taken off."""
    from OCP.BRepAdaptor import BRepAdaptor_CompCurve
    from OCP.GCPnts import GCPnts_QuasiUniformDeflection
    from shapely.geometry import Polygon

    rings = []
    for w in face.wires():
        c = BRepAdaptor_CompCurve(w.wrapped)
        d = GCPnts_QuasiUniformDeflection(c, 0.05)
        rings.append(Polygon([(lambda p: (p.X(), p.Y()))(d.Value(k)) for k in range(1, d.NbPoints() + 1)]))
    rings.sort(key=lambda p: -p.area)
    return rings[0].area - sum(r.area for r in rings[1:])


def _mesh_face_area(face, deflection: float = 0.5) -> float:
    """One face meshed on its own, its triangles summed."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopLoc import TopLoc_Location

    BRepMesh_IncrementalMesh(face.wrapped, deflection, False, 0.2, True)
    tri = BRep_Tool.Triangulation_s(face.wrapped, TopLoc_Location())
    P = np.array([(lambda q: (q.X(), q.Y(), q.Z()))(tri.Node(i)) for i in range(1, tri.NbNodes() + 1)])
    T = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
    return float(np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1).sum() / 2.0)


def test_the_concrete_per_element_is_the_read_back_faces(bowl):
    """The shell's transition and bottom: the riding face (the curved face down to the flat)
    meshed on its own, the flat's and the underside's outlines (shapely), the slab's thickness
    between them, and the shell's volume by OCC's integration, all of the STEP read back."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    build, out, _, solids = bowl
    shell, deck = solids["shell"], solids["deck"]
    r = build.project.section("bowl").radius_mm
    q, qd = build.model.part("shell").quantities, build.model.part("deck").quantities
    planes = sorted((f for f in shell.faces() if f.geom_type.name == "PLANE"), key=lambda f: f.bounding_box().max.Z)
    under, flat = planes[0], planes[-1]
    assert flat.bounding_box().max.Z == pytest.approx(-r, abs=1e-6)
    ride = [f for f in shell.faces() if f.geom_type.name != "PLANE" and abs(f.bounding_box().min.Z + r) < 1.0]
    assert len(ride) == 1
    a_flat, a_under = _outline_area(flat), _outline_area(under)
    assert a_under == pytest.approx(a_flat, rel=1e-6)  # the slab: the flat a thickness down
    thickness = flat.bounding_box().min.Z - under.bounding_box().max.Z
    assert thickness == pytest.approx(build.project.section("bowl").thickness_mm, abs=1e-6)
    assert q["bottom_area_m2"] == pytest.approx(a_flat / 1e6, rel=1e-3)
    assert q["transition_area_m2"] == pytest.approx(_mesh_face_area(ride[0]) / 1e6, rel=1e-3)
    assert q["riding_area_m2"] == pytest.approx(q["transition_area_m2"] + q["bottom_area_m2"], rel=1e-9)
    assert q["bottom_volume_m3"] == pytest.approx(a_flat * thickness / 1e9, rel=1e-3)
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shell.wrapped, props, 1e-6)
    assert q["transition_volume_m3"] + q["bottom_volume_m3"] == pytest.approx(props.Mass() / 1e9, rel=1e-3)
    assert q["volume_m3"] == pytest.approx(q["transition_volume_m3"] + q["bottom_volume_m3"], rel=1e-9)
    top = max((f for f in deck.faces() if f.geom_type.name == "PLANE"), key=lambda f: f.bounding_box().max.Z)
    assert qd["top_area_m2"] == pytest.approx(_outline_area(top) / 1e6, rel=1e-3)
    bom = {row["id"]: row for row in _rows(out / "bom.csv")}
    for key in ("transition_area_m2", "bottom_area_m2", "transition_volume_m3", "bottom_volume_m3"):
        assert float(bom["shell"][key]) == pytest.approx(q[key], abs=5e-4), key


def _axis_crossings(piece, L, T) -> list[tuple[np.ndarray, float]]:
    """Where the plane through ``L`` square to ``T`` crosses the read-back pipe's axis: each of
    its faces that is a torus (a rolled arc) or a cylinder (a straight) has its spine, a circle
    or a line, met by the plane, kept where that lies within the face's parameters; (point on
    the axis, the face's tube radius)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools
    from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Torus

    vec = lambda d: np.array([d.X(), d.Y(), d.Z()])  # noqa: E731
    out = []
    for f in piece.faces():
        s = BRepAdaptor_Surface(f.wrapped)
        u0, u1, v0, v1 = BRepTools.UVBounds_s(f.wrapped)
        if s.GetType() == GeomAbs_Torus:
            tor = s.Torus()
            ax = tor.Position()
            C, X, Y, R = vec(ax.Location()), vec(ax.XDirection()), vec(ax.YDirection()), tor.MajorRadius()
            a, b, c = R * X @ T, R * Y @ T, -(C - L) @ T  # a cos u + b sin u = c
            rho = math.hypot(a, b)
            if abs(c) > rho:
                continue
            for u in (math.atan2(b, a) + sgn * math.acos(c / rho) for sgn in (1.0, -1.0)):
                u = u0 + (u - u0) % (2 * math.pi)
                if u <= u1 + 1e-9:
                    out.append((C + R * (math.cos(u) * X + math.sin(u) * Y), tor.MinorRadius()))
        elif s.GetType() == GeomAbs_Cylinder:
            cyl = s.Cylinder()
            ax = cyl.Position()
            O, Z = vec(ax.Location()), vec(ax.Direction())
            if abs(Z @ T) < 1e-9:
                continue
            v = (L - O) @ T / (Z @ T)
            if v0 - 1e-9 <= v <= v1 + 1e-9:
                out.append((O + v * Z, cyl.Radius()))
    return out


def test_the_coping_projections_hold_at_every_division(bowl):
    """At every frame, the read-back pipes' axis where the frame's plane crosses it (their
    torus and cylinder faces' own parameters) and their outer radius: the pipe's front is the
    axis's offset inward of the lip plus that radius, its top the axis's height plus it,
    above the read-back deck's top."""
    build, _, _, solids = bowl
    fr = build.extras["frames"]
    z_deck = solids["deck"].bounding_box().max.Z
    pieces = [solids[n] for n in sorted(solids) if n.startswith("coping-")]
    forward, upward = [], []
    for L, T, N in zip(fr.points, fr.tangents, fr.inward):
        hits = [h for p in pieces for h in _axis_crossings(p, L, T)]
        r_out = max(r for _, r in hits)
        axis = min((a for a, r in hits if abs(r - r_out) < 1e-6), key=lambda a: np.linalg.norm(a - L))
        assert np.linalg.norm(axis - L) < 100.0
        forward.append((axis - L) @ N + r_out)
        upward.append(axis[2] + r_out - z_deck)
        assert 2 * r_out == pytest.approx(60.3, abs=1e-6)
    forward, upward = np.array(forward), np.array(upward)
    assert len(forward) == len(fr.s) > 0
    assert forward.min() >= 3.0 and forward.max() <= 12.0
    assert upward.min() >= 3.0 and upward.max() <= 30.0
    by = {f.rule: f for f in build.findings if f.rule in ("bowl.coping_forward", "bowl.coping_upward")}
    # the checks' worst values (read off the frames' plane sections) are these
    assert by["bowl.coping_forward"].measured == pytest.approx(forward[np.argmin(np.minimum(forward - 3, 12 - forward))],
                                                               abs=0.05)
    assert by["bowl.coping_upward"].measured == pytest.approx(upward[np.argmin(np.minimum(upward - 3, 30 - upward))],
                                                              abs=0.05)
