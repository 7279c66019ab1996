"""The bowl's checks (fabkernel.checks.bowl) and its concrete per element
(fabkernel.parts.shell.shell_quantities) on small made-up cases, without building the bowl: round
bowls of a few metres whose widths, falls, radii and areas have closed forms, boxes, and coping
rings made as tori, each placed to hold a rule or to break it."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fabkernel import tables
from fabkernel.checks import bowl as checks
from fabkernel.findings import Severity

THICKNESS = 200.0


def _round_bowl(lip_r: float, r: float, seat=True):
    from build123d import Edge

    from fabkernel.parts.shell import Seat, concrete_shell

    return concrete_shell(Edge.make_circle(lip_r), radius=r, thickness=THICKNESS, spacing=600.0, loft_tol=2.0,
                          seat=Seat(60.3, 7.0, 15.0, 5.0) if seat else None)


@pytest.fixture(scope="module")
def ok_bowl():
    """A round bowl every rule holds on: lip 1800 mm round, transition 1100, flat 1400 across."""
    from fabkernel.parts.shell import deck_slab

    shell = _round_bowl(1800.0, 1100.0)
    return shell, deck_slab(shell, width=1000.0, depth=150.0, edge_round=10.0)


@pytest.fixture(scope="module")
def tight_bowl():
    """Lip 1200 mm round, transition 900 (under EN 14974's 1000), no coping seat: flat 600 across."""
    return _round_bowl(1200.0, 900.0, seat=False)


def _only(findings, rule):
    got = [f for f in findings if f.rule == rule]
    assert got, rule
    return got


def _plan_r(f) -> float:
    return float(np.hypot(f.location[0], f.location[1]))


# --- flat width ---------------------------------------------------------------------------------


def test_a_flat_as_wide_as_the_radius_holds(ok_bowl):
    shell, _ = ok_bowl
    (f,) = checks.flat_width(shell.solid, shell.frames.level - 1100.0, 1100.0)
    assert f.severity is Severity.INFO and f.limit == 1100.0
    assert f.measured == pytest.approx(2 * (1800.0 - 1100.0), abs=2.0)  # the flat's diameter
    assert _plan_r(f) == pytest.approx(700.0, abs=2.0) and f.location[2] == pytest.approx(-1100.0)


def test_a_flat_narrower_than_the_radius_is_warned_along_its_long_sides():
    from build123d import Box

    slab = Box(3000.0, 800.0, 100.0)  # top at z = 50
    found = checks.flat_width(slab, 50.0, 1000.0)
    assert found and all(f.severity is Severity.WARNING and f.rule == "bowl.flat_width" for f in found)
    for f in found:
        assert abs(f.location[1]) == pytest.approx(400.0, abs=1e-6)  # on the long sides, none on the ends
        assert 800.0 - 1e-3 <= f.measured < 1000.0
        if abs(f.location[0]) < 1400.0:  # away from the corners: straight across
            assert f.measured == pytest.approx(800.0, abs=1e-3)
    sides = {np.sign(f.location[1]) for f in found}
    assert sides == {-1.0, 1.0}
    assert len(found) >= 2 * int(2800 // checks.FLAT_STEP_MM)


def test_a_shell_on_a_small_lip_warns_its_flat_all_round(tight_bowl):
    found = checks.flat_width(tight_bowl.solid, -900.0, 900.0)
    assert len(found) >= int(2 * math.pi * 300.0 // checks.FLAT_STEP_MM)
    assert all(f.severity is Severity.WARNING for f in found)
    assert [f.measured for f in found] == pytest.approx([600.0] * len(found), abs=2.0)


# --- free fall ----------------------------------------------------------------------------------


def test_one_metre_out_on_the_deck_nothing_falls(ok_bowl):
    shell, deck = ok_bowl
    (f,) = checks.free_fall(shell, deck, ground_mm=3000.0)  # the ground does not matter: 1 m out is deck
    assert f.severity is Severity.INFO and f.measured == 0.0 and f.limit == 1500.0
    assert _plan_r(f) == pytest.approx(2800.0, abs=1.0) and "deck" in f.parts


def test_a_narrow_deck_over_deep_ground_fails_at_every_division(tight_bowl):
    from fabkernel.parts.shell import deck_slab

    deck = deck_slab(tight_bowl, width=500.0, depth=150.0, edge_round=10.0)  # out to 1200 + 200 + 500
    found = checks.free_fall(tight_bowl, deck, ground_mm=2000.0)
    assert len(found) == len(tight_bowl.frames.s)
    for f in found:
        assert f.severity is Severity.FAIL and f.measured == pytest.approx(2000.0) and "ground" in f.parts
        assert _plan_r(f) == pytest.approx(2200.0, abs=1.0) and f.location[2] == pytest.approx(-2000.0)
    (held,) = checks.free_fall(tight_bowl, deck, ground_mm=1000.0)
    assert held.severity is Severity.INFO and held.measured == pytest.approx(1000.0)


def test_one_metre_out_over_the_bowl_again_falls_to_its_riding_face(ok_bowl, tight_bowl):
    """Frames turned round, so that 1 m "out" lies inside the bowl: over the tight bowl's flat
    (900 down) and over the other's transition, 100 mm short of the arc's centre (its arc
    sqrt(1100^2 - 100^2) down)."""
    from dataclasses import replace

    from build123d import Box, Location

    far = Box(100.0, 100.0, 10.0).moved(Location((20000.0, 0.0, -5.0)))  # a deck nowhere near
    for shell, drop in ((tight_bowl, 900.0), (ok_bowl[0], math.sqrt(1100.0**2 - 100.0**2))):
        fr = shell.frames
        turned = replace(shell, frames=replace(fr, inward=-fr.inward))
        (f,) = checks.free_fall(turned, far, ground_mm=5000.0)
        assert f.severity is Severity.INFO and f.parts == ("shell",)
        assert f.measured == pytest.approx(drop, abs=2.0) and f.location[2] == pytest.approx(-f.measured)


# --- coping -------------------------------------------------------------------------------------


def _ring(lip_r: float, od: float, forward: float, upward: float, wall: float = 4.0):
    """A coping pipe round a circular lip as a hollow torus: its front ``forward`` inside the
    lip, its top ``upward`` above z = 0."""
    from build123d import Location, Solid

    major = lip_r - forward + od / 2.0
    z = upward - od / 2.0
    outer = Solid.make_torus(major, od / 2.0).moved(Location((0, 0, z)))
    inner = Solid.make_torus(major, od / 2.0 - wall).moved(Location((0, 0, z)))
    return outer.cut(inner).solids()[0]


@pytest.fixture(scope="module")
def lip_frames():
    from build123d import Edge

    from fabkernel.forms.transition import transition_frames

    return transition_frames(Edge.make_circle(1800.0), 1100.0, 600.0)


@pytest.mark.parametrize("od, forward, upward, broken", [
    (60.3, 7.0, 15.0, ()),
    (60.3, 14.0, 15.0, ("bowl.coping_forward",)),  # too far out over the riding face
    (60.3, 2.0, 15.0, ("bowl.coping_forward",)),
    (60.3, 7.0, 35.0, ("bowl.coping_upward",)),
    (48.3, 7.0, 1.0, ("bowl.coping_upward",)),
    (33.7, 7.0, 15.0, ("bowl.coping_od",)),
])
def test_the_coping_is_measured_in_every_frame(lip_frames, od, forward, upward, broken):
    pipe = _ring(1800.0, od, forward, upward)
    cuts = checks.coping_cuts([pipe], ["coping-01"], lip_frames, 0.0)
    assert [c.frame for c in cuts] == list(range(len(lip_frames.s)))
    found = (checks.coping_forward(cuts, len(lip_frames.s)) + checks.coping_upward(cuts, len(lip_frames.s))
             + checks.coping_od(cuts))
    want = {"bowl.coping_forward": forward, "bowl.coping_upward": upward, "bowl.coping_od": od}
    for rule, value in want.items():
        got = _only(found, rule)
        if rule in broken:
            assert len(got) == len(lip_frames.s) and all(f.severity is Severity.FAIL for f in got), rule
        else:
            assert len(got) == 1 and got[0].severity is Severity.INFO, rule
        assert all(f.parts == ("coping-01",) for f in got)
        assert [f.measured for f in got] == pytest.approx([value] * len(got), abs=0.02), rule
        assert all(_plan_r(f) == pytest.approx(1800.0, abs=1e-6) for f in got)


def test_frames_the_coping_misses_are_breaches(lip_frames):
    from build123d import Box

    pipe = _ring(1800.0, 60.3, 7.0, 15.0)
    half = pipe.cut(Box(8000, 4000, 400).moved(__import__("build123d").Location((0, -2000, 0)))).solids()[0]  # y > 0
    cuts = checks.coping_cuts([half], ["coping-01"], lip_frames, 0.0)
    missed = [i for i, p in enumerate(lip_frames.points) if p[1] < -1.0]
    assert missed and not {c.frame for c in cuts} & set(missed)
    found = checks.coping_forward(cuts, len(lip_frames.s))
    assert len([f for f in found if f.severity is Severity.FAIL]) >= len(missed)


# --- the deck's edge ----------------------------------------------------------------------------


def test_the_decks_round_is_read_off_its_face(ok_bowl):
    _, deck = ok_bowl
    (f,) = checks.edge_round(deck)
    assert f.severity is Severity.INFO and f.measured == pytest.approx(10.0, abs=0.05) and f.limit == 3.0
    assert _plan_r(f) > 1800.0 + THICKNESS + 1000.0 - 10.0 - 1.0  # on the outer edge


def test_a_sharp_or_too_tight_edge_fails():
    from build123d import Box

    box = Box(2000.0, 1000.0, 150.0)
    top = box.edges().group_by()[-1]
    tight = box.fillet(2.0, top)
    found = checks.edge_round(tight)
    assert found and all(f.severity is Severity.FAIL for f in found)
    assert min(f.measured for f in found) == pytest.approx(2.0, abs=0.01)
    assert all(f.location[2] >= 75.0 - 2.0 - 1e-6 for f in found)
    (sharp,) = checks.edge_round(box)
    assert sharp.severity is Severity.FAIL and sharp.measured == 0.0
    (ok,) = checks.edge_round(box.fillet(5.0, top))
    assert ok.severity is Severity.INFO and ok.measured == pytest.approx(5.0, abs=0.01)


# --- the transition's radius --------------------------------------------------------------------


def test_a_radius_within_the_wall_ramps_holds(ok_bowl):
    shell, _ = ok_bowl
    found = checks.arc_radius(shell)
    (en,) = _only(found, "bowl.arc_radius")
    (thesis,) = _only(found, "bowl.arc_radius_thesis")
    assert en.severity is thesis.severity is Severity.INFO
    assert en.measured == pytest.approx(1100.0, rel=2e-3) and en.limit == 1000.0
    assert thesis.measured == pytest.approx(1100.0, rel=2e-3) and thesis.limit == 2500.0


def test_a_radius_under_the_wall_ramps_fails_at_every_frame(tight_bowl):
    found = _only(checks.arc_radius(tight_bowl), "bowl.arc_radius")
    assert len(found) == len(tight_bowl.frames.s) * len(checks.ARC_SHARES)
    assert all(f.severity is Severity.FAIL and f.limit == 1000.0 for f in found)
    assert [f.measured for f in found] == pytest.approx([900.0] * len(found), rel=2e-3)
    # each place on the riding arc: 900 from its frame's arc centre (the lip 900 in, at its height)
    for f in found:
        d = np.hypot(_plan_r(f) - (1200.0 - 900.0), f.location[2])
        assert d == pytest.approx(900.0, abs=2.0)


def test_a_radius_over_the_theses_is_warned():
    shell = _round_bowl(3200.0, 2600.0, seat=False)
    found = checks.arc_radius(shell)
    assert _only(found, "bowl.arc_radius")[0].severity is Severity.INFO
    over = _only(found, "bowl.arc_radius_thesis")
    assert len(over) == len(shell.frames.s) * len(checks.ARC_SHARES)
    assert all(f.severity is Severity.WARNING and f.measured == pytest.approx(2600.0, rel=2e-3) for f in over)


# --- all of them, and the rows ------------------------------------------------------------------

RULES = ("bowl.flat_width", "bowl.free_fall", "bowl.coping_forward", "bowl.coping_upward", "bowl.coping_od",
         "bowl.edge_round", "bowl.arc_radius", "bowl.arc_radius_thesis")


def test_every_check_reports_once_where_it_holds(ok_bowl):
    shell, deck = ok_bowl
    pipe = _ring(1800.0, 60.3, 7.0, 15.0)
    found = checks.bowl_checks(shell, deck, [pipe], ["coping-01"], ground_mm=0.0)
    assert sorted(f.rule for f in found) == sorted(RULES)
    assert all(f.severity is Severity.INFO and f.location is not None for f in found)


def test_the_rows_state_the_ranges_the_checks_hold_to():
    from fabkernel.parts.coping import FORWARD_RANGE_MM, UPWARD_RANGE_MM

    spans = {"bowl.coping_forward": FORWARD_RANGE_MM, "bowl.coping_upward": UPWARD_RANGE_MM,
             "bowl.arc_radius": checks.ARC_RANGE_MM}
    for rule in RULES:
        row = tables.rule(rule)
        assert row.unit == "mm" and row.source.strip()
        if rule in spans:
            lo, hi = (float(x) for x in re.search(r"(\d+)-(\d+) mm", row.title).groups())
            assert (lo, hi) == spans[rule] and row.limit is None
    assert tables.rule("bowl.free_fall").limit == 1500.0 and tables.rule("bowl.coping_od").limit == 40.0
    assert tables.rule("bowl.edge_round").limit == 3.0 and tables.rule("bowl.flat_width").severity == "warning"


# --- concrete per element -----------------------------------------------------------------------


def test_the_transition_and_the_bottom_have_their_closed_form_concrete(tight_bowl):
    """Lip R, radius r, thickness t, no seat: the riding arc swept round the circle (Pappus,
    2 pi r ((R - r) pi / 2 + r)), the flat a disc of R - r, the wall the quarter annulus swept
    (2 pi ((R - r) pi / 4 ((r + t)^2 - r^2) + ((r + t)^3 - r^3) / 3))."""
    from fabkernel.model import mesh_volume
    from fabkernel.parts.shell import shell_quantities

    R, r, t = 1200.0, 900.0, THICKNESS
    vol = mesh_volume(tight_bowl.solid)
    q = shell_quantities(tight_bowl, vol)
    ride = 2 * math.pi * r * ((R - r) * math.pi / 2 + r)
    flat = math.pi * (R - r) ** 2
    wall = 2 * math.pi * ((R - r) * math.pi / 4 * ((r + t) ** 2 - r * r) + ((r + t) ** 3 - r**3) / 3)
    assert q["transition_area_m2"] == pytest.approx(ride / 1e6, rel=2e-3)
    assert q["bottom_area_m2"] == pytest.approx(flat / 1e6, rel=2e-3)
    assert q["riding_area_m2"] == pytest.approx(q["transition_area_m2"] + q["bottom_area_m2"], rel=1e-12)
    assert q["bottom_volume_m3"] == pytest.approx(flat * t / 1e9, rel=2e-3)
    assert q["transition_volume_m3"] == pytest.approx(wall / 1e9, rel=3e-3)
    assert q["transition_volume_m3"] + q["bottom_volume_m3"] == pytest.approx(vol / 1e9, rel=1e-12)
