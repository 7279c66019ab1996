"""Benchmark of the skate bowl's forms (thesis 3.1.3, 4.3.2), on the bundled recording.

Run: python benchmarks/bench_bowl.py [--grid-only] [--hdm]

The design markers of the bundled recording (cleaned and decimated as the thesis does),
enlarged three times as the thesis enlarges its movement for the bowl, dent a grid at 100 mm
(a deformation 1.2 m wide and 1.5 m deep). Measured, each law of the depth:
  - the moved grid (fabkernel.forms.repulsion.repulsion_grid: a KD-tree of the segments, then
    the exact distance to those within reach) against the baseline, every grid point against
    every segment of every curve (numpy, in chunks), with the largest difference of the two;
  - the surface through the grid and the lip's loops, and their times.
Then the bowl's build (examples/skatebowl.toml):
  - the CLI's cold build in a new process, export included: wall time and peak memory (the
    largest resident set of the process and of its workers);
  - the ribs' pieces nested by the kernel's drop nester against rectpack's boxes (the
    baseline) on the same parts, each layout checked by fabkernel.drawings.nest.verify;
  - with --hdm, the bowl from three windows of the HDM recording (10-12.5, 13-15.5 and
    20-22.5 s, the example's other values): its time and parts.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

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


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "skatebowl.toml"
HDM_WINDOWS = ((10.0, 12.5), (13.0, 15.5), (20.0, 22.5))


def cold_build() -> float:
    """The CLI's build of the example in a new process: its wall time; prints its peak memory."""
    import resource
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "fabkernel.cli", "build", str(EXAMPLE), "-o", str(Path(tmp) / "out")],
                       check=True, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    print(f"cold build (CLI, export included): {seconds:.1f} s, peak resident memory {peak:.0f} MiB "
          "(the largest of the process and its workers)")
    return seconds


def rib_nesting(build) -> None:
    from fabkernel.drawings.flat import flat_parts
    from fabkernel.drawings.nest import drop_layout, rectpack_layout, verify
    from fabkernel.drawings.sheets import sheet_rules

    rules = sheet_rules(build.project)
    parts = [p for p in flat_parts(build.model) if p.id.startswith("rib-")]
    meta = build.model.meta
    print(f"ribs: {meta['ribs']} in {meta['frames']} frames, {len(parts)} pieces, {sum(p.outline.area for p in parts) / 1e6:.2f} m2, "
          f"on {rules.length_mm:g} x {rules.width_mm:g} mm sheets; {len(build.model.family('batten'))} battens set down "
          f"{meta['batten_set_down_mm']:g} mm, crossing the ribs at up to {meta['batten_askew_deg']:.1f} deg; slots "
          f"{meta['slot_width_mm']:g} x {meta['slot_depth_mm']:g} mm; neighbouring ribs {meta['rib_clearance_mm']:.1f} mm "
          "apart where they come nearest")
    rows = []
    for name, fn in (("rectpack (baseline)", lambda: rectpack_layout(parts, rules)),
                     ("drop (the kernel's)", lambda: drop_layout(parts, rules))):
        t = time.perf_counter()
        layout = fn()
        seconds = time.perf_counter() - t
        problems = verify(layout)
        if problems:
            raise SystemExit(f"{name}: the layout fails its check: {problems[0]}")
        rows.append((name, layout.sheet_count, layout.utilisation, seconds))
    for name, n, u, sec in rows:
        print(f"  {name:<22} {n:4d} sheets, utilisation {u:.3f} ({u / rows[0][2]:.2f} x the baseline), {sec:.1f} s")


def hdm_builds(workers) -> None:
    import re
    import tempfile

    from fabkernel.designs import run
    from fabkernel.project import load_project

    sys.path.insert(0, str(Path(__file__).parent))
    from _common import mocap_dir

    hdm = mocap_dir() / "HDM_mm_01-02_03_120.c3d"
    if not hdm.is_file():
        print(f"--hdm: {hdm} is not there")
        return
    text = EXAMPLE.read_text().replace('file = "sample"', f'file = "{hdm}"')
    spans = iter(HDM_WINDOWS)
    text = re.sub(r"start_s = [0-9.]+\nstop_s = [0-9.]+",
                  lambda m: "start_s = {:g}\nstop_s = {:g}".format(*next(spans)), text)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bowl-hdm.toml"
        path.write_text(text)
        t = time.perf_counter()
        build = run(load_project(path), workers=workers)
        print(f"HDM windows {', '.join(f'{a:g}-{b:g} s' for a, b in HDM_WINDOWS)}: built in "
              f"{time.perf_counter() - t:.1f} s, {len(build.model.parts)} parts, "
              f"{sum(f.severity.value == 'fail' for f in build.findings)} failing findings")


def build_main() -> int:
    from fabkernel.designs import run
    from fabkernel.parallel import Workers
    from fabkernel.project import load_project

    cold_build()
    with Workers() as workers:
        build = run(load_project(EXAMPLE), workers=workers)
        rib_nesting(build)
        if "--hdm" in sys.argv:
            hdm_builds(workers)
    return 0


if __name__ == "__main__":
    code = main()
    if not code and "--grid-only" not in sys.argv:
        code = build_main()
    sys.exit(code)
