"""Benchmark: does the curve tolerance act where r_min shapes the curve?

Run: python benchmarks/bench_curves_tol.py [--quick]

On every marker of both shared recordings (cleaned and decimated as in the thesis; the first
CLIP points of each, a few seconds of movement), at the example's r_min of 350 mm:
  baseline: the walker's rounded curve alone (fabkernel.curves.fit._fit_rounded), which is what
            fit() returned for every tol before the pull and the bands: tol could not change it;
  fit(points, tol=5, r_min=350) and fit(points, tol=25, r_min=350).
Everything is measured on the OCC edges, not on the fit reports: deviations by dense sampling
and a KD-tree refined with GeomAPI_ProjectPointOnCurve; turning by OCC's dense chords.
Reported per set: median and mean deviation, share of points within tol, share in forced
stretches, total turning, and the share of points where the tol 5 curve is farther than the
tol 25 one. Targets: the tol 5 curve nearer than the tol 25 one on the whole (mean) on every
curve; the tol 25 curve turning less in all than the tol 5 one; the median deviation at most
0.8 x the baseline's. Also reported: on how many curves the tol 5 curve's worst point is no
farther than the tol 25 one's (fit() does not hold this; see fabkernel/curves/fit/calm.py::_calm_ladder).
"""

from __future__ import annotations

from _common import dense_samples, edge_deviation, shared_recordings, turning_deg
from fabkernel.motion import thesis_points

import sys
import time

import numpy as np

R_MIN = 350.0
TOLS = (5.0, 25.0)
CLIP = 300  # points (about 10 s at the thesis's 30 Hz)


def deviation(edge, P):
    """(distance of every point to the edge, the dense samples it was measured on)."""
    X = dense_samples(edge, len(P))
    return edge_deviation(edge, P, samples=X), X


def main(quick: bool = False) -> int:
    from fabkernel.curves._bspline import _to_edge
    from fabkernel.curves.fit import _fit_rounded, _Problem, fit
    from fabkernel.errors import GeometryError

    paths = shared_recordings()
    if paths is None:
        return 1
    rows = []
    for path in paths:
        f = path.name
        data = thesis_points(path)
        labels = list(data)[::8] if quick else list(data)
        for label in labels:
            P = np.asarray(data[label], float)[:CLIP]
            r = {"file": f, "label": label}
            try:
                t = time.perf_counter()
                walker, _ = _fit_rounded(_Problem(P, 3, False, TOLS[0]), R_MIN, label)
                r["base_t"] = time.perf_counter() - t
                d, X = deviation(_to_edge(walker, label), P)
                r["base"] = (d, turning_deg(X), np.nan)
                for tol in TOLS:
                    t = time.perf_counter()
                    c = fit(P, tol=tol, r_min=R_MIN, name=label)
                    r[f"t{tol:g}"] = time.perf_counter() - t
                    d, X = deviation(c.edge, P)
                    forced = np.zeros(len(P), bool)
                    for s in c.report.forced:
                        forced[s.first : s.last + 1] = True
                    r[tol] = (d, turning_deg(X), forced.mean())
            except GeometryError as exc:
                print(f"  {f} {label}: {exc}")
                continue
            rows.append(r)
            print(
                f"  {f[:12]:12s} {label:6s} median {np.median(r['base'][0]):6.1f} -> {np.median(r[5.0][0]):6.1f} / "
                f"{np.median(r[25.0][0]):6.1f} mm, turning {r['base'][1]:6.0f} -> {r[5.0][1]:6.0f} / {r[25.0][1]:6.0f} deg, "
                f"fit {r['t5']:.1f} / {r['t25']:.1f} s (walker {r['base_t']:.1f} s)",
                flush=True,
            )
    _table(rows)
    return 0


def _table(rows):
    print()
    print(f"r_min {R_MIN:g} mm, first {CLIP} points of each marker; baseline: the walker's rounded curve")
    groups = {}
    for r in rows:
        groups.setdefault(r["file"], []).append(r)
    groups["ALL"] = rows
    hdr = (
        f"{'set':24s} {'n':>3s} | {'curve':>8s} {'median':>7s} {'mean':>7s} {'<=5':>6s} {'<=25':>6s} {'forced':>7s} "
        f"{'turning':>8s} {'s':>6s}"
    )
    for name, g in groups.items():
        print()
        print(f"{name} ({len(g)} curves)")
        print(hdr)
        base_med = np.median(np.concatenate([r["base"][0] for r in g]))
        for key, title in (("base", "walker"), (5.0, "tol 5"), (25.0, "tol 25")):
            d = np.concatenate([r[key][0] for r in g])
            turn = sum(r[key][1] for r in g)
            forced = np.mean(np.concatenate([np.full(len(r[key][0]), r[key][2]) for r in g])) if key != "base" else np.nan
            secs = sum(r["base_t"] if key == "base" else r[f"t{key:g}"] for r in g)
            print(
                f"{'':24s} {len(g):3d} | {title:>8s} {np.median(d):7.1f} {d.mean():7.1f} {np.mean(d <= 5):6.1%} "
                f"{np.mean(d <= 25):6.1%} {forced:7.1%} {turn:8.0f} {secs:6.1f}"
            )
        near = sum(r[5.0][0].mean() <= r[25.0][0].mean() + 1e-9 for r in g)
        near_max = sum(r[5.0][0].max() <= r[25.0][0].max() + 1e-3 for r in g)
        calmer = sum(r[25.0][1] <= r[5.0][1] for r in g)
        excess = np.concatenate([r[5.0][0] - r[25.0][0] for r in g])
        farther = np.mean(excess > 0.1)
        worse = excess[excess > 0.1]
        med5 = np.median(np.concatenate([r[5.0][0] for r in g]))
        print(
            f"  tol 5 nearer on the whole (mean): {near}/{len(g)} curves (target all); at the worst point (no target): "
            f"{near_max}/{len(g)}; tol 25 turning no more: "
            f"{calmer}/{len(g)} (target all); median at tol 5 / walker: {med5 / base_med:.2f} (target <= 0.8); "
            f"points where tol 5 is farther than tol 25 by over 0.1 mm: {farther:.1%}"
            + (f" (by {np.median(worse):.1f} mm at the median, {worse.max():.1f} at most)" if len(worse) else "")
        )


if __name__ == "__main__":
    sys.exit(main(quick="--quick" in sys.argv))
