"""Decimation, time selection, arc-length resampling and stillness clusters."""

from __future__ import annotations

import numpy as np
import pytest

from fabkernel.errors import MotionError
from fabkernel.motion import Motion, collapse, find_stillness, resample_arclength, trajectories
from fabkernel.motion.resample import arc_length


def test_decimate_keeps_every_fourth_frame(cmu):
    d = cmu.decimate(4)
    assert d.rate_hz == 30.0 and d.n_frames == 203
    assert np.array_equal(d.positions, cmu.positions[::4])
    assert np.allclose(d.times, cmu.times[::4])
    with pytest.raises(MotionError):
        cmu.decimate(0)


def test_select_time_range(cmu):
    part = cmu.select(1.0, 2.5)
    assert part.n_frames == 180 and part.start_frame == 120
    assert np.allclose(part.times[[0, -1]], [1.0, 2.5 - 1 / 120])
    assert np.array_equal(part.marker("LHEE"), cmu.marker("LHEE")[120:300])
    # decimating a selection stays on the recording's own frame grid
    steps = part.select(1.51, 2.0).decimate(4).times * 30.0
    assert np.allclose(steps, np.round(steps), atol=1e-9) and steps[0] == pytest.approx(46.0)
    with pytest.raises(MotionError, match="holds no frame"):
        cmu.select(20.0, 21.0)
    with pytest.raises(MotionError, match="empty"):
        cmu.select(2.0, 1.0)


def test_arclength_resampling():
    t = np.linspace(0, np.pi, 50) ** 2  # uneven spacing along a half circle
    pts = np.column_stack([1000 * np.cos(t / np.pi), 1000 * np.sin(t / np.pi), 0 * t])
    even = resample_arclength(pts, count=101)
    steps = np.linalg.norm(np.diff(even, axis=0), axis=1)
    assert len(even) == 101 and steps.std() < 1e-3 * steps.mean()
    assert np.allclose(even[[0, -1]], pts[[0, -1]])
    by_spacing = resample_arclength(pts, spacing=50.0)
    assert np.allclose(np.linalg.norm(np.diff(by_spacing, axis=0), axis=1)[:-1], 50.0, atol=0.5)
    assert arc_length(by_spacing)[-1] == pytest.approx(arc_length(pts)[-1], rel=1e-3)  # chords cut corners
    with pytest.raises(MotionError):
        resample_arclength(pts, spacing=0.0)
    with pytest.raises(MotionError):
        resample_arclength(np.zeros((5, 3)), count=3)


def _still_move_still(rate=120.0):
    rng = np.random.default_rng(3)
    a = np.array([0.0, 0.0, 50.0])
    b = np.array([1500.0, 200.0, 50.0])
    still_a = a + rng.normal(scale=2.0, size=(90, 3))  # 0.75 s planted
    move = np.linspace(a, b, 60)
    still_b = b + rng.normal(scale=2.0, size=(60, 3))  # 0.5 s planted
    return np.concatenate([still_a, move, still_b]), a, b


def test_stillness_found_and_collapsed():
    pts, a, b = _still_move_still()
    clusters = find_stillness(pts, 120.0, radius=25.0, min_s=0.25)
    assert len(clusters) == 2
    assert np.linalg.norm(np.array(clusters[0].centre) - a) < 10
    # the last cluster also holds the arrival samples within the radius: its centre shifts a little
    assert np.linalg.norm(np.array(clusters[1].centre) - b) < 15
    for c in clusters:
        members = pts[c.start:c.stop]
        assert np.linalg.norm(members - np.array(c.centre), axis=1).max() <= 25.0 + 1e-9
        assert c.radius_mm <= 25.0 and c.duration_s >= 0.25
    assert clusters[0].start == 0 and clusters[0].stop >= 90
    new, src = collapse(pts, clusters)
    removed = sum(c.length - 1 for c in clusters)
    assert len(new) == len(pts) - removed and len(src) == len(new)
    assert np.all(np.diff(src) > 0)


def test_no_stillness_in_steady_motion():
    t = np.arange(240) / 120.0
    pts = np.column_stack([1000 * t, 0 * t, 0 * t])  # 1 m/s: leaves any 25 mm ball in 50 ms
    assert find_stillness(pts, 120.0) == []


def test_trajectories_split_at_open_gaps(cmu):
    pos = np.array(cmu.positions)
    valid = np.array(cmu.valid)
    j = cmu.index("RHEE")
    valid[400:500, j] = False
    pos[400:500, j] = np.nan
    m = cmu.evolve("punched", positions=pos, valid=valid)
    pieces = trajectories(m, ["RHEE", "LHEE"], collapse_stillness=False)
    assert [len(p) for p in pieces["RHEE"]] == [400, 310]
    assert len(pieces["LHEE"]) == 1 and len(pieces["LHEE"][0]) == 810
    collapsed = trajectories(m, ["LHEE"])["LHEE"][0]
    assert len(collapsed) < 810 and collapsed.clusters
    assert np.all(np.diff(collapsed.times) > 0)
