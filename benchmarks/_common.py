"""Shared bits of the benchmarks: where the recordings are, timing, and the measurements of a
curve that go through OCC rather than through the fit that made it."""

from __future__ import annotations

import os
import re
import statistics
import sys
import time
from pathlib import Path


def mocap_dir() -> Path:
    env = os.environ.get("FABKERNEL_MOCAP_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


#: the shared recordings the curve benchmarks fit
SHARED_RECORDINGS = ("85_02.c3d", "HDM_mm_01-02_03_120.c3d")


def shared_recordings() -> list[Path] | None:
    """The paths of SHARED_RECORDINGS, or None (having said where they were looked for) when
    one is absent."""
    folder = mocap_dir()
    paths = [folder / f for f in SHARED_RECORDINGS]
    if not all(p.exists() for p in paths):
        print(f"recordings not found in {folder}; set FABKERNEL_MOCAP_DIR")
        return None
    return paths


def recording(name: str) -> Path:
    path = mocap_dir() / name
    if not path.is_file():
        sys.exit(f"benchmark needs {path} (set FABKERNEL_MOCAP_DIR)")
    return path


#: the shipped example every benchmark builds, or builds its windows from
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "climber.toml"


def window_project(folder: Path, recording: Path, start: float, stop: float) -> Path:
    """The example's project file pointed at ``start``..``stop`` s of ``recording``, every
    other value as shipped, written into ``folder``; its path."""
    text = EXAMPLE.read_text().replace('file = "sample"', f'file = "{recording}"')
    text = re.sub(r"start_s = [0-9.]+", f"start_s = {start:g}", text)
    text = re.sub(r"stop_s = [0-9.]+", f"stop_s = {stop:g}", text)
    path = Path(folder) / f"{recording.stem}-{start:g}.toml"
    path.write_text(text)
    return path


def best_of(fn, repeats: int = 5) -> tuple[float, float, object]:
    """(median s, min s, last result) over ``repeats`` calls."""
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), result


# --- curves measured on their OCC edges --------------------------------------------------------
def edge_curve(edge):
    from OCP.BRep import BRep_Tool

    return BRep_Tool.Curve_s(edge.wrapped, 0.0, 1.0)


def edge_samples(edge, n: int):
    """``n`` points of the edge, evenly in its parameter, by OCC's adaptor."""
    import numpy as np
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    ad = BRepAdaptor_Curve(edge.wrapped)
    u = np.linspace(ad.FirstParameter(), ad.LastParameter(), n)
    out = np.empty((n, 3))
    for i, x in enumerate(u):
        p = ad.Value(float(x))
        out[i] = (p.X(), p.Y(), p.Z())
    return out


def dense_samples(edge, n_points: int):
    """Samples dense enough to measure ``n_points`` points against: 40 per pole, 20 per
    point, 4000 at least."""
    return edge_samples(edge, max(40 * edge_curve(edge).NbPoles(), 20 * n_points, 4000))


def edge_deviation(edge, P, project_above: float = 0.0, samples=None):
    """Distance of each point to the edge: the nearest of dense samples (an upper bound), then
    OCC's projection onto the curve for each point farther than ``project_above`` mm."""
    import numpy as np
    from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve
    from OCP.gp import gp_Pnt
    from scipy.spatial import cKDTree

    X = dense_samples(edge, len(P)) if samples is None else samples
    d, _ = cKDTree(X).query(P)
    curve = edge_curve(edge)
    for i in np.flatnonzero(d > project_above):
        pr = GeomAPI_ProjectPointOnCurve(gp_Pnt(*map(float, P[i])), curve)
        if pr.NbPoints() > 0:
            d[i] = min(d[i], pr.LowerDistance())
    return d


def turning_deg(X) -> float:
    """Total turning of a polyline (degrees): the sum of the angles between its chords."""
    import numpy as np

    a = np.diff(X, axis=0)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return float(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a[1:], a[:-1]), -1.0, 1.0)).sum()))
