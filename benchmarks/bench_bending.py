"""Benchmark: rotary-draw line-arc centrelines and roll-bending biarcs on real mocap curves.

Run ``python benchmarks/bench_bending.py`` (``--quick`` for a few markers, ``--jobs N``). For
every marker of both recordings in the mocap folder it builds a plausible design curve, then

* a line-arc centreline for a 42.4 x 3.2 tube (CLR 3 x OD, clamp 2 x OD, ``TOL_BEND``), swept
  to a solid and checked with BRepCheck;
* the chord baseline: uniform chords of the design curve, filleted with the same CLR, their
  number increased until the same deviation is reached;
* a biarc chain with ``R_MIN`` and ``TOL_ROLL``;

and prints a table. The design-curve pipeline (``_thesis_points`` and ``_design_curve``) is a
stand-in that the lead will replace with the real one.
"""

from __future__ import annotations

from _common import mocap_dir
from fabkernel.motion import thesis_points

import argparse
import math
import os
import sys
import time

import numpy as np

SECTION = "42.4x3.2"
OD = 42.4
TOL_BEND = 10.0  # mm, rotary-draw fit tolerance
TOL_ROLL = 5.0  # mm, roll-bending fit tolerance
R_MIN = 3 * OD  # mm, tightest roll radius
#: Design curves are smoothed until no tighter than this. Not the CLR itself: a rotary-draw
#: tube follows a sustained turn of radius R with bends of CLR c and clamp straights L between
#: them only if each bend turns theta = L / (R - c); at R = 3 x OD (= c) that is no finite
#: angle, and 2 of the 82 curves found no centreline within 10 mm (a 15 mm tolerance did not
#: help either). At 5 x OD = c + L each bend turns 1 rad (57 deg): a curve a bender can follow.
DESIGN_MIN_RADIUS = 5 * OD


_thesis_points = thesis_points  # fabkernel.motion: cleaned and decimated as in the thesis


def _dense(tck, spacing: float) -> np.ndarray:
    from scipy.interpolate import splev

    Q = np.asarray(splev(np.linspace(0, 1, 40000), tck)).T
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    su = np.linspace(0, s[-1], int(s[-1] / spacing) + 1)
    return np.column_stack([np.interp(su, s, Q[:, k]) for k in range(3)])


def _min_radius(D: np.ndarray, span_mm: float = 10.0) -> float:
    """Smallest circumradius of point triples ``span_mm`` apart along uniformly spaced points D."""
    h = float(np.linalg.norm(D[1] - D[0]))
    w = max(1, int(round(span_mm / h)))
    a, b, c = D[: -2 * w], D[w:-w], D[2 * w :]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    r = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1) * np.linalg.norm(c - a, axis=1) / np.maximum(2 * area2, 1e-12)
    return float(r.min())


def _resample(Q: np.ndarray, spacing: float) -> np.ndarray:
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    su = np.linspace(0, s[-1], max(int(s[-1] / spacing) + 1, 8))
    return np.column_stack([np.interp(su, s, Q[:, k]) for k in range(3)])


def _radii(D: np.ndarray, span_mm: float = 10.0) -> np.ndarray:
    """3-point circumradius at every point of uniformly spaced D (ends padded)."""
    h = float(np.linalg.norm(D[1] - D[0]))
    w = max(1, int(round(span_mm / h)))
    a, b, c = D[: -2 * w], D[w:-w], D[2 * w :]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    r = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1) * np.linalg.norm(c - a, axis=1) / np.maximum(2 * area2, 1e-12)
    return np.concatenate([np.full(w, r[0]), r, np.full(w, r[-1])])


def _design_curve(P: np.ndarray, min_radius: float = DESIGN_MIN_RADIUS, spacing: float = 2.0, sigma: float = 30.0) -> np.ndarray:
    """A plausible design curve from marker points, no tighter than ``min_radius``; dense points.

    A smoothing spline (``sigma`` mm rms from the markers). Where the motion reverses (a foot
    planted, a hand turning back) the spline keeps hairpins and small loops that no smoothing
    factor removes, so the design curve is the longest stretch of the spline whose radius is
    everywhere >= ``min_radius`` (5 % margin), sampled ``spacing`` apart.
    """
    from scipy.interpolate import splprep

    keep = [0]
    for i in range(1, len(P)):
        if np.linalg.norm(P[i] - P[keep[-1]]) > 5.0:
            keep.append(i)
    P = P[keep]
    if len(P) < 8:
        raise ValueError("marker hardly moves")
    tck, _ = splprep(P.T, s=len(P) * sigma**2, k=3)
    D = _dense(tck, spacing)
    ok = _radii(D) >= 1.05 * min_radius
    # longest run of ok points
    best, start = (0, 0), None
    for i, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    a, b = best
    margin = int(10.0 / spacing)
    D = D[a + margin : b - margin]
    if len(D) < 50:
        raise ValueError(f"no stretch of the curve is as wide as radius {min_radius} mm")
    return D


