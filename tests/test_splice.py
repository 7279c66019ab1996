"""Stock lengths and splices: bent tubes cut on their straights into pieces no longer than the
stock, and the internal sleeve that joins two pieces again.

Every check measures from the original centreline's own bends (tangent points, arc lengths) or a
closed form, never from the splitter's intermediate values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel import tables
from fabkernel.curves.bending import centreline_from_ips, line_arc_centreline
from fabkernel.curves.splitting import piece_at, splice_straight_mm, split_centreline
from fabkernel.errors import InputError
from fabkernel.model import GROUND, Joint, Model, Part, precise_volume, shape_is_valid
from fabkernel.parts.splice import make_splice, splice_pieces, splice_size

SECTION = "48.3x3.2"
OD = 48.3
CLR = 3 * OD
GRIP, TAIL = 2 * OD, OD  # the bend table's default allowances
#: what a splice needs each side: half the sleeve (1.5 OD) + a clamp (2 OD)
NEED = 3.5 * OD


def long_tube():
    """Three bends spread along about 20.8 m (straights 4.95, 4.90, 4.19 and 6.55 m)."""
    ips = [[0, 0, 0], [5000, 0, 0], [9000, 3000, 0], [13000, 3000, 1500], [19500, 2000, 1500]]
    return centreline_from_ips(ips, clr=CLR, od=OD, section=SECTION)


def zigzag(x0: float, n: int, pitch: float = 400.0, amp: float = 300.0):
    """IPs of a planar zigzag of n bends, every straight 283 mm: too short for a splice."""
    return [[x0 + pitch * i, amp * (i % 2), 0.0] for i in range(1, n + 1)]


def straights_of(cl):
    """The original's straights as (start point, end point, arc length at start, at end), from
    its bends' tangent points."""
    ends = [np.asarray(cl.ips[0])] + [p for b in cl.bends for p in (np.asarray(b.start), np.asarray(b.end))]
    ends.append(np.asarray(cl.ips[-1]))
    out, s = [], 0.0
    for k in range(len(cl.bends) + 1):
        a, b = ends[2 * k], ends[2 * k + 1]
        out.append((a, b, s, s + float(np.linalg.norm(b - a))))
        s += float(np.linalg.norm(b - a)) + (cl.bends[k].arc_length if k < len(cl.bends) else 0.0)
    return out


def where_on_straights(cl, p):
    """(straight index, arc length of p, straight before p, straight after p) for a point on one of
    cl's straights, else None (p in a bend or off the tube)."""
    for k, (a, b, s0, _) in enumerate(straights_of(cl)):
        ab = b - a
        length = float(np.linalg.norm(ab))
        t = float((p - a) @ ab) / length if length else 0.0
        if -1e-6 <= t <= length + 1e-6 and np.linalg.norm(a + ab * t / max(length, 1e-300) - p) < 1e-6:
            return k, s0 + t, t, length - t
    return None


def check_split(cl, pieces, stock, need=NEED):
    """Every property a split must have, measured on the original."""
    for p in pieces:
        table = p.bend_table()
        assert table.cut_length_mm <= stock + 1e-6
        assert np.abs(table.to_ips() - p.ips).max() < 1e-6
        assert p.clr == cl.clr and p.od == cl.od and p.section == cl.section
    for a, b in zip(pieces, pieces[1:]):
        assert np.array_equal(a.ips[-1], b.ips[0])  # exactly the same point
    assert np.array_equal(pieces[0].ips[0], cl.ips[0]) and np.array_equal(pieces[-1].ips[-1], cl.ips[-1])
    assert sum(p.length for p in pieces) == pytest.approx(cl.length, abs=1e-6)
    assert sum(p.n_bends for p in pieces) == cl.n_bends
    cuts = []
    for a in pieces[:-1]:
        at = where_on_straights(cl, a.ips[-1])
        assert at is not None, "a cut must lie on a straight of the original, never in a bend"
        _, s, before, after = at
        assert before >= need - 1e-6 and after >= need - 1e-6
        cuts.append(s)
    # two cuts on one straight: their sleeves and clamp zones do not meet
    assert all(b - a >= 2 * need - 1e-6 for a, b in zip(cuts, cuts[1:]))
    return cuts


