"""Load + clean all markers of the HDM recording (3990 frames, 44 points).

Target: under 1 s. Baseline in the same process: ezc3d's bare read of the same file.
Run: python benchmarks/bench_load_clean.py
"""

from __future__ import annotations

import resource
import tracemalloc

import ezc3d

from _common import best_of, recording
from fabkernel.motion import clean, load, trajectories

HDM = recording("HDM_mm_01-02_03_120.c3d")


def pipeline():
    motion = load(HDM)  # validated, read in an isolated child process
    cleaned = clean(motion)  # gaps, 6 Hz zero-lag low-pass
    paths = trajectories(cleaned.motion)  # stillness found and collapsed, per marker
    return motion, cleaned, paths


def main() -> None:
    pipeline()  # warm-up: imports, page cache
    bare, bare_min, _ = best_of(lambda: ezc3d.c3d(str(HDM)))
    t, t_min, (motion, cleaned, paths) = best_of(pipeline)
    tracemalloc.start()
    pipeline()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    clusters = sum(len(p.clusters) for pieces in paths.values() for p in pieces)
    print(f"recording: {HDM.name}, {motion.n_frames} frames x {motion.n_markers} markers "
          f"({len(motion.source.purged)} virtual purged), {clusters} stillness clusters")
    print(f"{'step':<40}{'median s':>10}{'min s':>10}{'ratio':>8}")
    print(f"{'baseline: ezc3d.c3d() bare read':<40}{bare:>10.3f}{bare_min:>10.3f}{1.0:>8.2f}")
    print(f"{'fabkernel load + clean + trajectories':<40}{t:>10.3f}{t_min:>10.3f}{t / bare:>8.2f}")
    print(f"target < 1 s: {'met' if t < 1.0 else 'MISSED'}")
    print(f"peak Python heap (tracemalloc) {peak / 2**20:.1f} MiB; process max RSS {rss:.0f} MiB")


if __name__ == "__main__":
    main()
