"""Benchmark of fabkernel.curves.fit on the shared recordings (82 marker trajectories).

Run: python benchmarks/bench_curves_fit.py [--quick]
     python benchmarks/bench_curves_fit.py --windows [--decimate N]

The second form fits windows of the recordings as a designer's project would cut them: for
each shared recording its WINDOWS hardest 2.5 s windows (most turning of the 14 design
markers per second, starts at least 1 s apart), every design marker at tol 1, 5 and 25 mm
with r_min 127.2 mm, against make_spline_approx at the same tol. It reports per tol the time
ratio (OCC / fit), the poles ratio (fit / OCC), the fits that keep r_min (by OCC's own
curvature, not the fit's report) and the worst time of a fit per 1000 points; then the time
of the nearest curve keeping r_min alone, per 1000 points, on every window curve and on the
longest elbow or knee of each whole recording.


Compares, on every marker of both recordings (cleaned and decimated as in the thesis):
  A. build123d Edge.make_spline_approx(points, tol)      vs fit(points, tol=TOL)
  B. global smoothing until r >= R_MIN (one smoothing weight for the whole curve, bisected)
                                                          vs fit(points, tol=TOL, r_min=R_MIN)
  C. sweeping a 42.4 x 3.2 tube (fabkernel.parts.tube.sweep_tube) and a solid rod of its outer radius
     along every r_min curve.
Deviations of edges are measured independently of the fit reports: dense sampling of the
OCC curve + KD-tree (an upper bound), refined with GeomAPI_ProjectPointOnCurve near tol.
"""

from __future__ import annotations

from _common import edge_curve, shared_recordings
from _common import edge_deviation as _edge_deviation
from fabkernel.motion import thesis_points

import sys
import time

import numpy as np
from scipy.spatial import cKDTree

TOL = 1.0  # mm
TUBE_OD = 42.4  # mm
R_MIN = 3 * TUBE_OD  # 127.2 mm, tube-shop bend radius
ROD_RADIUS = TUBE_OD / 2  # the sweep check uses a solid rod of the outer radius
SWEEP_VOLUME_TOL = 0.025  # OCC's pipe volumes of good rods come out up to ~1.7 % high


_thesis_points = thesis_points  # fabkernel.motion: cleaned and decimated as in the thesis


# --- independent measurements ----------------------------------------------------------------
def edge_deviation(edge, P: np.ndarray, tol: float) -> np.ndarray:
    """Distance of each point to the edge, projected onto the curve where near tol."""
    return _edge_deviation(edge, P, project_above=0.8 * tol)