def fewest_pieces(cl, stock, need=NEED):
    """Reference count: jump from the start to the farthest place a cut may go, until the end is
    in reach (optimal for this covering problem), from the original's straights and the bend
    table's default allowances (2 OD grip, 1 OD tail)."""
    span = stock - 3 * cl.od
    places = [(s0 + need, s1 - need) for _, _, s0, s1 in straights_of(cl) if s1 - s0 >= 2 * need]
    at, n = 0.0, 1
    while at + span < cl.length:
        reach = [min(hi, at + span) for lo, hi in places if lo <= at + span and min(hi, at + span) > at]
        assert reach, "stuck"
        at, n = max(reach), n + 1
    return n


# --- the split ----------------------------------------------------------------------------------


def test_splice_straight_is_half_the_sleeve_and_a_clamp():
    assert splice_straight_mm(OD) == pytest.approx(NEED)
    assert tables.figure("splice_sleeve_each_side_x_od") * OD + tables.CLAMP_FACTOR * OD == pytest.approx(NEED)
    assert splice_straight_mm(OD, clamp=200.0) == pytest.approx(1.5 * OD + 200.0)


@pytest.mark.parametrize("stock, count", [(12000, 2), (6000, 4)])
def test_long_tube_is_split_on_straights_into_the_fewest_pieces(stock, count):
    cl = long_tube()
    cut = cl.bend_table().cut_length_mm
    assert cut > stock
    pieces = split_centreline(cl, stock, name="long")
    check_split(cl, pieces, stock)
    # here the plain bound is reached: ceil(total cut / stock) pieces
    assert len(pieces) == count == math.ceil(cut / stock) == fewest_pieces(cl, stock)


def test_two_pieces_meet_as_near_the_middle_as_the_straights_allow():
    """With two pieces the most even split puts the cut nearest half the length that leaves the
    splice straight on both sides."""
    cl = long_tube()
    pieces = split_centreline(cl, 12000)
    places = [(s0 + NEED, s1 - NEED) for _, _, s0, s1 in straights_of(cl) if s1 - s0 >= 2 * NEED]
    half = cl.length / 2
    best = min((min(max(half, lo), hi) for lo, hi in places), key=lambda c: abs(c - half))
    assert pieces[0].length == pytest.approx(best, abs=1e-6)


def test_six_metre_pieces_are_even_where_the_straights_allow():
    """The longest of 4 pieces is as short as it can be: the first cut cannot come before the
    second straight's start + the splice straight, so the first piece is the longest, and the
    others share the rest."""
    cl = long_tube()
    pieces = split_centreline(cl, 6000)
    s1_start = straights_of(cl)[1][2]
    even = cl.length / 4
    assert s1_start + NEED > even  # the even cut would fall in the first bend's splice zone
    assert pieces[0].length == pytest.approx(s1_start + NEED, abs=1e-6)
    assert max(p.length for p in pieces) == pytest.approx(pieces[0].length, abs=1e-6)
    rest = [p.length for p in pieces[1:]]
    assert max(rest) - min(rest) < 10.0


def test_each_piece_carries_its_own_allowances_so_more_pieces_than_ceil():
    """11.8 m of straight tube cut for 6 m stock: the whole tube needs 11.94 m of stock, so
    ceil(11945 / 6000) = 2, but two pieces carry two grips and two tails: 12.09 m > 12 m."""
    cl = centreline_from_ips([[0, 0, 0], [11800, 0, 0]], clr=CLR, od=OD, section=SECTION)
    total = cl.bend_table().cut_length_mm
    assert math.ceil(total / 6000) == 2
    assert 2 * (GRIP + TAIL) + cl.length > 2 * 6000
    pieces = split_centreline(cl, 6000)
    check_split(cl, pieces, 6000)
    assert len(pieces) == 3 == math.ceil(cl.length / (6000 - GRIP - TAIL))
    assert max(p.length for p in pieces) - min(p.length for p in pieces) < 1e-6  # a straight: equal thirds


def test_bends_where_the_even_cut_would_go_need_one_more_piece():
    """11 m with a cluster of short straights from about 4.3 to 7.0 m: ceil says 2 pieces of 6 m
    stock, but the cut of a 2-piece split would have to fall in the cluster, so 3."""
    ips = [[0, 0, 0]] + zigzag(4200.0, 7) + [[11000, 300, 0]]
    cl = centreline_from_ips(ips, clr=CLR, od=OD, section=SECTION)
    span = 6000 - GRIP - TAIL
    assert math.ceil(cl.bend_table().cut_length_mm / 6000) == 2
    st = straights_of(cl)
    # where a 2-piece cut would have to be: [L - span, span]; no straight has room there
    lo, hi = cl.length - span, span
    assert all(s1 - NEED < lo or s0 + NEED > hi for _, _, s0, s1 in st if s1 - s0 >= 2 * NEED)
    pieces = split_centreline(cl, 6000)
    check_split(cl, pieces, 6000)
    assert len(pieces) == 3 == fewest_pieces(cl, 6000)


