"""Label normalisation rules."""

from __future__ import annotations

import pytest

from fabkernel.motion import normalise, strip_prefix


@pytest.mark.parametrize(
    "raw,prefixes,expected",
    [
        ("Male:LFHD", ("Male:",), "LFHD"),
        ("male:LFHD", ("Male:",), "LFHD"),  # prefixes differ in case between files
        ("meinard:RSHO", (), "RSHO"),
        ("Dancer 2:C7", (), "C7"),
        ("LFHD", (), "LFHD"),
    ],
)
def test_strip_prefix(raw, prefixes, expected):
    assert strip_prefix(raw, prefixes) == expected


def test_aliases_virtual_and_unknown():
    lm = normalise(["S:LASI", "S:C7.", "S:110", "*0", "*17", "S:rbak", "S:Extra1", "S:LTIB"], ("S:",))
    assert lm.kept == ("LFWT", "C7", "T10", None, None, "RBAC", "EXTRA1", "LSHN")
    assert lm.purged == ("*0", "*17")
    assert lm.flagged == ("EXTRA1",)


def test_user_mapping_wins_and_can_drop():
    lm = normalise(["A:heel_left", "A:LHEE", "*3"], mapping={"heel_left": "LHEE", "A:LHEE": ""})
    assert lm.kept == ("LHEE", None, None)
    assert lm.purged == ("A:LHEE", "*3")


def test_duplicates_and_bad_targets_rejected():
    with pytest.raises(ValueError, match="both resolve to marker LFWT"):
        normalise(["LASI", "LFWT"])
    with pytest.raises(ValueError, match="not a marker of the vocabulary"):
        normalise(["X"], mapping={"X": "NOSE"})
