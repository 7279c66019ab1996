"""Arc-length resampling of one trajectory (frame decimation lives on Motion.decimate)."""

from __future__ import annotations

import numpy as np

from ..errors import MotionError


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length along a polyline, starting at 0."""
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return np.concatenate(([0.0], np.cumsum(seg)))


def resample_arclength(
    points: np.ndarray, *, spacing: float | None = None, count: int | None = None
) -> np.ndarray:
    """Points at equal arc-length steps along the polyline through ``points`` (N x 3).

    Give either ``spacing`` (mm; the last step may be shorter, the end point is kept) or
    ``count`` (>= 2 points including both ends). Coincident points are skipped.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise MotionError(f"arc-length resampling needs at least 2 points of 3 coordinates, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise MotionError("arc-length resampling got NaN or infinite coordinates; fill or split gaps first")
    if (spacing is None) == (count is None):
        raise MotionError("arc-length resampling needs exactly one of spacing= or count=")
    s = arc_length(p)
    keep = np.concatenate(([True], np.diff(s) > 0))
    p, s = p[keep], s[keep]
    total = s[-1]
    if total <= 0:
        raise MotionError("arc-length resampling of a trajectory that does not move (zero length)")
    if spacing is not None:
        if not spacing > 0:
            raise MotionError(f"resampling spacing must be > 0 mm, got {spacing!r}")
        targets = np.arange(0.0, total, float(spacing))
        targets = np.append(targets, total) if total - targets[-1] > 1e-9 else targets
    else:
        if int(count) != count or count < 2:
            raise MotionError(f"resampling count must be a whole number >= 2, got {count!r}")
        targets = np.linspace(0.0, total, int(count))
    return np.column_stack([np.interp(targets, s, p[:, k]) for k in range(3)])
