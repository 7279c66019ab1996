"""Gap filling: rigid-body fills recover punched gaps, long gaps stay open, nothing is bridged
with a straight line, and the accuracy beats plain cubic splines on real data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fabkernel.errors import MotionError
from fabkernel.motion import fill_gaps, find_gaps
from fabkernel.motion.evaluate import gap_fill_errors, summarise
from fabkernel.motion.gaps import _kabsch


def _punch(motion, label, s, e):
    valid = np.array(motion.valid)
    pos = np.array(motion.positions)
    j = motion.index(label)
    valid[s:e, j] = False
    pos[s:e, j] = np.nan
    return motion.evolve("punched", positions=pos, valid=valid)


def test_kabsch_recovers_a_known_rotation():
    rng = np.random.default_rng(1)
    ref = rng.normal(size=(5, 3)) * 100
    rots = Rotation.random(7, random_state=2)
    shift = rng.normal(size=(7, 3)) * 500
    cur = np.einsum("gij,kj->gki", rots.as_matrix(), ref - ref.mean(0)) + shift[:, None, :]
    r, c_ref, c_cur = _kabsch(ref, cur)
    assert np.allclose(r, rots.as_matrix(), atol=1e-9)
    assert np.allclose(c_cur, shift, atol=1e-9)


def test_rigid_fill_recovers_a_30_frame_gap(hdm):
    truth = np.array(hdm.marker("LHEE")[1000:1030])
    filled, report = fill_gaps(_punch(hdm, "LHEE", 1000, 1030))
    (gap,) = [g for g in report if g.label == "LHEE"]
    assert (gap.start, gap.stop, gap.filled) == (1000, 1030, "rigid")
    err = np.linalg.norm(filled.marker("LHEE")[1000:1030] - truth, axis=1)
    assert err.max() < 25.0 and np.sqrt((err**2).mean()) < 10.0
    assert filled.marker_valid("LHEE").all()
    assert "filled 1 gaps" in filled.source.history[-1]


def test_long_gap_stays_open_and_is_not_a_straight_line(hdm):
    punched = _punch(hdm, "RWRA", 500, 700)  # 1.67 s at 120 Hz
    filled, report = fill_gaps(punched, max_gap_s=0.5)
    (gap,) = [g for g in report if g.label == "RWRA"]
    assert gap.filled is None and gap.length == 200 and "longer than 0.5 s" in gap.note
    assert np.isnan(filled.marker("RWRA")[500:700]).all()
    assert not filled.marker_valid("RWRA")[500:700].any()
    assert find_gaps(filled)["RWRA"] == [(500, 700)]


def test_gap_at_the_start_uses_neighbours_not_extrapolation(hdm):
    truth = np.array(hdm.marker("LFHD")[:20])
    filled, report = fill_gaps(_punch(hdm, "LFHD", 0, 20))
    (gap,) = [g for g in report if g.label == "LFHD"]
    assert gap.filled == "rigid"
    assert np.linalg.norm(filled.marker("LFHD")[:20] - truth, axis=1).max() < 20.0
    only = _punch(hdm, "LFHD", 0, 20).subset(["LFHD"])  # no neighbours at all
    _, report = fill_gaps(only)
    assert report[0].filled is None


def test_spline_fallback_without_neighbours(hdm):
    one = _punch(hdm, "LKNE", 300, 306).subset(["LKNE"])
    filled, report = fill_gaps(one)
    assert report[0].filled == "spline"
    err = np.linalg.norm(filled.marker("LKNE")[300:306] - hdm.marker("LKNE")[300:306], axis=1)
    assert err.max() < 5.0


def test_bad_fill_arguments(hdm):
    with pytest.raises(MotionError, match="not one of"):
        fill_gaps(hdm, method="linear")
    with pytest.raises(MotionError, match="max_gap_s"):
        fill_gaps(hdm, max_gap_s=-1)


# targets of the issue for the median RMSE on design markers; tests assert 1.5x looser bounds
TARGETS = {6: 0.5, 12: 1.5, 30: 5.0, 60: 12.0, 120: 20.0}


@pytest.mark.slow
@pytest.mark.parametrize("which", ["cmu", "hdm"])
def test_gap_fill_accuracy_beats_spline_baseline(which, request):
    motion = request.getfixturevalue(which)
    rows = summarise(gap_fill_errors(motion, tuple(TARGETS), trials=3, seed=7))
    by = {(r.gap_frames, r.method): r for r in rows}
    for g, target in TARGETS.items():
        ours, base = by[(g, "auto")], by[(g, "baseline")]
        assert ours.failed == 0 and ours.n == 14 * 3
        assert ours.median_rmse_mm <= 1.5 * target, (g, ours)
        if g >= 30:
            assert ours.median_rmse_mm < base.median_rmse_mm, (g, ours, base)
            assert ours.p90_rmse_mm < 0.6 * base.p90_rmse_mm, (g, ours, base)
        if g >= 60:
            assert ours.median_rmse_mm < 0.6 * base.median_rmse_mm, (g, ours, base)
