"""What a designer waits for, on the climber.

1. ``fabkernel build examples/climber.toml -o out``: the command in a process of its own, cold
   (its workers' start, the export and the nesting included). This is the baseline.
2. In one Python session that keeps a BuildCache, as a designer iterating does: the example
   built and written, then rebuilt and written again after each one-parameter change (an edge
   radius, a panel fitting gap, a sheet margin).
3. With ``--windows``: windows of the shared recordings (2.5 s each, the same four per
   recording as ``bench_curves_fit.py --windows`` fits, decimated as the example is) built by
   the command with every other value of the example.

Targets: the cold command under 60 s on this 2-core machine, each rebuild under 10 s, each
window under twice the example's cold time. Peak memory is the largest resident set of a
process (the command's main process or any of its workers). The cold build's ``model.step``
is measured as a fabricator's CAD gets it: its size, and the time OCC's STEP reader takes to
read it and make its shapes (in this process, after the build).

Run: python benchmarks/bench_build.py [--windows]
"""

from __future__ import annotations

import dataclasses
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import EXAMPLE, shared_recordings, window_project

COLD_TARGET_S = 60.0
REBUILD_TARGET_S = 10.0
WINDOW_RATIO_TARGET = 2.0


def _children_peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024


def build_command(project: Path, out: Path) -> tuple[float, int, str]:
    """(seconds, exit code, last lines of its output) of the command building ``project``."""
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "fabkernel.cli", "build", str(project), "-o", str(out), "-q"],
                       capture_output=True, text=True, cwd=project.parent)
    return time.perf_counter() - t, r.returncode, (r.stdout + r.stderr).strip()[-400:]


def step_read(path: Path) -> tuple[float, float, int]:
    """(size in MB, seconds OCC's STEP reader takes to read the file and transfer its shapes,
    solids read) of the STEP file at ``path``."""
    from build123d import Compound
    from OCP.STEPControl import STEPControl_Reader

    t = time.perf_counter()
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    dt = time.perf_counter() - t
    return path.stat().st_size / 1e6, dt, len(Compound(reader.OneShape()).solids())


def _rebuilds(project):
    """The one-parameter changes a designer tries: (what, changed project)."""
    s, p, sh = project.structure, project.section("panels"), project.section("sheets")
    return [
        (f"edge radius {s.edge_radius_mm:g} -> 35 mm", project.replace(structure=dataclasses.replace(s, edge_radius_mm=35.0))),
        (f"panel fitting gap {p.fitting_gap_mm:g} -> 6 mm", project.replace(panels=dataclasses.replace(p, fitting_gap_mm=6.0))),
        (f"sheet margin {sh.margin_mm:g} -> {sh.margin_mm + 5:g} mm",
         project.replace(sheets=dataclasses.replace(sh, margin_mm=sh.margin_mm + 5.0))),
    ]


def session_rebuilds() -> list[tuple[str, float, int]]:
    """[(what, seconds, parts)]: the example built and written, then each rebuild, written."""
    from fabkernel.designs import WORKER_PRELOAD, BuildCache, run
    from fabkernel.export import write_outputs
    from fabkernel.parallel import Workers
    from fabkernel.project import load_project

    project = load_project(EXAMPLE)
    cache = BuildCache()
    rows = []
    with tempfile.TemporaryDirectory() as tmp, Workers(preload=WORKER_PRELOAD) as workers:
        t = time.perf_counter()
        build = run(project, cache=cache, workers=workers)
        write_outputs(build, Path(tmp) / "out", workers=workers, cache=cache)
        rows.append(("the example, in the session", time.perf_counter() - t, len(build.model)))
        for what, changed in _rebuilds(project):
            t = time.perf_counter()
            build = run(changed, cache=cache, workers=workers)
            write_outputs(build, Path(tmp) / "out", workers=workers, cache=cache)
            rows.append((f"rebuild: {what}", time.perf_counter() - t, len(build.model)))
    return rows


def window_projects(folder: Path) -> list[tuple[str, Path]]:
    """The windows as project files beside the example's values: [(name, toml path)]."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_curves_fit import WINDOW_S, hardest_windows

    decimate = int(re.search(r"^decimate = (\d+)", EXAMPLE.read_text(), re.M).group(1))
    return [(f"{rec.stem} {a:g}-{a + WINDOW_S:g} s", window_project(folder, rec, a, a + WINDOW_S))
            for rec in shared_recordings() or () for a, _ in hardest_windows(rec, decimate)]


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        t_cold, code, tail = build_command(EXAMPLE, Path(tmp) / "out")
        if code != 0:
            print(f"the example's build failed ({code}): {tail}")
            return 1
        peak_cold = _children_peak_mib()
        size, t_read, n_read = step_read(Path(tmp) / "out" / "model.step")
    print(f"\n{'run':<52}{'s':>8}{'ratio':>8}  target")
    print(f"{'baseline: fabkernel build examples/climber.toml, cold':<52}{t_cold:>8.1f}{1.0:>8.2f}  "
          f"< {COLD_TARGET_S:g} s: {'met' if t_cold < COLD_TARGET_S else 'MISSED'}")
    for what, dt, n in session_rebuilds():
        target = "" if not what.startswith("rebuild") else \
            f"< {REBUILD_TARGET_S:g} s: {'met' if dt < REBUILD_TARGET_S else 'MISSED'}"
        print(f"{what:<52}{dt:>8.1f}{dt / t_cold:>8.2f}  {target}  ({n} parts)")
    print(f"model.step of the cold build: {size:.1f} MB, read by OCC's STEP reader in {t_read:.1f} s ({n_read} solids)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS: the command {peak_cold:.0f} MiB (its largest process); the session {rss:.0f} MiB, "
          f"its largest worker {_children_peak_mib():.0f} MiB")
    if "--windows" in sys.argv:
        with tempfile.TemporaryDirectory() as tmp:
            for name, path in window_projects(Path(tmp)):
                dt, code, tail = build_command(path, Path(tmp) / f"{path.stem}-out")
                state = "built" if code == 0 else f"FAILED ({code}): {tail.splitlines()[-1] if tail else ''}"
                print(f"{'window ' + name:<52}{dt:>8.1f}{dt / t_cold:>8.2f}  < {WINDOW_RATIO_TARGET:g} x: "
                      f"{'met' if code == 0 and dt < WINDOW_RATIO_TARGET * t_cold else 'MISSED'}  {state}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