@pytest.mark.parametrize("seed", range(6))
def test_random_tubes_split_into_the_fewest_pieces(seed):
    rng = np.random.default_rng(seed)
    dirs = [np.array([1.0, 0.0, 0.0])]
    for _ in range(int(rng.integers(3, 9))):  # bends of 5-120 degrees
        while True:
            e = rng.normal(size=3)
            e /= np.linalg.norm(e)
            if 5.0 < math.degrees(math.acos(np.clip(e @ dirs[-1], -1, 1))) < 120.0:
                break
        dirs.append(e)
    t = [0.0] + [CLR * math.tan(math.acos(np.clip(a @ b, -1, 1)) / 2) for a, b in zip(dirs, dirs[1:])] + [0.0]
    pts = [np.zeros(3)]
    for k, d in enumerate(dirs):  # straights of 0.1-5 m
        pts.append(pts[-1] + d * (t[k] + t[k + 1] + rng.uniform(100.0, 5000.0)))
    cl = centreline_from_ips(np.asarray(pts), clr=CLR, od=OD, section=SECTION)
    for stock in (6000, 12000):
        try:
            pieces = split_centreline(cl, stock)
        except InputError as exc:  # then some stretch with no room for a cut is longer than a piece
            assert "cannot be split" in str(exc)
            continue
        check_split(cl, pieces, stock)
        assert len(pieces) == fewest_pieces(cl, stock)


def test_a_tube_that_fits_comes_back_whole():
    cl = centreline_from_ips([[0, 0, 0], [3000, 0, 0], [3000, 2000, 0]], clr=CLR, od=OD, section=SECTION)
    assert split_centreline(cl, 6000) == [cl]


def test_unsplittable_stretch_names_tube_stretch_and_stock():
    """A zigzag of 20 bends over 8 m: no straight in it has room for a splice, and the stretch is
    longer than a piece of 6 m stock may be."""
    ips = [[0, 0, 0]] + zigzag(2000.0, 20) + [[13000, 0, 0]]
    cl = centreline_from_ips(ips, clr=CLR, od=OD, section=SECTION)
    places = [(s0 + NEED, s1 - NEED) for _, _, s0, s1 in straights_of(cl) if s1 - s0 >= 2 * NEED]
    gaps = [(a[1], b[0]) for a, b in zip(places, places[1:]) if b[0] - a[1] > 6000 - GRIP - TAIL]
    assert len(gaps) == 1
    e, g = gaps[0]  # the last place for a cut before the zigzag, the first after it
    assert e == pytest.approx(cl.straights[0] - NEED)
    with pytest.raises(InputError, match=rf"tube LWRA: cannot be split for 6000 mm stock: from s={e:.0f} to s={g:.0f} mm"):
        split_centreline(cl, 6000, name="LWRA")
    check_split(cl, split_centreline(cl, 12000), 12000)  # 12 m stock bridges it


@pytest.mark.parametrize("kwargs, word", [({"max_cut_mm": -1}, "max_cut_mm"), ({"max_cut_mm": float("nan")}, "max_cut_mm"),
                                          ({"max_cut_mm": 300}, "longer stock"), ({"grip": -1}, "grip"),
                                          ({"min_straight_each_side": -5}, "min_straight")])
def test_bad_input_is_named(kwargs, word):
    args = {"max_cut_mm": 6000}
    args.update(kwargs)
    with pytest.raises(InputError, match=word):
        split_centreline(long_tube(), args.pop("max_cut_mm"), **args)


def test_piece_at_names_the_piece_a_point_lands_on():
    cl = long_tube()
    pieces = split_centreline(cl, 6000)
    bounds = np.cumsum([0.0] + [p.length for p in pieces])
    for k, (a, b, s0, s1) in enumerate(straights_of(cl)):
        for t in np.linspace(0.05, 0.95, 7):
            s = s0 + t * (s1 - s0)
            p = a + (b - a) * t
            side = np.cross(b - a, [0.0, 0.0, 1.0])
            side = side / np.linalg.norm(side) if np.linalg.norm(side) > 0 else np.array([0.0, 1.0, 0.0])
            q = p + side * OD / 2  # on the tube's surface, where a bar lands
            want = int(np.searchsorted(bounds, s, side="right") - 1)
            if min(abs(s - bounds[1:-1])) > OD:  # not at a cut: one piece is nearest
                assert piece_at(pieces, p) == want == piece_at(pieces, q)
    assert piece_at(pieces, pieces[1].ips[0]) == 0  # at a cut: the earlier piece


