"""Gap-filling accuracy on real recordings: known runs of the 14 design markers are deleted
and refilled, per gap length, against plain cubic-spline filling in the same run.

Targets (median RMSE on the design markers): <= 0.5 mm at 6 frames, 1.5 at 12, 5 at 30,
12 at 60, 20 at 120 (120 Hz).  Run: python benchmarks/bench_gapfill.py [trials]
"""

from __future__ import annotations

import sys
import time

from _common import recording
from fabkernel.motion import load
from fabkernel.motion.evaluate import gap_fill_errors, summarise

TARGETS = {6: 0.5, 12: 1.5, 30: 5.0, 60: 12.0, 120: 20.0}


def main() -> None:
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    for name in ("85_02.c3d", "HDM_mm_01-02_03_120.c3d"):
        motion = load(recording(name))
        t = time.perf_counter()
        rows = summarise(gap_fill_errors(motion, tuple(TARGETS), trials=trials, seed=0,
                                         methods=("auto", "baseline")))
        dt = time.perf_counter() - t
        by = {(r.gap_frames, r.method): r for r in rows}
        print(f"\n{name}: 14 design markers x {trials} gaps per length ({dt:.1f} s)")
        print(f"{'gap':>5} {'target':>7} | {'fabkernel median':>16} {'p90':>7} {'max':>7} | "
              f"{'spline median':>13} {'p90':>7} {'max':>7} | {'ratio':>6} {'met':>4}")
        for g, target in TARGETS.items():
            a, b = by[(g, "auto")], by[(g, "baseline")]
            print(f"{g:>5} {target:>7.1f} | {a.median_rmse_mm:>16.2f} {a.p90_rmse_mm:>7.1f} {a.max_mm:>7.1f} | "
                  f"{b.median_rmse_mm:>13.2f} {b.p90_rmse_mm:>7.1f} {b.max_mm:>7.1f} | "
                  f"{a.median_rmse_mm / b.median_rmse_mm:>6.2f} {'yes' if a.median_rmse_mm <= target else 'NO':>4}")
    print("\nRMSE and max error in mm over the gap; ratio = fabkernel median / spline median.")


if __name__ == "__main__":
    main()
