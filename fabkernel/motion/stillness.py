"""Stillness: where a marker stays put (a planted foot, a gesture held in place).

A cluster is a maximal run of samples that all lie within ``radius`` of the run's centre
(the centre of their bounding box) for at least ``min_s`` seconds. Left in a trajectory, the
hundreds of samples of a cluster knot the curve through them; collapsed to one point they
leave a clean curve, and the clusters stay as data: they are where the body rested, the
support candidates for footings later.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from ..errors import MotionError
from ..tolerances import STILLNESS_MIN_S, STILLNESS_RADIUS_MM


@dataclass(frozen=True)
class Cluster:
    label: str
    start: int  # first sample index
    stop: int  # one past the last
    centre: tuple[float, float, float]  # mm
    radius_mm: float  # largest distance of a member from the centre
    start_s: float
    stop_s: float

    @property
    def length(self) -> int:
        return self.stop - self.start

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


def find_stillness(
    points: np.ndarray,
    rate_hz: float,
    *,
    label: str = "",
    radius: float = STILLNESS_RADIUS_MM,
    min_s: float = STILLNESS_MIN_S,
    t0: float = 0.0,
) -> list[Cluster]:
    """Clusters of one trajectory (N x 3, no NaN), in order."""
    p = np.asarray(points, dtype=float)
    if not radius > 0 or not min_s > 0:
        raise MotionError(f"stillness needs radius > 0 mm and min_s > 0 s, got {radius!r}, {min_s!r}")
    if not np.isfinite(p).all():
        raise MotionError(f"stillness of {label or 'a trajectory'}: NaN samples; split at gaps first")
    n = len(p)
    w = max(2, int(np.ceil(min_s * rate_hz)))
    if n < w:
        return []
    # Cheap pre-test: a cluster of >= w samples contains the w-sample window that starts at
    # its first sample, and that window's bounding box has a diagonal of at most 2*radius.
    # Windows are centre-aligned, so the window starting at i is the one centred at i + w//2.
    half = w // 2
    extent = np.linalg.norm(maximum_filter1d(p, w, axis=0) - minimum_filter1d(p, w, axis=0), axis=1)
    candidate = extent <= 2.0 * radius
    starts = np.flatnonzero(candidate[np.minimum(np.arange(n) + half, n - 1)])
    clusters: list[Cluster] = []
    r2 = radius * radius
    i = 0
    while True:
        k = int(np.searchsorted(starts, i))
        if k == len(starts):
            break
        i = int(starts[k])
        # grow a cluster from i while every member stays within radius of the box centre;
        # running bounding boxes over a look-ahead block, extended while the cluster lasts
        j = _grow(p, i, r2, w)
        if j - i >= w:
            c = 0.5 * (p[i:j].min(axis=0) + p[i:j].max(axis=0))
            rad = float(np.linalg.norm(p[i:j] - c, axis=1).max())
            clusters.append(
                Cluster(label, i, j, tuple(float(v) for v in c), rad, t0 + i / rate_hz, t0 + j / rate_hz)
            )
            i = j
        else:
            i += 1
    return clusters


def _grow(p: np.ndarray, i: int, r2: float, w: int) -> int:
    """One past the last sample j such that p[i:j] fits within sqrt(r2) of its box centre."""
    n = len(p)
    block = max(2 * w, 64)
    bmin = bmax = p[i]
    start = i
    while start < n:
        stop = min(n, start + block)
        run_min = np.minimum(np.minimum.accumulate(p[start:stop], axis=0), bmin)
        run_max = np.maximum(np.maximum.accumulate(p[start:stop], axis=0), bmax)
        half_diag2 = 0.25 * np.sum((run_max - run_min) ** 2, axis=1)
        over = np.flatnonzero(half_diag2 > r2)
        if over.size:
            return start + int(over[0])
        bmin, bmax = run_min[-1], run_max[-1]
        start = stop
        block *= 2
    return n


def collapse(points: np.ndarray, clusters: list[Cluster]) -> tuple[np.ndarray, np.ndarray]:
    """Replace each cluster's samples by its centre. Returns the new points and, per new
    point, the index of the original sample it stands for (a cluster: its middle sample)."""
    p = np.asarray(points, dtype=float)
    out, src = [], []
    i = 0
    for c in sorted(clusters, key=lambda c: c.start):
        out.append(p[i:c.start])
        src.append(np.arange(i, c.start))
        out.append(np.asarray(c.centre)[None, :])
        src.append(np.array([(c.start + c.stop - 1) // 2]))
        i = c.stop
    out.append(p[i:])
    src.append(np.arange(i, len(p)))
    return np.concatenate(out), np.concatenate(src)