# --- a real design curve ----------------------------------------------------------------------


def test_real_design_curve_splits(cmu_path):
    """The right wrist of CMU 85_02 as a design curve, placed at scale 3 (the path's range allows
    4), bent as the climber bends its lower edges (76.1 mm, 40 mm tolerance): 11.4 m of cut, 3
    pieces of 6 m stock (no straight has room for the cut that 2 pieces would need), 1 of 12 m."""
    from conftest import load_benchmark

    bench = load_benchmark("bench_bending")
    design = bench._design_curve(bench._thesis_points(cmu_path)["RWRA"]) * 3.0
    cl = line_arc_centreline(design, section="76.1x4.0", tol_bend=40.0)
    need = splice_straight_mm(76.1)
    cut = cl.bend_table().cut_length_mm
    assert 6000 < cut <= 12000
    pieces = split_centreline(cl, 6000, name="RWRA")
    cuts = check_split(cl, pieces, 6000, need)
    assert len(pieces) == len(cuts) + 1 == fewest_pieces(cl, 6000, need) == 3
    assert math.ceil(cut / 6000) == 2
    assert split_centreline(cl, 12000) == [cl]


# --- the splice ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["33.7x2.5", "42.4x3.2", "48.3x3.2", "60.3x3.0", "76.1x4.0", "88.9x3.2", "114.3x3.6"])
def test_sleeve_is_the_largest_section_that_slides_into_the_bore(name):
    tube = tables.chs(name)
    size = splice_size(tube)
    bore = tube.od - 2 * tube.wall
    assert size.sleeve.od < bore
    # worst case (EN 10219-2): tube OD -1 % (>= 0.5 mm) with wall +10 % against sleeve OD +1 %
    tol = lambda d: min(max(0.01 * d, 0.5), 10.0)  # noqa: E731
    wall = tube.wall * 1.1 if tube.wall <= 5 else tube.wall + 0.5
    worst = lambda s: tube.od - tol(tube.od) - 2 * wall - (s.od + tol(s.od))  # noqa: E731
    assert worst(size.sleeve) >= tables.figure("splice_sleeve_fit_mm") - 1e-9
    assert size.worst_play == pytest.approx(worst(size.sleeve))
    larger = [s for s in tables.sections() if s.od > size.sleeve.od]
    assert all(worst(s) < tables.figure("splice_sleeve_fit_mm") for s in larger)
    assert size.sleeve.wall == max(s.wall for s in tables.sections() if s.od == size.sleeve.od)
    assert size.length == pytest.approx(3.0 * tube.od)
    assert size.length / 2 + tables.CLAMP_FACTOR * tube.od == pytest.approx(splice_straight_mm(tube.od))


@pytest.mark.parametrize("name", ["21.3x2.0", "26.9x2.0", "26.9x3.2"])
def test_no_sleeve_fits_the_smallest_tubes(name):
    with pytest.raises(InputError, match=rf"splice of tube {name}: no section"):
        splice_size(name)


def test_sleeve_part_volume_mass_and_joints():
    cl = long_tube()
    pieces = split_centreline(cl, 12000)
    sp = make_splice(pieces[0], pieces[1], SECTION, a_id="tube-L-1", b_id="tube-L-2", id="splice-L-1")
    part, size = sp.sleeve, sp.size
    s = size.sleeve
    closed = math.pi * (s.radius**2 - s.inner_radius**2) * 3.0 * OD
    assert shape_is_valid(part.shape)
    assert precise_volume(part.shape) == pytest.approx(closed, rel=1e-9)
    assert part.family == "splice_sleeve" and part.section == s.name == "33.7x4.0"
    assert part.material == tables.material("steel_chs").name and part.colour == tables.colour("splice_sleeve")
    assert part.quantities["cut_length_mm"] == pytest.approx(3.0 * OD)
    assert part.quantities["mass_kg"] == pytest.approx(s.mass_kg_per_m * 3.0 * OD / 1000)
    assert part.quantities["count"] == 1
    # centred on the cut, along the straight
    c = part.shape.center()
    assert np.linalg.norm(np.array([c.X, c.Y, c.Z]) - pieces[0].ips[-1]) < 1e-6
    d = pieces[0].ips[-1] - pieces[0].ips[-2]
    assert np.allclose(sp.direction, d / np.linalg.norm(d))
    assert {(j.a, j.b, j.kind) for j in sp.joints} == {("tube-L-1", "tube-L-2", "weld"), ("splice-L-1", "tube-L-1", "weld"),
                                                      ("splice-L-1", "tube-L-2", "weld")}
    assert next(j for j in sp.joints if j.a == "tube-L-1").location == pytest.approx(tuple(pieces[0].ips[-1]))
    # the joints make one structure of pieces and sleeve: a Model takes them, each part reaches the ground
    tubes = [Part(f"tube-L-{k + 1}", "edge_tube", "steel", None) for k in range(2)]
    model = Model("m", tuple(tubes) + (part,), joints=sp.joints + (Joint("tube-L-1", GROUND, "bears"),))
    linked = {GROUND}
    for _ in range(3):
        linked |= {x for j in model.joints for x in (j.a, j.b) if j.a in linked or j.b in linked}
    assert {p.id for p in model.parts} <= linked


