"""EN 10219 CHS table and bending-die defaults."""

from __future__ import annotations

import dataclasses
import math
from importlib import resources

import pytest

from fabkernel import tables
from fabkernel.errors import InputError

REQUIRED_ODS = (21.3, 26.9, 33.7, 42.4, 48.3, 60.3, 76.1, 88.9, 114.3, 139.7, 168.3)


def test_table_has_the_common_sizes_with_two_or_three_walls():
    ods = tables.ods()
    assert set(REQUIRED_ODS) <= set(ods)
    for od in REQUIRED_ODS:
        walls = [s.wall for s in tables.sections() if s.od == od]
        assert 2 <= len(walls) <= 3


def test_csv_names_its_source_and_units():
    text = resources.files("fabkernel.tables").joinpath("en10219_chs.csv").read_text()
    first, header = text.splitlines()[:2]
    assert first.startswith("#") and "EN 10219" in first and "7850" in first
    assert header.split(",") == ["designation", "od_mm", "wall_mm", "mass_kg_per_m"]


def test_mass_is_steel_density_times_area():
    for s in tables.sections():
        expect = 7850.0 * math.pi * s.wall * (s.od - s.wall) * 1e-6
        assert s.mass_kg_per_m == pytest.approx(expect, abs=6e-4)
    assert tables.chs("42.4x3.2").mass_kg_per_m == pytest.approx(3.09, abs=0.01)


def test_lookup_by_name_and_size_is_the_same_immutable_record():
    a = tables.chs("42.4x3.2")
    b = tables.chs(42.4, 3.2)
    assert a is b
    assert a.name == "42.4x3.2" and a.radius == pytest.approx(21.2) and a.inner_radius == pytest.approx(18.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.od = 50.0  # type: ignore[misc]
    assert isinstance(tables.sections(), tuple)


def test_unknown_size_lists_the_valid_ones():
    with pytest.raises(InputError) as e:
        tables.chs("42.4x9.9")
    assert "42.4x9.9" in str(e.value) and "42.4x3.2" in str(e.value) and "168.3x6.3" in str(e.value)
    with pytest.raises(InputError):
        tables.chs("forty-two")
    with pytest.raises(InputError):
        tables.chs(42.4)  # od without wall


def test_snap_to_nearest_real_section():
    assert tables.snap(45.0).od == 42.4
    assert tables.snap(45.0).wall == 3.2  # middle wall of 2.5 / 3.2 / 4.0
    assert tables.snap(50.0, wall=4.1).name == "48.3x4.0"
    assert tables.snap(1000.0).od == 168.3
    assert tables.snap(10.0).od == 21.3
    for bad in (0.0, -3.0, float("nan")):
        with pytest.raises(InputError):
            tables.snap(bad)


def test_bending_defaults_derive_from_od():
    s = tables.chs("42.4x3.2")
    assert s.clr_default == pytest.approx(3 * 42.4)
    assert s.clamp_default == pytest.approx(2 * 42.4)
    assert s.allowed_clrs == pytest.approx(tuple(f * 42.4 for f in (2.0, 2.5, 3.0, 4.0, 5.0)))
    assert tables.check_clr(42.4, 127.2) == pytest.approx(127.2)
    assert tables.check_clr(42.4, 127.23) == pytest.approx(127.2)  # within die tolerance


def test_clr_without_a_die_is_rejected_with_the_choices():
    with pytest.raises(InputError) as e:
        tables.check_clr(42.4, 100.0)
    assert "100" in str(e.value) and "127.2" in str(e.value)
    with pytest.raises(InputError):
        tables.allowed_clrs(45.0)  # no such OD
