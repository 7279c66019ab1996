"""Loading real recordings: labels normalised, virtual markers purged, units, bad labels."""

from __future__ import annotations

import ezc3d
import numpy as np
import pytest

from fabkernel.errors import C3DError, FabError, LabelError, UnitsError
from fabkernel.motion import DESIGN_MARKERS, load, vocabulary


def test_cmu_labels_normalised(cmu):
    assert cmu.n_frames == 810 and cmu.rate_hz == 120.0 and cmu.n_markers == 41
    assert set(cmu.labels) == set(vocabulary().labels)
    assert cmu.flagged == () and cmu.source.purged == ()
    assert all(r.startswith("Male:") for r in cmu.source.raw_labels)
    assert cmu.valid.all()


def test_hdm_virtual_markers_purged(hdm):
    assert hdm.n_frames == 3990 and hdm.n_markers == 41
    assert hdm.source.purged == ("*0", "*1", "*2")
    assert len(hdm.source.raw_labels) == 44
    assert set(hdm.labels) == set(vocabulary().labels)
    assert not any(label.startswith("*") for label in hdm.labels)


def test_marker_order_differs_but_lookup_is_by_label(cmu, hdm):
    assert cmu.labels != hdm.labels  # the files store markers in different orders
    for m in (cmu, hdm):
        head = np.nanmedian(m.marker("LFHD")[:, 2])
        heel = np.nanmedian(m.marker("LHEE")[:, 2])
        pelvis = np.nanmedian(m.marker("LFWT")[:, 2])
        assert head > pelvis > heel  # head above pelvis above heel, in mm, Z up
        assert 1400 < head < 2000 and heel < 200


def test_positions_are_read_only(cmu):
    with pytest.raises(ValueError):
        cmu.positions[0, 0, 0] = 1.0


def _rewrite(src, dst, *, units=None, scale=1.0, labels=None):
    c = ezc3d.c3d(str(src))
    if units is not None:
        c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    pts = c["data"]["points"]
    pts[:3] *= scale
    c["data"]["points"] = pts
    if labels is not None:
        c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c.write(str(dst))
    return dst


@pytest.mark.parametrize("units,scale", [("m", 1e-3), ("cm", 0.1), ("M", 1e-3)])
def test_units_converted_to_mm(cmu, cmu_path, tmp_path, units, scale):
    other = load(_rewrite(cmu_path, tmp_path / f"in_{units}.c3d", units=units, scale=scale))
    assert np.allclose(other.positions, cmu.positions, atol=1e-3)  # float32 storage
    assert other.source.units == units


def test_unknown_units_rejected(cmu_path, tmp_path):
    bad = _rewrite(cmu_path, tmp_path / "feet.c3d", units="ft")
    with pytest.raises(UnitsError) as err:
        load(bad)
    msg = str(err.value)
    assert "feet.c3d" in msg and "'ft'" in msg and "mm" in msg
    assert "\n" not in msg


def test_unmappable_labels_name_missing_design_markers(cmu_path, tmp_path):
    c = ezc3d.c3d(str(cmu_path))
    raw = c["parameters"]["POINT"]["LABELS"]["value"]
    renamed = [("Male:Heel_L" if r == "Male:LHEE" else "Male:Knee_R" if r == "Male:RKNE" else r) for r in raw]
    bad = _rewrite(cmu_path, tmp_path / "renamed.c3d", labels=renamed)
    with pytest.raises(LabelError) as err:
        load(bad)
    msg = str(err.value)
    assert "LHEE" in msg and "RKNE" in msg and "renamed.c3d" in msg and "--label" in msg
    fixed = load(bad, labels={"Heel_L": "LHEE", "Male:Knee_R": "RKNE"})
    assert "LHEE" in fixed and "RKNE" in fixed and "HEEL_L" not in fixed.flagged


def test_no_design_marker_at_all(cmu_path, tmp_path):
    c = ezc3d.c3d(str(cmu_path))
    n = len(c["parameters"]["POINT"]["LABELS"]["value"])
    bad = _rewrite(cmu_path, tmp_path / "anon.c3d", labels=[f"P{i}" for i in range(n)])
    with pytest.raises(LabelError, match="none of the design markers"):
        load(bad)
    # without the requirement the points are kept, all flagged
    kept = load(bad, require=())
    assert kept.n_markers == n and len(kept.flagged) == n


def test_nan_everywhere_rejected(cmu_path, tmp_path):
    c = ezc3d.c3d(str(cmu_path))
    pts = c["data"]["points"]
    pts[:3] = np.nan
    c["data"]["points"] = pts
    c.write(str(tmp_path / "nan.c3d"))
    with pytest.raises(C3DError) as err:
        load(tmp_path / "nan.c3d")
    assert "nan.c3d" in str(err.value) and isinstance(err.value, FabError)


def test_missing_samples_masked(cmu_path, tmp_path):
    c = ezc3d.c3d(str(cmu_path))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    j = labels.index("Male:LWRA")
    pts = c["data"]["points"]
    pts[:3, j, 100:110] = 0.0  # Vicon's way of writing a lost marker
    pts[:3, j, 200:205] = np.nan
    c["data"]["points"] = pts
    c.write(str(tmp_path / "holes.c3d"))
    m = load(tmp_path / "holes.c3d")
    v = m.marker_valid("LWRA")
    assert (~v).sum() == 15 and not v[100:110].any() and not v[200:205].any()
    assert np.isnan(m.marker("LWRA")[100:110]).all()


def test_design_markers_are_the_thesis_fourteen():
    assert len(DESIGN_MARKERS) == 14 and len(set(DESIGN_MARKERS)) == 14
    vocab = vocabulary()
    assert {m.label for m in vocab.markers if m.design} == set(DESIGN_MARKERS)
    assert len(vocab.markers) == 41 and [m.number for m in vocab.markers] == list(range(1, 42))