def curves(limit: int | None = None) -> list[tuple[str, np.ndarray]]:
    folder = mocap_dir()
    out = []
    for f in ("85_02.c3d", "HDM_mm_01-02_03_120.c3d"):
        for lab, P in sorted(_thesis_points(folder / f).items()):
            out.append((f"{f.split('_')[0]}:{lab}", P))
    return out[:limit] if limit else out


def chord_baseline(D: np.ndarray, clr: float, target: float, n_max: int) -> tuple[int | None, float, float]:
    """Fewest uniform chords whose filleted polyline is within ``target`` of the design.

    IPs are design points equally spaced by arc length; every corner filleted with ``clr``.
    The number of chords is increased one by one. Returns (bends, deviation, shortest inner
    straight) or (None, best deviation, nan) if ``n_max`` chords do not reach the target.
    """
    from fabkernel.curves.bending import centreline_from_ips, measure_deviation
    from fabkernel.errors import GeometryError

    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(D, axis=0), axis=1))])
    best = math.inf
    for n in range(1, n_max + 1):
        idx = np.searchsorted(s, np.linspace(0, s[-1], n + 1))
        idx = np.unique(np.clip(idx, 0, len(D) - 1))
        try:
            cl = centreline_from_ips(D[idx], clr=clr)
        except GeometryError:
            continue  # fillets overlap: chords too short for the CLR at this count
        dev = measure_deviation(D, cl).max
        best = min(best, dev)
        if dev <= target:
            return cl.n_bends, dev, cl.min_inner_straight
    return None, best, math.nan


