"""Movements placed along designer paths: translate keeps heights and form, orient turns the
body onto the path, several movements share a path with gaps, scale and mirror."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from fabkernel.choreography import GroundPath, choreograph, ground_track, mirror, place, scale
from fabkernel.errors import InputError
from fabkernel.motion import CleanParams, clean


@pytest.fixture(scope="module")
def jump(cmu):
    return clean(cmu, CleanParams(decimate=4)).motion


def _distance_to_path(path, xy):
    dense = path.at(np.linspace(0.0, path.length, 200_001))  # 0.05 mm steps
    return cKDTree(dense).query(xy)[0]


def test_ground_path_lengths():
    line = GroundPath.through([(0, 0), (3000, 4000)])
    assert line.length == pytest.approx(5000.0, rel=1e-12)
    circle_pts = [(2000 * np.cos(a), 2000 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    loop = GroundPath.through(circle_pts, closed=True)
    assert loop.length == pytest.approx(2 * np.pi * 2000, rel=2e-4)
    assert np.allclose(loop.at(0.0), loop.at(loop.length), atol=1e-6)
    assert np.allclose(line.tangent(100.0), [0.6, 0.8])


def test_translate_keeps_heights_and_puts_c7_on_the_path(jump):
    path = GroundPath.through([(0, 0), (3000, 2500), (7000, 2000)])
    placed = place(jump, path, timing="arc")
    assert np.array_equal(placed.positions[..., 2], jump.positions[..., 2])  # z untouched
    c7 = placed.marker("C7")[:, :2]
    assert _distance_to_path(path, c7).max() < 1.0
    assert np.allclose(c7[0], path.at(0.0), atol=1e-6) and np.allclose(c7[-1], path.at(path.length), atol=1e-6)
    # translation only: within each frame the body keeps its shape
    d0 = np.linalg.norm(jump.positions[:, 0] - jump.positions[:, 5], axis=1)
    d1 = np.linalg.norm(placed.positions[:, 0] - placed.positions[:, 5], axis=1)
    assert np.allclose(d0, d1, atol=1e-9)


def test_translate_onto_own_straight_path_is_near_identity(jump):
    track = ground_track(jump)
    path = GroundPath.through([track[0], track[-1]])
    placed = place(jump, path, timing="equal")
    shift = np.linalg.norm(placed.positions[:, 0, :2] - jump.positions[:, 0, :2], axis=1)
    # the movement wanders off the chord of its own path by at most its own sideways sway
    u = (track[-1] - track[0]) / np.linalg.norm(track[-1] - track[0])
    sway = np.abs((track - track[0]) @ np.array([-u[1], u[0]]))
    assert shift.max() <= sway.max() + np.linalg.norm(track[-1] - track[0]) + 1e-6


def test_orient_turns_the_body_onto_the_path(jump):
    path = GroundPath.through([(0, 0), (0, 6000)])  # due north
    placed = place(jump, path, mode="orient")
    left = placed.marker("LFWT")[:, :2]
    right = placed.marker("RFWT")[:, :2]
    lateral = right - left
    # facing north means the right hip is east of the left one, in every frame
    assert (lateral[:, 0] > 0).all() and np.abs(lateral[:, 1]).max() < 1e-6 + np.abs(lateral[:, 0]).max()
    # heights kept; in-frame distances kept (a rigid motion per frame)
    assert np.allclose(placed.positions[..., 2], jump.positions[..., 2])
    d0 = np.linalg.norm(jump.positions[:, 3] - jump.positions[:, 20], axis=1)
    d1 = np.linalg.norm(placed.positions[:, 3] - placed.positions[:, 20], axis=1)
    assert np.allclose(d0, d1, atol=1e-6)


def test_two_movements_with_a_gap(jump):
    path = GroundPath.through([(0, 0), (10000, 0)])
    ch = choreograph([jump, jump], path, gap=2000.0)
    assert ch.stretches == ((0.0, 4000.0), (6000.0, 10000.0))
    a, b = ch.movements
    assert a.marker("C7")[-1, 0] == pytest.approx(4000.0) and b.marker("C7")[0, 0] == pytest.approx(6000.0)
    assert ch.combined.n_frames == 2 * jump.n_frames
    with pytest.raises(InputError, match="cannot hold 3 movements"):
        choreograph([jump] * 3, path, gap=5000.0)


def test_scale_and_mirror(jump):
    big = scale(jump, 2.0)
    assert np.nanmax(big.positions[..., 2]) == pytest.approx(2 * np.nanmax(jump.positions[..., 2]))
    m = mirror(jump)
    # a mirror keeps distances within each frame, and left/right pairs keep their spans
    # (with sides swapped, the new left arm is the old right arm)
    for (a, b), (c, d) in ((("LHEE", "RHEE"), ("RHEE", "LHEE")), (("LWRA", "LELB"), ("RWRA", "RELB"))):
        d0 = np.linalg.norm(jump.marker(c) - jump.marker(d), axis=1)
        d1 = np.linalg.norm(m.marker(a) - m.marker(b), axis=1)
        assert np.allclose(d0, d1, atol=1e-6)
    # the mirrored left heel is where the reflected right heel went
    assert np.allclose(m.marker("LHEE")[:, 2], jump.marker("RHEE")[:, 2])
    twice = mirror(m)
    assert np.allclose(twice.positions, jump.positions, atol=1e-6)


@pytest.mark.parametrize(
    "points,closed,match",
    [([(0, 0)], False, "at least 2 points"), ([(0, 0), (0, 0)], False, "coincide"),
     ([(0, 0), (np.nan, 1)], False, "NaN"), ([(0, 0), (1, 1)], True, "closed path")],
)
def test_bad_paths(points, closed, match):
    with pytest.raises(InputError, match=match):
        GroundPath.through(points, closed=closed)


def test_bad_modes(jump):
    path = GroundPath.through([(0, 0), (1000, 0)])
    with pytest.raises(InputError, match="not one of translate"):
        place(jump, path, mode="spin")
    with pytest.raises(InputError, match="positive"):
        scale(jump, -1.0)
