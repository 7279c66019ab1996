"""A footing ring (a sphere cut by two heel tubes and the post's socket) that OCC checks as
valid came back from the STEP file invalid and 60 % too large: its sphere face lost a hole on
the way. The ring is kept here as it was made (BRep, gzipped); the footing now tries the next
turn of its sphere until the ring survives a STEP round trip."""

from __future__ import annotations

from pathlib import Path

from _brep import read_brep_gz

DATA = Path(__file__).parent / "data" / "ring_lost_in_step.brep.gz"


def _ring():
    return read_brep_gz(DATA)


def test_the_round_trip_check_sees_the_lost_face():
    from build123d import Solid

    from fabkernel.model import precise_volume, round_trips, shape_is_valid

    ring = _ring()
    assert shape_is_valid(ring) and 9.7e5 < precise_volume(ring) < 9.8e5  # valid in memory
    assert not round_trips(ring)
    assert round_trips(Solid.make_sphere(50.0))