def run_one(item) -> dict:
    from fabkernel.curves.bending import line_arc_centreline
    from fabkernel.curves.biarc import biarc_chain
    from fabkernel.parts.tube import sweep_tube

    name, P = item
    row = {"curve": name}
    try:
        D = _design_curve(P)
    except ValueError as exc:
        row["error"] = f"design: {exc}"
        return row
    row["length_m"] = float(np.linalg.norm(np.diff(D, axis=0), axis=1).sum()) / 1000.0
    t = time.perf_counter()
    try:
        cl = line_arc_centreline(D, section=SECTION, tol_bend=TOL_BEND)
    except Exception as exc:  # report, do not stop the benchmark
        row["la_error"] = f"line-arc: {exc}"
        row["valid"] = False
        cl = None
    row["la_time_s"] = time.perf_counter() - t
    row["sweep_time_s"] = 0.0
    if cl is not None:
        row["bends"] = cl.n_bends
        row["bends_per_m"] = cl.bends_per_m
        row["la_dev"] = cl.deviation.max
        row["min_straight"] = cl.min_inner_straight
        t = time.perf_counter()
        try:
            solid = sweep_tube(cl, SECTION, name=name)
            row["valid"] = True
            row["faces"] = len(solid.faces())
        except Exception as exc:
            row["valid"] = False
            row["sweep_error"] = str(exc)
        row["sweep_time_s"] = time.perf_counter() - t
        nb, dev, mstr = chord_baseline(D, cl.clr, cl.deviation.max, n_max=max(40, 20 * cl.n_bends + 20))
        row["chord_bends"] = nb
        row["chord_dev"] = dev
        row["chord_min_straight"] = mstr
    t = time.perf_counter()
    try:
        ch = biarc_chain(D, r_min=R_MIN, tol=TOL_ROLL, od=OD)
        row["arcs"] = len(ch.arcs)
        row["arcs_per_m"] = ch.arcs_per_m
        row["arc_min_r"] = ch.min_radius
        row["arc_dev"] = max(ch.deviation)
        swept = sweep_tube(ch, SECTION, name=name)
        row["arc_valid"] = swept is not None
    except Exception as exc:
        row["arc_error"] = str(exc)
        row["arc_valid"] = False
    row["arc_time_s"] = time.perf_counter() - t
    return row


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every 8th marker only")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args(argv)
    if not mocap_dir().is_dir():
        print(f"no mocap folder at {mocap_dir()}; set FABKERNEL_MOCAP_DIR", file=sys.stderr)
        return 2
    items = curves()
    if args.quick:
        items = items[::8]
    t0 = time.perf_counter()
    if args.jobs > 1:
        from multiprocessing import Pool

        with Pool(args.jobs) as pool:
            rows = pool.map(run_one, items, chunksize=1)
    else:
        rows = [run_one(it) for it in items]
    wall = time.perf_counter() - t0

    print(f"tube {SECTION}, CLR {3 * OD:g} mm, clamp {2 * OD:g} mm, tol_bend {TOL_BEND:g} mm | "
          f"roll: r_min {R_MIN:g} mm, tol {TOL_ROLL:g} mm | design radius >= {DESIGN_MIN_RADIUS:g} mm")
    hdr = (f"{'curve':<12} {'L m':>5} {'bends':>5} {'b/m':>5} {'dev':>5} {'minS':>6} {'solid':>5} "
           f"{'chord':>5} {'ratio':>5} {'arcs':>4} {'a/m':>5} {'minR':>6} {'adev':>5} {'t s':>5}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        if "error" in r:
            print(f"{r['curve']:<12} ERROR {r['error'][:100]}")
            continue
        if "la_error" in r:
            print(f"{r['curve']:<12} {r['length_m']:5.2f} line-arc FAILED (see below); biarcs "
                  f"{_fmt(r.get('arcs'), 'd')} arcs, {_fmt(r.get('arcs_per_m'), '.2f')} arcs/m")
            continue
        ratio = r["bends"] / r["chord_bends"] if r.get("chord_bends") else None
        print(
            f"{r['curve']:<12} {r['length_m']:5.2f} {r['bends']:5d} {r['bends_per_m']:5.2f} {r['la_dev']:5.2f} "
            f"{_fmt(r['min_straight'], '6.1f')} {('yes' if r['valid'] else 'NO'):>5} "
            f"{_fmt(r['chord_bends'], '5d')} {_fmt(ratio, '5.2f')} {_fmt(r.get('arcs'), '4d')} "
            f"{_fmt(r.get('arcs_per_m'), '5.2f')} {_fmt(r.get('arc_min_r'), '6.1f')} {_fmt(r.get('arc_dev'), '5.2f')} "
            f"{r['la_time_s'] + r['sweep_time_s'] + r['arc_time_s']:5.1f}"
        )
    good = [r for r in rows if "error" not in r and "la_error" not in r]
    n = len(rows)
    L = sum(r["length_m"] for r in good)
    valid = sum(1 for r in good if r["valid"])
    bends = sum(r["bends"] for r in good)
    base = [r for r in good if r["chord_bends"]]
    unreached = [r["curve"] for r in good if not r["chord_bends"]]
    print("-" * len(hdr))
    print(f"curves {n}, fitted {len(good)}, total length {L:.1f} m, wall time {wall:.0f} s")
    print(f"line-arc: valid solids {valid}/{n} ({100 * valid / max(n, 1):.0f} %), bends {bends}, "
          f"{bends / max(L, 1e-9):.2f} bends/m, max deviation {max((r['la_dev'] for r in good), default=0):.2f} mm, "
          f"shortest straight {min((r['min_straight'] for r in good), default=math.nan):.1f} mm")
    if base:
        ours = sum(r["bends"] for r in base)
        theirs = sum(r["chord_bends"] for r in base)
        ratios = np.array([r["bends"] / r["chord_bends"] for r in base])
        fewer = sum(1 for r in base if r["bends"] < r["chord_bends"])
        short = sum(1 for r in base if r["chord_min_straight"] < 2 * OD)
        print(f"chord baseline (same deviation): {theirs} bends vs ours {ours} -> ratio {ours / theirs:.2f} "
              f"(per curve median {np.median(ratios):.2f}, max {ratios.max():.2f}); fewer bends on {fewer}/{len(base)}; "
              f"baseline breaks the clamp length on {short}/{len(base)}")
    if unreached:
        print(f"chord baseline never reached the deviation on {len(unreached)} curves: {', '.join(unreached)}")
    arc = [r for r in rows if "arcs" in r]
    if arc:
        A = sum(r["arcs"] for r in arc)
        La = sum(r["length_m"] for r in arc)
        times = [r["arc_time_s"] for r in arc]
        print(f"biarcs: fitted {len(arc)}/{n}, swept valid {sum(1 for r in arc if r.get('arc_valid'))}/{n}, "
              f"{A / La:.2f} arcs/m, min radius {min(r['arc_min_r'] for r in arc):.1f} mm (r_min {R_MIN:g}), "
              f"max deviation {max(r['arc_dev'] for r in arc):.2f} mm (tol {TOL_ROLL:g}), fit+sweep {np.median(times):.1f} s median")
    for r in rows:
        for key in ("error", "la_error", "sweep_error", "arc_error"):
            if key in r:
                print(f"  {r['curve']}: {r[key]}")
    return 0 if valid == n else 1


if __name__ == "__main__":
    sys.exit(main())
