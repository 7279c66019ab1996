"""A footing ring (a sphere cut by two heel tubes and the post's socket) that OCC checks as
valid came back from the STEP file invalid and 60 % too large: its sphere face lost a hole on
the way. The ring is kept here as it was made (BRep, gzipped). The hole was lost with the
p-curves the writer then wrote beside each edge's 3D curve; the writer now writes the 3D curves
only (the reader projects them onto their faces again), and the ring comes back whole. The
footing still tries the next turn of its sphere when a ring does not survive a STEP round trip;
that the round-trip check sees such a failure is shown on the panel OCC's reader turns inside
out (tests/regressions/data/panel_read_inside_out.brep.gz)."""

from __future__ import annotations

from pathlib import Path

from _brep import read_brep_gz

DATA = Path(__file__).parent / "data" / "ring_lost_in_step.brep.gz"
PANEL = Path(__file__).parent / "data" / "panel_read_inside_out.brep.gz"


def test_the_ring_comes_back_whole_written_without_p_curves():
    from build123d import Solid

    from fabkernel.model import precise_volume, round_trips, shape_is_valid

    ring = read_brep_gz(DATA)
    assert shape_is_valid(ring) and 9.7e5 < precise_volume(ring) < 9.8e5  # valid in memory
    assert round_trips(ring)
    assert round_trips(Solid.make_sphere(50.0))


def test_the_round_trip_check_sees_a_solid_read_back_inside_out():
    from fabkernel.model import round_trips, shape_is_valid

    panel = read_brep_gz(PANEL)
    assert shape_is_valid(panel)
    assert not round_trips(panel)
