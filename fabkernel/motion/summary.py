"""What ``fabkernel inspect`` reports about a recording, as data (the CLI formats it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clean import Cleaned, trajectories
from .gaps import find_gaps
from .motion import Motion
from .stillness import Cluster
from .vocabulary import DESIGN_MARKERS


@dataclass(frozen=True)
class MarkerSummary:
    label: str
    raw_label: str
    in_vocabulary: bool
    design: bool
    gaps: int
    longest_gap: int  # frames
    missing_pct: float
    filled: int  # gaps filled by cleaning
    open: int  # gaps left open
    filter_max_mm: float
    filter_p95_mm: float
    cutoff_hz: float | None
    clusters: tuple[Cluster, ...]


@dataclass(frozen=True)
class RecordingSummary:
    path: str
    rate_hz: float
    frames: int
    duration_s: float
    units: str
    purged: tuple[str, ...]
    flagged: tuple[str, ...]
    markers: tuple[MarkerSummary, ...]
    history: tuple[str, ...]

    def as_dict(self) -> dict:
        return {
            "path": self.path,
            "rate_hz": self.rate_hz,
            "frames": self.frames,
            "duration_s": self.duration_s,
            "units": self.units,
            "purged": list(self.purged),
            "flagged": list(self.flagged),
            "cleaning": list(self.history),
            "markers": [
                {
                    "label": m.label,
                    "raw_label": m.raw_label,
                    "in_vocabulary": m.in_vocabulary,
                    "design": m.design,
                    "gaps": m.gaps,
                    "longest_gap_frames": m.longest_gap,
                    "missing_pct": round(m.missing_pct, 3),
                    "gaps_filled": m.filled,
                    "gaps_open": m.open,
                    "filter_cutoff_hz": m.cutoff_hz,
                    "filter_max_mm": round(m.filter_max_mm, 3),
                    "filter_p95_mm": round(m.filter_p95_mm, 3),
                    "stillness": [
                        {
                            "start_s": round(c.start_s, 4),
                            "stop_s": round(c.stop_s, 4),
                            "centre_mm": [round(v, 2) for v in c.centre],
                            "radius_mm": round(c.radius_mm, 2),
                        }
                        for c in m.clusters
                    ],
                }
                for m in self.markers
            ],
        }


def summarise_recording(raw: Motion, cleaned: Cleaned) -> RecordingSummary:
    """``raw`` as loaded, ``cleaned`` its cleaning (not decimated: stillness is found at the
    recording's own rate)."""
    gaps = find_gaps(raw)
    raw_by_label = {}
    # pair kept labels with the raw labels they came from, in file order
    kept_raw = [r for r in raw.source.raw_labels if r not in raw.source.purged]
    for label, r in zip(raw.labels, kept_raw):
        raw_by_label[label] = r
    paths = trajectories(cleaned.motion)
    fr = cleaned.report.filter
    out = []
    for j, label in enumerate(raw.labels):
        g = gaps[label]
        mine = [x for x in cleaned.report.gaps if x.label == label]
        f = fr[label] if fr is not None else None
        out.append(
            MarkerSummary(
                label=label,
                raw_label=raw_by_label.get(label, label),
                in_vocabulary=label not in raw.flagged,
                design=label in DESIGN_MARKERS,
                gaps=len(g),
                longest_gap=max((e - s for s, e in g), default=0),
                missing_pct=100.0 * float((~raw.valid[:, j]).mean()),
                filled=sum(1 for x in mine if x.filled),
                open=sum(1 for x in mine if not x.filled),
                filter_max_mm=f.max_mm if f else 0.0,
                filter_p95_mm=f.p95_mm if f else 0.0,
                cutoff_hz=f.cutoff_hz if f else None,
                clusters=tuple(c for piece in paths.get(label, ()) for c in piece.clusters),
            )
        )
    return RecordingSummary(
        path=str(raw.source.path),
        rate_hz=raw.rate_hz,
        frames=raw.n_frames,
        duration_s=raw.duration_s,
        units=raw.source.units,
        purged=raw.source.purged,
        flagged=raw.flagged,
        markers=tuple(out),
        history=cleaned.motion.source.history,
    )


def design_height_range(motion: Motion) -> tuple[float, float]:
    z = np.concatenate([motion.marker(m)[:, 2] for m in DESIGN_MARKERS if m in motion])
    z = z[np.isfinite(z)]
    return float(z.min()), float(z.max())