def global_smoothing(P: np.ndarray, r_min: float):
    """Baseline: ONE smoothing weight for the whole curve, bisected until min radius >= r_min.

    A cubic smoothing spline (knots every 2 points, chord-length parameter):
    min sum |c(u_i) - p_i|^2 + lam * int |c''|^2, lam bisected on a log scale. (scipy's
    FITPACK splprep with s bisection was tried first: it did not finish one 1000-point curve
    in 10 min.)
    """
    from fabkernel.curves import _rmin
    from fabkernel.curves.fit import _Problem, _Spline

    pb = _Problem(np.asarray(P, float), 3, False, 1.0)
    sp0 = _Spline(np.linspace(0.0, pb.U, max(len(P) // 2, 2) + 1), 3, False)
    S = len(sp0.breaks) - 1

    def radius(lam):
        sp = pb.solve(sp0, pb.u, np.full(S, lam))
        return _rmin.min_radius(sp)[0], sp

    lo = hi = 1e-3 * pb.h**3
    while radius(hi)[0] < r_min:
        lo, hi = hi, hi * 10
    for _ in range(40):
        if hi / lo < 1.02:
            break
        mid = np.sqrt(lo * hi)
        if radius(mid)[0] >= r_min:
            hi = mid
        else:
            lo = mid
    r, sp = radius(hi)
    X = sp(np.linspace(0.0, pb.U, 40 * len(P)))
    d, _ = cKDTree(X).query(P)
    return d, r


def sweep_check(edge, radius: float, length: float) -> dict:
    """Sweep a solid rod along the edge (OCC pipe shell, discrete trihedron).

    built: OCC made a solid; valid: BRepCheck accepts it; vol: volume / (pi r^2 L) (Pappus:
    exactly 1 while the rod does not fold, r * curvature < 1). A rod swept along a raw motion
    curve (radii ~1 mm) is still BRepCheck-valid with a volume 20-30 % off, so ``ok`` asks
    for a solid, BRepCheck and the volume within SWEEP_VOLUME_TOL.
    """
    from build123d import Plane, Wire
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from fabkernel.parts.tube import _pipe_solid  # the pipe shell sweep_tube uses on free-form paths

    out = {"built": False, "valid": False, "vol": float("nan"), "ok": False}
    wire = Wire([edge])
    circle = Wire.make_circle(radius, Plane(origin=wire.position_at(0.0), z_dir=wire.tangent_at(0.0)))
    try:
        shape = _pipe_solid(wire, circle)
    except Exception:
        return out
    if shape is None:
        return out
    out["built"] = True
    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g)
    out["vol"] = g.Mass() / (np.pi * radius**2 * length)
    out["valid"] = bool(BRepCheck_Analyzer(shape).IsValid())
    out["ok"] = out["valid"] and abs(out["vol"] - 1.0) <= SWEEP_VOLUME_TOL
    return out


def tube_check(edge, length: float) -> tuple[bool, float]:
    """The issue's check: a 42.4 x 3.2 tube swept along the design curve with fabkernel's own
    sweep (pipe shells of the outer and inner circle, the bore cut from the rod).
    (BRepCheck valid, volume / (A L))."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    from fabkernel.errors import FabError
    from fabkernel.model import precise_volume
    from fabkernel.parts.tube import sweep_tube

    try:
        solid = sweep_tube(edge, "42.4x3.2", name="bench")
    except FabError:
        return False, float("nan")
    area = np.pi * (21.2**2 - 18.0**2)
    return bool(BRepCheck_Analyzer(solid.wrapped).IsValid()), precise_volume(solid, 1e-6) / (area * length)


def min_radius_independent(edge) -> float:
    """Min radius from OCC's own curvature (GeomLProp) at dense samples: 64 per knot span."""
    from OCP.GeomLProp import GeomLProp_CLProps

    c = edge_curve(edge)
    knots = [c.Knot(i) for i in range(1, c.NbKnots() + 1)]
    props = GeomLProp_CLProps(c, 2, 1e-9)
    kmax = 0.0
    for a, b in zip(knots[:-1], knots[1:]):
        for x in np.linspace(a, b, 65)[:-1]:
            props.SetParameter(float(x))
            kmax = max(kmax, props.Curvature())
    return 1.0 / kmax if kmax > 0 else float("inf")


# --- the run ---------------------------------------------------------------------------------
def main(quick: bool = False) -> int:
    import build123d as bd

    from fabkernel.curves.clearance import find_clashes
    from fabkernel.curves.fit import fit
    from fabkernel.errors import GeometryError

    paths = shared_recordings()
    if paths is None:
        return 1
    rows = []
    for path in paths:
        f = path.name
        data = _thesis_points(path)
        labels = list(data)[:: 8] if quick else list(data)
        for label in labels:
            P = data[label]
            r = {"file": f, "label": label, "n": len(P)}
            t = time.perf_counter()
            e = bd.Edge.make_spline_approx([bd.Vector(*q) for q in P], tol=TOL)
            r["occ_t"] = time.perf_counter() - t
            r["occ_poles"] = edge_curve(e).NbPoles()
            r["occ_dev"] = float(edge_deviation(e, P, TOL).max())

            t = time.perf_counter()
            c = fit(P, tol=TOL, name=label)
            r["fit_t"] = time.perf_counter() - t
            r["fit_poles"] = c.report.poles
            r["fit_dev"] = float(edge_deviation(c.edge, P, TOL).max())

            t = time.perf_counter()
            try:
                cr = fit(P, tol=TOL, r_min=R_MIN, name=label, tube_radius=ROD_RADIUS)
                r["rmin_t"] = time.perf_counter() - t
                d = edge_deviation(cr.edge, P, TOL)
                r["rmin_dev"] = d
                r["rmin_ok"] = min_radius_independent(cr.edge) >= R_MIN * (1 - 1e-6)
                r["rmin_r"] = cr.report.min_radius
                r["rmin_forced"] = float(np.mean(d > TOL))
                t = time.perf_counter()
                sw = sweep_check(cr.edge, ROD_RADIUS, cr.report.length)
                r["sweep_t"] = time.perf_counter() - t
                r["sweep"], r["sweep_valid"], r["sweep_vol"] = sw["ok"], sw["valid"], sw["vol"]
                r["tube_valid"], r["tube_vol"] = tube_check(cr.edge, cr.report.length)
                # does the centreline come back within one OD of itself? (then the rod overlaps)
                r["self_clash"] = bool(find_clashes([cr], TUBE_OD))
            except GeometryError as exc:
                r["rmin_t"] = time.perf_counter() - t
                r["rmin_ok"], r["sweep"], r["rmin_dev"], r["sweep_t"] = False, False, None, 0.0
                r["sweep_valid"], r["sweep_vol"], r["self_clash"] = False, float("nan"), False
                r["tube_valid"], r["tube_vol"] = False, float("nan")
                print("   ", exc)
            t = time.perf_counter()
            gd, gr = global_smoothing(P, R_MIN)
            r["glob_t"] = time.perf_counter() - t
            r["glob_dev"] = gd
            rows.append(r)
            print(
                f"{f[:8]:8s} {label:5s} N={len(P):4d}  occ {r['occ_t']:6.2f}s {r['occ_poles']:4d}p dev {r['occ_dev']:7.2f} | "
                f"fit {r['fit_t']:5.2f}s {r['fit_poles']:4d}p dev {r['fit_dev']:5.2f} | "
                f"r_min {r['rmin_t']:5.2f}s ok={r['rmin_ok']} p95 "
                + (f"{np.percentile(r['rmin_dev'], 95):6.1f}" if r["rmin_dev"] is not None else "   -  ")
                + f" vs global p95 {np.percentile(gd, 95):6.1f} | tube {r['tube_valid']} vol {r['tube_vol']:.3f} | rod {r['sweep']} "
                f"(BRepCheck {r['sweep_valid']}, vol {r['sweep_vol']:.3f}, self-clash {r['self_clash']})",
                flush=True,
            )
    _table(rows)
    return 0


#: Windows of each recording that --windows fits, their length (s), the least time between
#: their starts (s), and the tolerances (mm) it fits them at.
WINDOWS = 4
WINDOW_S = 2.5
WINDOW_STEP_S = 1.0
WINDOW_TOLS = (1.0, 5.0, 25.0)


def hardest_windows(path, decimate: int, count: int = WINDOWS) -> list[tuple[float, dict]]:
    """The ``count`` windows of WINDOW_S with the most turning of the design markers (each
    marker's cleaned trajectory: labels normalised, gaps filled, low-pass, decimated), starts
    WINDOW_STEP_S apart or more: [(start s, label -> (N, 3) points)]."""
    from _common import turning_deg
    from fabkernel.motion import DESIGN_MARKERS, CleanParams, clean, load, trajectories

    motion = load(path, require=())
    duration = motion.duration_s
    starts = np.arange(0.0, max(duration - WINDOW_S, 0.0) + 1e-9, 0.25)
    scored = []
    for a in starts:
        m = clean(motion.select(float(a), float(a) + WINDOW_S), CleanParams(decimate=decimate)).motion
        pts = {}
        for label, pieces in trajectories(m, [l for l in DESIGN_MARKERS if l in m.labels]).items():
            if pieces:
                P = np.asarray(max(pieces, key=len).points)
                if len(P) >= 8:
                    pts[label] = P
        scored.append((sum(turning_deg(P) for P in pts.values()), float(a), pts))
    chosen: list[tuple[float, dict]] = []
    for _, a, pts in sorted(scored, key=lambda x: -x[0]):
        if all(abs(a - b) >= WINDOW_STEP_S for b, _ in chosen):
            chosen.append((a, pts))
        if len(chosen) == count:
            break
    return sorted(chosen, key=lambda x: x[0])


def windows_main(decimate: int) -> int:
    import build123d as bd

    from fabkernel.curves.fit import fit
    from fabkernel.errors import GeometryError

    paths = shared_recordings()
    if paths is None:
        return 1
    print(f"compiled steps of the fit (the walker, the window scan) loaded or compiled: {_warm_up():.1f} s, not timed below")
    rows, nearest = [], []
    for path in paths:
        f = path.name
        for a, pts in hardest_windows(path, decimate):
            print(f"{f} {a:.2f}-{a + WINDOW_S:.2f} s: {len(pts)} markers, {min(map(len, pts.values()))}-"
                  f"{max(map(len, pts.values()))} points", flush=True)
            for label, P in pts.items():
                for tol in WINDOW_TOLS:
                    t = time.perf_counter()
                    e = bd.Edge.make_spline_approx([bd.Vector(*q) for q in P], tol=tol)
                    occ_t = time.perf_counter() - t
                    t = time.perf_counter()
                    try:
                        c = fit(P, tol=tol, r_min=R_MIN, name=label, tube_radius=ROD_RADIUS)
                        ok = min_radius_independent(c.edge) >= R_MIN * (1 - 1e-6)
                        poles = c.report.poles
                    except GeometryError as exc:
                        ok, poles = False, 0
                        print("   ", exc)
                    fit_t = time.perf_counter() - t
                    rows.append({"file": f, "start": a, "label": label, "n": len(P), "tol": tol, "occ_t": occ_t,
                                 "occ_poles": edge_curve(e).NbPoles(), "fit_t": fit_t, "fit_poles": poles,
                                 "rmin_ok": ok})
                nearest.append((_nearest_seconds(P, label), len(P), f"{f} {a:.2f} s {label}"))
    print()
    print(f"{len(rows) // len(WINDOW_TOLS)} curves ({WINDOWS} windows of {WINDOW_S} s per recording, decimate "
          f"{decimate}), r_min {R_MIN:.1f} mm")
    hdr = (f"{'tol':>5s} | {'occ s':>7s} {'fit s':>7s} {'speed':>6s} | {'occ poles':>9s} {'fit poles':>9s} {'ratio':>5s} "
           f"{'>occ':>5s} {'>pts':>5s} | {'r ok':>7s} | {'worst fit s per 1000 pts':>24s}")
    print(hdr)
    print("-" * len(hdr))
    for tol in WINDOW_TOLS:
        g = [r for r in rows if r["tol"] == tol]
        occ_t, fit_t = sum(r["occ_t"] for r in g), sum(r["fit_t"] for r in g)
        op, fp = sum(r["occ_poles"] for r in g), sum(r["fit_poles"] for r in g)
        more = sum(r["fit_poles"] > r["occ_poles"] for r in g)
        over = sum(r["fit_poles"] > r["n"] for r in g)
        ok = sum(r["rmin_ok"] for r in g)
        worst = max(r["fit_t"] / r["n"] * 1000 for r in g)
        print(f"{tol:5g} | {occ_t:7.1f} {fit_t:7.1f} {occ_t / fit_t:5.2f}x | {op:9d} {fp:9d} {fp / op:5.2f} {more:5d} "
              f"{over:5d} | {ok:3d}/{len(g):<3d} | {worst:24.2f}")
    print("targets: speed >= 5x, poles ratio <= 1 with none above OCC's or the points', every r_min kept")
    per = sorted((t / n * 1000.0, t, n, name) for t, n, name in nearest)
    print(f"the nearest curve keeping r_min alone (the same for every tol), per 1000 points: median {per[len(per) // 2][0]:.2f} s, "
          f"worst {per[-1][0]:.2f} s ({per[-1][3]}, {per[-1][2]} points in {per[-1][1]:.2f} s)")
    for path in paths:  # a whole recording's longest design curve, as the thesis decimates it
        pts = thesis_points(path)
        label = max((l for l in pts if l in WHOLE_MARKERS), key=lambda l: len(pts[l]))
        t = _nearest_seconds(pts[label], label)
        print(f"  {path.name} {label}, the whole recording: {len(pts[label])} points in {t:.2f} s")
    print("target: under 1 s for 1000 points")
    return 0


#: The markers whose whole-recording curve --windows also times (the longest of them).
WHOLE_MARKERS = ("LELB", "RELB", "LKNE", "RKNE")


def _warm_up() -> float:
    """Seconds of a first r_min fit of a small curve: numba compiles the fit's steps on their
    first use after an install (then loads them from its cache beside the modules), which a
    designer pays once, not per fit."""
    from fabkernel.curves.fit import fit

    s = np.linspace(0.0, np.pi, 40)
    t = time.perf_counter()
    fit(np.column_stack([60.0 * np.cos(s), 60.0 * np.sin(s), 0.0 * s]), tol=1.0, r_min=R_MIN)
    return time.perf_counter() - t


def _nearest_seconds(P: np.ndarray, label: str) -> float:
    """Seconds of the fit's stages 1-3 on P: the tol fit, then the nearest curve keeping R_MIN."""
    from fabkernel.curves import _rmin
    from fabkernel.curves.fit import _nearest, _Problem, _Spline
    from fabkernel.curves.fit.lsq import _fit_tol

    t = time.perf_counter()
    pb = _Problem(np.asarray(P, float), 3, False, 1.0)
    sp = _Spline(pb.initial_breaks(), 3, False)
    sp, _, _ = _fit_tol(pb, sp, pb.u.copy(), np.zeros(len(sp.breaks) - 1))
    if _rmin.violations(sp, R_MIN).any():
        _nearest(pb, R_MIN, label)
    return time.perf_counter() - t


def _table(rows):
    print()
    print(f"tol = {TOL} mm, r_min = 3 x {TUBE_OD} = {R_MIN:.1f} mm, sweep: solid rod r = {ROD_RADIUS} mm")
    groups = {}
    for r in rows:
        groups.setdefault(r["file"], []).append(r)
    groups["ALL"] = rows
    hdr = (
        f"{'set':24s} {'n':>3s} | {'occ s':>7s} {'fit s':>6s} {'speed':>6s} | {'occ poles':>9s} {'fit poles':>9s} {'ratio':>5s} | "
        f"{'occ maxdev':>10s} {'fit maxdev':>10s} {'fit<=tol':>8s} | {'rmin s':>6s} {'r ok':>5s} {'p95 ours':>8s} {'p95 glob':>8s} "
        f"{'ratio':>5s} {'med ratio':>9s} {'>tol pts':>8s} | {'sweep ok':>8s} {'BRepChk':>7s} {'ok|clear':>8s}"
    )
    print(hdr)
    print("-" * len(hdr))
    for name, g in groups.items():
        occ_t = sum(r["occ_t"] for r in g)
        fit_t = sum(r["fit_t"] for r in g)
        op = sum(r["occ_poles"] for r in g)
        fp = sum(r["fit_poles"] for r in g)
        od = max(r["occ_dev"] for r in g)
        fd = max(r["fit_dev"] for r in g)
        within = sum(r["fit_dev"] <= TOL for r in g)
        rt = sum(r["rmin_t"] for r in g)
        rok = sum(bool(r["rmin_ok"]) for r in g)
        good = [r for r in g if r["rmin_dev"] is not None]
        ours = np.concatenate([r["rmin_dev"] for r in good]) if good else np.zeros(1)
        glob = np.concatenate([r["glob_dev"] for r in g])
        p_o, p_g = np.percentile(ours, 95), np.percentile(glob, 95)
        per = [np.percentile(r["rmin_dev"], 95) / max(np.percentile(r["glob_dev"], 95), 1e-9) for r in good]
        forced = np.mean(ours > TOL)
        sw = sum(bool(r["sweep"]) for r in g)
        bc = sum(bool(r["sweep_valid"]) for r in g)
        clear = [r for r in g if not r["self_clash"] and r["rmin_dev"] is not None]
        swc = sum(bool(r["sweep"]) for r in clear)
        vols = [r["sweep_vol"] for r in g if np.isfinite(r.get("sweep_vol", np.nan))]
        tv = sum(bool(r["tube_valid"]) for r in g)
        tvc = sum(bool(r["tube_valid"]) for r in clear)
        tvols = [r["tube_vol"] for r in g if np.isfinite(r.get("tube_vol", np.nan))]
        print(
            f"{name[:24]:24s} {len(g):3d} | {occ_t:7.1f} {fit_t:6.2f} {occ_t / fit_t:5.0f}x | {op:9d} {fp:9d} {fp / op:5.2f} | "
            f"{od:10.1f} {fd:10.3f} {within:4d}/{len(g):<3d} | {rt:6.1f} {rok:2d}/{len(g):<2d} {p_o:8.1f} {p_g:8.1f} "
            f"{p_o / p_g:5.2f} {np.median(per) if per else float('nan'):9.2f} {forced:8.1%} | {sw:3d}/{len(g):<3d} "
            f"{bc:3d}/{len(g):<3d} {swc:3d}/{len(clear):<3d}  vol {min(vols, default=np.nan):.3f}..{max(vols, default=np.nan):.3f} | "
            f"tube 42.4x3.2 valid {tv}/{len(g)}, {tvc}/{len(clear)} of the curves clear of themselves, "
            f"vol {min(tvols, default=np.nan):.4f}..{max(tvols, default=np.nan):.4f}"
        )
    print(
        "p95 ours/glob: pooled over all points of the set; med ratio: median over curves of "
        "(p95 ours / p95 global); >tol pts: share of points in forced stretches.\n"
        f"sweep ok: solid built, BRepCheck-valid and volume within {SWEEP_VOLUME_TOL:.1%} of pi r^2 L; BRepChk: "
        "BRepCheck-valid only; ok|clear: sweep ok among curves with no self-clash closer than one OD.\n"
        "tube 42.4x3.2: fabkernel.parts.tube.sweep_tube along the design curve, BRepCheck-valid; it refuses a "
        "curve that comes back within one OD of itself (the tube would cross itself); vol = precise volume / "
        "(annulus area x length)."
    )


if __name__ == "__main__":
    if "--windows" in sys.argv:
        dec = int(sys.argv[sys.argv.index("--decimate") + 1]) if "--decimate" in sys.argv else 1
        sys.exit(windows_main(dec))
    sys.exit(main(quick="--quick" in sys.argv))
