"""Nesting the example's flat parts: the chosen nester (u-nesting, alns) against bounding-box
packing with rectpack (the baseline) on the same parts in one run, and the second candidate
(spyrrow's strip packer, made into sheets sheet by sheet). Every layout is checked with
shapely (fabkernel.drawings.nest.verify) before it is counted.

Targets: never more sheets than the baseline, at least 1.15 x its utilisation.

The chosen nester runs with the example's [sheets] (its search counted in iterations, so the
sheet count is the same on any machine); spyrrow gets 20 s for each strip.

Run: python benchmarks/bench_nesting.py [--iterations N]   (spyrrow: pip install -e '.[bench]')
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from fabkernel.designs import run
from fabkernel.drawings.flat import flat_parts
from fabkernel.drawings.nest import rectpack_layout, spyrrow_layout, unesting_layout, verify
from fabkernel.drawings.sheets import sheet_rules
from fabkernel.parallel import Workers
from fabkernel.project import load_project

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "climber.toml"


def main() -> None:
    project = load_project(EXAMPLE)
    rules = sheet_rules(project)
    if "--iterations" in sys.argv:
        rules = dataclasses.replace(rules, search_iterations=int(sys.argv[sys.argv.index("--iterations") + 1]))
    with Workers() as workers:
        build = run(project, workers=workers)
    parts = flat_parts(build.model)
    area = sum(p.outline.area for p in parts) / 1e6
    print(f"{len(parts)} flat parts, {area:.3f} m2, on {rules.length_mm:g} x {rules.width_mm:g} mm sheets, "
          f"margin {rules.margin_mm:g}, spacing {rules.spacing_mm:g}, turns of {rules.rotation_step_deg:g} deg, "
          f"search {rules.search_iterations} iterations a sheet")
    rows = []
    for name, fn in (("rectpack (baseline)", rectpack_layout), ("u-nesting alns (chosen)", unesting_layout),
                     ("spyrrow, sheet by sheet", spyrrow_layout)):
        try:
            t = time.perf_counter()
            layout = fn(parts, rules)
            seconds = time.perf_counter() - t
        except ImportError as exc:
            print(f"{name}: not installed ({exc})")
            continue
        problems = verify(layout)
        if problems:
            raise SystemExit(f"{name}: the layout fails its check: {problems[0]}")
        rows.append((name, layout.sheet_count, layout.utilisation, seconds))
    base = rows[0]
    print(f"{'nester':<26} {'sheets':>6} {'utilisation':>11} {'x baseline':>10} {'time s':>7}")
    for name, n, u, s in rows:
        print(f"{name:<26} {n:>6} {u:>11.3f} {u / base[2]:>10.2f} {s:>7.1f}")
    chosen = rows[1]
    ok = chosen[1] <= base[1] and chosen[2] >= 1.15 * base[2]
    print(f"target (no more sheets, >= 1.15 x the baseline's utilisation): {'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
