"""Benchmark of the skate bowl's forms (thesis 3.1.3, 4.3.2), on the bundled recording.

Run: python benchmarks/bench_bowl.py

The design markers of the bundled recording (cleaned and decimated as the thesis does),
enlarged three times as the thesis enlarges its movement for the bowl, dent a grid at 100 mm
(a deformation 1.2 m wide and 1.5 m deep). Measured, each law of the depth:
  - the moved grid (fabkernel.forms.repulsion.repulsion_grid: a KD-tree of the segments, then
    the exact distance to those within reach) against the baseline, every grid point against
    every segment of every curve (numpy, in chunks), with the largest difference of the two;
  - the surface through the grid and the lip's loops, and their times.
The bowl's build itself (shell, coping, ribs) is not made yet; its cold time and the ribs'
nesting will be measured here when it is.
"""

from __future__ import annotations

import sys
import time

import numpy as np

WIDTH, DEPTH, SPACING, SLICE = 1200.0, 1500.0, 100.0, 300.0
SCALE = 3.0
MARKERS = ("LHEE", "RHEE", "LWRA", "RWRA", "LKNE", "RKNE")


def brute_force(curves, params, x, y, chunk: int = 2000) -> np.ndarray:
    """Baseline: every grid point against every segment, the deepest move kept."""
    from fabkernel.forms.repulsion import depth_law

    a = np.vstack([c[:-1] for c in curves])
    b = np.vstack([c[1:] for c in curves])
    zlo, zhi = min(c[:, 2].min() for c in curves), max(c[:, 2].max() for c in curves)
    X, Y = np.meshgrid(x, y, indexing="ij")
    P = np.column_stack([X.ravel(), Y.ravel()])
    d = b[:, :2] - a[:, :2]
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    move = np.zeros(len(P))
    for s in range(0, len(P), chunk):
        q = P[s : s + chunk]
        w = np.clip(((q[:, None, :] - a[None, :, :2]) * d[None]).sum(axis=2) / dd[None], 0.0, 1.0)
        foot = a[None] + w[..., None] * (b - a)[None]
        dist = np.linalg.norm(q[:, None, :] - foot[..., :2], axis=2)
        gain = 1.0 - params.follow_height * (foot[..., 2] - zlo) / (zhi - zlo) if zhi > zlo else 1.0
        share = np.where(dist <= params.width, depth_law(dist / params.width, params.law), 0.0)
        move[s : s + chunk] = (params.depth * share * gain).max(axis=1)
    return (params.level - move).reshape(X.shape)


def main() -> int:
    from fabkernel.forms.repulsion import Repulsion, lip_loops, repulsion_grid, surface_face
    from fabkernel.motion import thesis_points
    from fabkernel.samples import sample_path

    pts = thesis_points(sample_path())
    curves = [SCALE * pts[m] for m in MARKERS if m in pts]
    n_seg = sum(len(c) - 1 for c in curves)
    print(f"{len(curves)} curves ({n_seg} segments), x{SCALE:g}; grid {SPACING:g} mm, width {WIDTH:g}, depth {DEPTH:g}, "
          f"slice {SLICE:g} mm under the level")
    hdr = f"{'law':>10s} | {'points':>7s} {'grid s':>7s} {'brute s':>8s} {'ratio':>6s} {'max diff mm':>11s} | " \
          f"{'surface s':>9s} {'lip s':>6s} {'loops':>5s} {'lip m2':>7s}"
    print(hdr)
    print("-" * len(hdr))
    for law, follow in (("step", 0.0), ("cosine", 0.0), ("gaussian", 0.5)):
        p = Repulsion(width=WIDTH, depth=DEPTH, spacing=SPACING, law=law, follow_height=follow)
        t = time.perf_counter()
        g = repulsion_grid(curves, p)
        t_grid = time.perf_counter() - t
        t = time.perf_counter()
        ref = brute_force(curves, p, g.x, g.y)
        t_brute = time.perf_counter() - t
        t = time.perf_counter()
        surface_face(g)
        t_face = time.perf_counter() - t
        t = time.perf_counter()
        lip, others = lip_loops(g, SLICE)
        t_lip = time.perf_counter() - t
        print(f"{law + (' h' if follow else ''):>10s} | {g.z.size:7d} {t_grid:7.2f} {t_brute:8.2f} {t_brute / t_grid:5.1f}x "
              f"{np.abs(g.z - ref).max():11.2e} | {t_face:9.2f} {t_lip:6.2f} {1 + len(others):5d} {lip.area / 1e6:7.2f}")
    print("(ratio: the baseline's time over the kernel's; max diff: the two grids, which must agree)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
