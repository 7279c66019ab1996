"""Shared bits of the benchmarks: where the recordings are, and timing."""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path


def mocap_dir() -> Path:
    env = os.environ.get("FABKERNEL_MOCAP_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def recording(name: str) -> Path:
    path = mocap_dir() / name
    if not path.is_file():
        sys.exit(f"benchmark needs {path} (set FABKERNEL_MOCAP_DIR)")
    return path


def best_of(fn, repeats: int = 5) -> tuple[float, float, object]:
    """(median s, min s, last result) over ``repeats`` calls."""
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), result
