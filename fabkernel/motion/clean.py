"""The cleaning pipeline: gaps -> filter -> decimation, and the trajectories the curve stage
consumes (one per valid run of a marker, stillness collapsed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from ..errors import MotionError
from ..tolerances import (
    FILTER_CUTOFF_HZ,
    FILTER_ORDER,
    MAX_GAP_FILL_S,
    STILLNESS_MIN_S,
    STILLNESS_RADIUS_MM,
    THESIS_DECIMATION,
)
from .filtering import FilterReport, cutoff_for_tolerance, lowpass
from .gaps import FillMethod, Gap, fill_gaps
from .motion import Motion, runs
from .stillness import Cluster, collapse, find_stillness


@dataclass(frozen=True)
class CleanParams:
    max_gap_s: float = MAX_GAP_FILL_S
    fill: FillMethod = "auto"
    #: one cut-off in Hz, a mapping label -> Hz ('*' for the rest), or None to skip filtering
    cutoff_hz: float | Mapping[str, float | None] | None = FILTER_CUTOFF_HZ
    #: if set, the cut-off is chosen per marker as the lowest that moves no sample further (mm)
    filter_tol_mm: float | None = None
    order: int = FILTER_ORDER
    #: keep every n-th frame after filtering (the thesis keeps every 4th of 120 Hz)
    decimate: int = 1


@dataclass(frozen=True)
class CleanReport:
    params: CleanParams
    gaps: tuple[Gap, ...]
    filter: FilterReport | None

    @property
    def open_gaps(self) -> tuple[Gap, ...]:
        return tuple(g for g in self.gaps if g.filled is None)


@dataclass(frozen=True)
class Cleaned:
    motion: Motion
    report: CleanReport


def clean(motion: Motion, params: CleanParams = CleanParams()) -> Cleaned:
    """Fill gaps, low-pass filter, decimate. The filter's displacement is measured against
    the gap-filled motion, so it is the filter's own error."""
    filled, gaps = fill_gaps(motion, max_gap_s=params.max_gap_s, method=params.fill)
    report = None
    out = filled
    if params.filter_tol_mm is not None:
        cutoffs = cutoff_for_tolerance(filled, params.filter_tol_mm, order=params.order)
        out, report = lowpass(filled, cutoffs, order=params.order)
    elif params.cutoff_hz is not None:
        out, report = lowpass(filled, params.cutoff_hz, order=params.order)
    out = out.decimate(params.decimate)
    return Cleaned(out, CleanReport(params, gaps, report))


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One continuous piece of one marker's path, ready for curve fitting."""

    label: str
    points: np.ndarray  # N x 3 mm, stillness collapsed
    times: np.ndarray  # N seconds since the recording started
    clusters: tuple[Cluster, ...] = field(default=())

    def __len__(self) -> int:
        return len(self.points)


def trajectories(
    motion: Motion,
    labels: Iterable[str] | None = None,
    *,
    collapse_stillness: bool = True,
    radius: float = STILLNESS_RADIUS_MM,
    min_s: float = STILLNESS_MIN_S,
    min_samples: int = 4,
) -> dict[str, tuple[Trajectory, ...]]:
    """Per marker, its valid runs (an open gap splits a path; nothing bridges it), each
    with its stillness clusters found and, unless told otherwise, collapsed to a point.
    Runs shorter than ``min_samples`` are dropped."""
    labels = motion.labels if labels is None else tuple(labels)
    t = motion.times
    out: dict[str, tuple[Trajectory, ...]] = {}
    for label in labels:
        j = motion.index(label)
        pieces = []
        for s, e in runs(motion.valid[:, j]):
            if e - s < min_samples:
                continue
            p = np.asarray(motion.positions[s:e, j])
            found = find_stillness(p, motion.rate_hz, label=label, radius=radius, min_s=min_s, t0=t[s])
            found = [
                Cluster(c.label, c.start + s, c.stop + s, c.centre, c.radius_mm, c.start_s, c.stop_s)
                for c in found
            ]
            if collapse_stillness and found:
                local = [Cluster(c.label, c.start - s, c.stop - s, c.centre, c.radius_mm, c.start_s, c.stop_s) for c in found]
                p, src = collapse(p, local)
                times = t[s:e][src]
            else:
                times = t[s:e]
            pieces.append(Trajectory(label, p, times, tuple(found)))
        out[label] = tuple(pieces)
    if not any(out.values()):
        raise MotionError(f"{motion!r} has no run of {min_samples} valid samples in markers {', '.join(labels)}")
    return out


def thesis_points(path, *, decimate: int = THESIS_DECIMATION) -> dict[str, np.ndarray]:
    """Every marker of a recording "cleaned and decimated as in the thesis" (3.1): labels
    normalised, virtual markers purged, gaps filled, 6 Hz zero-lag low-pass, every 4th frame,
    stillness clusters collapsed to one point (the point concentrations of thesis 3.1.2 and 3.1.4).
    label -> (N, 3) mm: the marker's longest continuous trajectory (an open gap is never
    bridged). For benchmarks and quick studies."""
    from .load import load

    motion = clean(load(path, require=()), CleanParams(decimate=decimate)).motion
    out = {}
    for label, pieces in trajectories(motion).items():
        if pieces:
            out[label] = np.asarray(max(pieces, key=len).points)
    return out
