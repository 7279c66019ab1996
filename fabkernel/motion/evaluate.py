"""How well does gap filling recover the truth? Punch known gaps into measured trajectories,
fill them, compare with what was measured.

Used by the gap-fill benchmark and its tests; useful on any recording before trusting a
fill length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from .gaps import GapFiller
from .motion import Motion
from .vocabulary import DESIGN_MARKERS

#: methods compared: fabkernel's own fills and the plain cubic spline baseline
METHODS = ("auto", "rigid", "spline", "baseline")


@dataclass(frozen=True)
class FillError:
    label: str
    gap_frames: int
    start: int
    method: str
    rmse_mm: float  # NaN when the method could not fill
    max_mm: float


def baseline_spline(motion_pos: np.ndarray, valid: np.ndarray, s: int, e: int) -> np.ndarray:
    """Plain cubic-spline filling: one spline through every valid sample of the marker."""
    idx = np.flatnonzero(valid)
    return CubicSpline(idx, motion_pos[idx])(np.arange(s, e))


def gap_fill_errors(
    motion: Motion,
    gap_frames: Sequence[int] = (6, 12, 30, 60, 120),
    *,
    labels: Iterable[str] = DESIGN_MARKERS,
    trials: int = 10,
    seed: int = 0,
    methods: Sequence[str] = ("auto", "baseline"),
) -> list[FillError]:
    """For each marker and gap length, ``trials`` gaps at seeded random places where the
    marker and its surroundings were measured; each filled by every method."""
    rng = np.random.default_rng(seed)
    P = np.array(motion.positions)
    V0 = np.array(motion.valid)
    out: list[FillError] = []
    for label in labels:
        j = motion.index(label)
        for g in gap_frames:
            margin = max(g, 12)
            lo, hi = margin, motion.n_frames - margin - g
            if hi <= lo:
                continue
            starts = rng.integers(lo, hi, size=trials * 4)
            used = 0
            for s in starts:
                e = s + g
                if not V0[s - margin:e + margin, j].all():
                    continue
                truth = P[s:e, j].copy()
                V = V0.copy()
                V[s:e, j] = False
                # the gap's samples stay in P but V masks them: no filler reads them
                filler = GapFiller(P, V, motion.labels, motion.rate_hz)
                for method in methods:
                    if method == "baseline":
                        values = baseline_spline(P[:, j], V[:, j], s, e)
                    else:
                        values, _ = filler.fill(j, s, e, method)  # type: ignore[arg-type]
                    if values is None:
                        out.append(FillError(label, g, int(s), method, float("nan"), float("nan")))
                        continue
                    err = np.linalg.norm(values - truth, axis=1)
                    out.append(
                        FillError(label, g, int(s), method, float(np.sqrt(np.mean(err**2))), float(err.max()))
                    )
                used += 1
                if used == trials:
                    break
    return out


@dataclass(frozen=True)
class FillSummary:
    gap_frames: int
    method: str
    median_rmse_mm: float
    p90_rmse_mm: float
    max_mm: float
    failed: int
    n: int


def summarise(errors: Sequence[FillError]) -> list[FillSummary]:
    rows = []
    keys = sorted({(e.gap_frames, e.method) for e in errors}, key=lambda k: (k[0], METHODS.index(k[1])))
    for g, method in keys:
        sel = [e for e in errors if e.gap_frames == g and e.method == method]
        rmse = np.array([e.rmse_mm for e in sel])
        mx = np.array([e.max_mm for e in sel])
        good = np.isfinite(rmse)
        rows.append(
            FillSummary(
                g,
                method,
                float(np.median(rmse[good])) if good.any() else float("nan"),
                float(np.percentile(rmse[good], 90)) if good.any() else float("nan"),
                float(mx[good].max()) if good.any() else float("nan"),
                int((~good).sum()),
                len(sel),
            )
        )
    return rows