def test_splices_between_all_pieces_and_misuse():
    cl = long_tube()
    pieces = split_centreline(cl, 6000)
    ids = [f"tube-L-{k + 1}" for k in range(len(pieces))]
    sps = splice_pieces(pieces, SECTION, ids)
    assert [s.sleeve.id for s in sps] == [f"splice-tube-L-{k + 1}" for k in range(len(pieces) - 1)]
    for k, s in enumerate(sps):
        assert np.array_equal(np.asarray(s.point), pieces[k].ips[-1])
    with pytest.raises(InputError, match="consecutive"):
        make_splice(pieces[0], pieces[2], SECTION, a_id="a", b_id="c", id="s")
    with pytest.raises(InputError, match="id"):
        make_splice(pieces[0], pieces[1], SECTION, a_id="a", b_id="b", id="splice 1")
    with pytest.raises(InputError, match="ids"):
        splice_pieces(pieces, SECTION, ids[:-1])
    # a piece cut closer to its bend than half the sleeve: refused
    a = centreline_from_ips([[0, 0, 0], [1000, 0, 0]], clr=CLR, od=OD)
    b = centreline_from_ips([[1000, 0, 0], [1100, 0, 0], [1600, 500, 0]], clr=CLR, od=OD)
    assert b.straights[0] < 1.5 * OD
    with pytest.raises(InputError, match="straight at the cut"):
        make_splice(a, b, SECTION, a_id="a", b_id="b", id="s")


@pytest.mark.slow
def test_sleeve_sits_in_the_bore_and_shares_no_steel_with_the_tube():
    """Boolean common of the sleeve with each swept piece is zero; with each piece's bore (a rod
    of the inside diameter along its centreline) the two commons add up to the whole sleeve."""
    from fabkernel.parts import common_volume
    from fabkernel.parts.tube import sweep_envelope, sweep_tube

    cl = long_tube()
    pieces = split_centreline(cl, 6000)
    sec = tables.chs(SECTION)
    for k in (0, 1):
        a, b = pieces[k], pieces[k + 1]
        sp = make_splice(a, b, sec, a_id="a", b_id="b", id="s")
        vol = precise_volume(sp.sleeve.shape)
        for piece in (a, b):
            assert common_volume(sp.sleeve.shape, sweep_tube(piece, sec)) <= 1e-6 * vol
        inside = sum(common_volume(sp.sleeve.shape, sweep_envelope(piece, sec.od - 2 * sec.wall)) for piece in (a, b))
        assert inside == pytest.approx(vol, rel=1e-6)


def test_cuts_keep_out_of_the_places_given():
    """A cut never lands inside an ``avoid`` interval (where bars will be welded), and without
    room outside them the split says so."""
    from fabkernel.curves import centreline_from_ips, split_centreline
    from fabkernel.errors import InputError
    from fabkernel import tables

    sec = tables.chs("76.1x4.0")
    cl = centreline_from_ips([(0, 0, 0), (9000, 0, 0), (9000, 9000, 0)], clr=3 * sec.od, clamp=2 * sec.od, section=sec)
    free = split_centreline(cl, 12000)
    s_free = free[0].length
    avoid = [(s_free - 500.0, s_free + 500.0)]
    kept = split_centreline(cl, 12000, avoid=avoid)
    s = kept[0].length
    assert len(kept) == len(free) == 2 and not (avoid[0][0] <= s <= avoid[0][1])
    with pytest.raises(InputError):
        split_centreline(cl, 12000, avoid=[(0.0, cl.length)])
