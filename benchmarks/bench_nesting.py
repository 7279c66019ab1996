"""Nesting the flat parts of the example and of the tests' second build (the HDM recording,
10-14 s, as tests/test_shared_steel.py builds it): the kernel's drop nester (chosen) against
bounding-box packing with rectpack (the baseline) on the same parts in one run, and two general
polygon nesters as candidates: u-nesting's alns and spyrrow's strip packer, each made into
sheets sheet by sheet (benchmarks/_nesters.py). Every layout is checked with shapely
(fabkernel.drawings.nest.verify) before it is counted.

Targets: fewer sheets than the baseline's, at least 1.15 x its utilisation, in under 15 s.

Every nester runs with the project's [sheets] (the searches counted in iterations, so the sheet
count is the same on any machine); spyrrow gets 20 s for each strip, on the example only.

Run: python benchmarks/bench_nesting.py [--iterations N] [--example-only]
(the candidates: pip install -e '.[bench]')
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _common import EXAMPLE, mocap_dir, window_project  # noqa: E402
from _nesters import spyrrow_layout, unesting_layout  # noqa: E402

from fabkernel.designs import run  # noqa: E402
from fabkernel.drawings.flat import flat_parts  # noqa: E402
from fabkernel.drawings.nest import drop_layout, rectpack_layout, verify  # noqa: E402
from fabkernel.drawings.sheets import sheet_rules  # noqa: E402
from fabkernel.parallel import Workers  # noqa: E402
from fabkernel.project import load_project  # noqa: E402

UTILISATION_TARGET = 1.15
SECONDS_TARGET = 15.0


def _projects(folder: Path) -> list[tuple[str, Path]]:
    out = [("the example", EXAMPLE)]
    hdm = mocap_dir() / "HDM_mm_01-02_03_120.c3d"
    if "--example-only" in sys.argv or not hdm.is_file():
        return out
    return out + [("HDM 10-14 s (the tests' second build)", window_project(folder, hdm, 10.0, 14.0))]


def main() -> int:
    missed = False
    with tempfile.TemporaryDirectory() as tmp, Workers() as workers:
        for title, path in _projects(Path(tmp)):
            project = load_project(path)
            rules = sheet_rules(project)
            if "--iterations" in sys.argv:
                rules = dataclasses.replace(rules, search_iterations=int(sys.argv[sys.argv.index("--iterations") + 1]))
            parts = flat_parts(run(project, workers=workers).model)
            area = sum(p.outline.area for p in parts) / 1e6
            print(f"\n{title}: {len(parts)} flat parts, {area:.3f} m2, on {rules.length_mm:g} x {rules.width_mm:g} mm "
                  f"sheets, margin {rules.margin_mm:g}, spacing {rules.spacing_mm:g}, turns of "
                  f"{rules.rotation_step_deg:g} deg, search {rules.search_iterations} iterations a sheet")
            nesters = [("rectpack (baseline)", lambda: rectpack_layout(parts, rules)),
                       ("drop (chosen, 2 workers)", lambda: drop_layout(parts, rules, workers=workers)),
                       ("drop (chosen, alone)", lambda: drop_layout(parts, rules)),
                       ("u-nesting alns", lambda: unesting_layout(parts, rules))]
            if path == EXAMPLE:
                nesters.append(("spyrrow, sheet by sheet", lambda: spyrrow_layout(parts, rules)))
            rows = []
            for name, fn in nesters:
                try:
                    t = time.perf_counter()
                    layout = fn()
                    seconds = time.perf_counter() - t
                except ImportError as exc:
                    print(f"{name}: not installed ({exc})")
                    continue
                problems = verify(layout)
                if problems:
                    raise SystemExit(f"{name}: the layout fails its check: {problems[0]}")
                rows.append((name, layout.sheet_count, layout.utilisation, seconds))
                print(f"  {name}: {layout.sheet_count} sheets, {seconds:.1f} s", flush=True)
            base = rows[0]
            print(f"{'nester':<28} {'sheets':>6} {'utilisation':>11} {'x baseline':>10} {'time s':>7}")
            for name, n, u, s in rows:
                print(f"{name:<28} {n:>6} {u:>11.3f} {u / base[2]:>10.2f} {s:>7.1f}")
            chosen = rows[1]
            ok = chosen[1] < base[1] and chosen[2] >= UTILISATION_TARGET * base[2] and chosen[3] < SECONDS_TARGET
            missed = missed or not ok
            print(f"target (fewer sheets, >= {UTILISATION_TARGET:g} x the baseline's utilisation, < "
                  f"{SECONDS_TARGET:g} s): {'met' if ok else 'MISSED'}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
