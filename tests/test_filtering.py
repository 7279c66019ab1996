"""Zero-lag low-pass filter: passes slow motion, removes jitter, reports its own displacement,
never smooths across an open gap, and picks cut-offs from a tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from fabkernel.errors import MotionError
from fabkernel.motion import Motion, clean, CleanParams, cutoff_for_tolerance, lowpass


def _synthetic(signal: np.ndarray, rate=120.0, labels=("LHEE",)) -> Motion:
    pos = np.repeat(signal[:, None, :], len(labels), axis=1)
    return Motion(rate, labels, pos, np.ones(pos.shape[:2], bool))


def test_slow_motion_passes_and_jitter_is_removed():
    t = np.arange(1200) / 120.0
    slow = np.column_stack([300 * np.sin(2 * np.pi * 0.5 * t), 100 * t, 1000 + 0 * t])
    jitter = np.column_stack([5 * np.sin(2 * np.pi * 25 * t), 0 * t, 0 * t])
    out, rep = lowpass(_synthetic(slow + jitter), 6.0)
    p = out.marker("LHEE")
    inner = slice(60, -60)  # away from the ends
    assert np.abs(p[inner] - slow[inner]).max() < 0.3
    # the reported displacement is what it moved
    moved = np.linalg.norm(p - (slow + jitter), axis=1)
    assert rep["LHEE"].max_mm == pytest.approx(moved.max())
    assert rep["LHEE"].p95_mm == pytest.approx(np.percentile(moved, 95))
    assert rep["LHEE"].max_mm == pytest.approx(5.0, abs=0.6)


def test_no_phase_lag():
    t = np.arange(600) / 120.0
    sig = np.column_stack([200 * np.sin(2 * np.pi * 2.0 * t), 0 * t, 0 * t])
    out, _ = lowpass(_synthetic(sig), 6.0)
    x = out.marker("LHEE")[:, 0]
    # a lagging filter would shift the peaks; zero lag keeps them on the same frame
    assert np.argmax(x[100:200]) == np.argmax(sig[100:200, 0])


def test_open_gap_is_not_smoothed_across():
    t = np.arange(400) / 120.0
    sig = np.column_stack([np.where(t < 1.5, 0.0, 500.0), 0 * t, 0 * t])  # jumps inside the gap
    pos = sig[:, None, :].copy()
    valid = np.ones((400, 1), bool)
    valid[170:190] = False
    pos[170:190] = np.nan
    out, _ = lowpass(Motion(120.0, ("LHEE",), pos, valid), 6.0)
    p = out.marker("LHEE")
    assert np.allclose(p[:170, 0], 0.0, atol=1e-9) and np.allclose(p[190:, 0], 500.0, atol=1e-9)
    assert np.isnan(p[170:190]).all()


def test_per_marker_cutoffs_and_tolerance(cmu):
    out, rep = lowpass(cmu, {"*": 6.0, "LTOE": 12.0, "LFHD": None})
    assert rep["LTOE"].cutoff_hz == 12.0 and rep["LFHD"].cutoff_hz is None
    assert rep["LFHD"].max_mm == 0.0 and np.array_equal(out.marker("LFHD"), cmu.marker("LFHD"))
    assert rep["LTOE"].max_mm < lowpass(cmu.subset(["LTOE"]), 6.0)[1]["LTOE"].max_mm
    chosen = cutoff_for_tolerance(cmu, 10.0)
    _, rep = lowpass(cmu, chosen)
    for m in rep.markers:
        assert m.cutoff_hz is None or m.max_mm <= 10.0
    # a fast marker needs a higher cut-off than a slow one to stay within the same tolerance
    assert (chosen["LTOE"] or 99) > (chosen["STRN"] or 0)


def test_clean_with_filter_tolerance(cmu):
    cleaned = clean(cmu, CleanParams(filter_tol_mm=8.0, decimate=4))
    assert cleaned.report.filter.max_mm <= 8.0
    assert cleaned.motion.rate_hz == 30.0 and cleaned.motion.n_frames == 810 // 4 + 1


def test_bad_cutoffs(cmu):
    with pytest.raises(MotionError, match="Nyquist"):
        lowpass(cmu, 60.0)
    with pytest.raises(MotionError, match="NOSE"):
        lowpass(cmu, {"NOSE": 6.0})
    with pytest.raises(MotionError, match="tolerance"):
        cutoff_for_tolerance(cmu, 0.0)
