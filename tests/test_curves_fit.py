"""Tests of fabkernel.curves.fit: exact B-spline design curves from trajectory points.

Every guarantee is checked here independently of the fit report: deviations by OCC's own
projection (GeomAPI_ProjectPointOnCurve) or dense OCC sampling + KD-tree, radii by OCC's
GeomLProp curvature at 64 samples per knot span.
"""

from __future__ import annotations

from fabkernel.motion import thesis_points

import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import load_benchmark, mocap_dir
from fabkernel.curves.fit import FIT_FORCED_SLACK, DesignCurve, FitReport, fit
from fabkernel.errors import GeometryError, InputError

R_MIN = 3 * 42.4


# --- independent measurements (OCC only) -----------------------------------------------------
def _curve(edge):
    from OCP.BRep import BRep_Tool

    return BRep_Tool.Curve_s(edge.wrapped, 0.0, 1.0)


def occ_samples(edge, n):
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    ad = BRepAdaptor_Curve(edge.wrapped)
    out = np.empty((n, 3))
    for i, x in enumerate(np.linspace(ad.FirstParameter(), ad.LastParameter(), n)):
        p = ad.Value(float(x))
        out[i] = (p.X(), p.Y(), p.Z())
    return out


def occ_deviation(edge, P, tol=0.0):
    """Distance of each point to the edge: dense-sample KD-tree (an upper bound), replaced by
    OCC's projection wherever the bound exceeds half of tol."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve
    from OCP.gp import gp_Pnt

    c = _curve(edge)
    X = occ_samples(edge, max(40 * c.NbPoles(), 20 * len(P), 4000))
    d, _ = cKDTree(X).query(P)
    for i in np.flatnonzero(d > 0.5 * tol):
        pr = GeomAPI_ProjectPointOnCurve(gp_Pnt(*map(float, P[i])), c)
        if pr.NbPoints():
            d[i] = min(d[i], pr.LowerDistance())
    return d


def occ_min_radius(edge, per_span=64):
    from OCP.GeomLProp import GeomLProp_CLProps

    c = _curve(edge)
    knots = [c.Knot(i) for i in range(1, c.NbKnots() + 1)]
    props = GeomLProp_CLProps(c, 2, 1e-9)
    kmax, radii = 0.0, []
    for a, b in zip(knots[:-1], knots[1:]):
        for x in np.linspace(a, b, per_span + 1)[:-1]:
            props.SetParameter(float(x))
            k = props.Curvature()
            kmax = max(kmax, k)
            radii.append(1 / k if k > 0 else np.inf)
    return (1.0 / kmax if kmax > 0 else np.inf), np.array(radii)


def one_bspline(edge):
    from OCP.GeomAbs import GeomAbs_BSplineCurve

    return edge.geom_type.name == "BSPLINE" and _curve(edge).DynamicType().Name() == "Geom_BSplineCurve"


# --- synthetic cases -------------------------------------------------------------------------
def test_circle_periodic_radius_everywhere():
    R = 300.0
    th = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    P = np.c_[R * np.cos(th), R * np.sin(th), np.zeros_like(th)]
    c = fit(P, tol=0.05, periodic=True, name="circle")
    assert isinstance(c, DesignCurve) and isinstance(c.report, FitReport)
    g = _curve(c.edge)
    assert g.IsPeriodic() and g.IsClosed() and c.edge.is_closed
    assert one_bspline(c.edge)
    assert occ_deviation(c.edge, P, 0.05).max() <= 0.05
    rmin, radii = occ_min_radius(c.edge)
    assert np.all(np.abs(radii - R) < 0.01 * R)  # radius ~R everywhere
    assert abs(c.report.min_radius - rmin) < 1e-3 * R


def test_circle_with_repeated_first_point_is_periodic():
    th = np.linspace(0, 2 * np.pi, 41)  # last == first
    P = np.c_[100 * np.cos(th), 100 * np.sin(th), 5 * np.sin(3 * th)]
    c = fit(P, tol=0.2, periodic=True)
    assert _curve(c.edge).IsPeriodic()
    assert occ_deviation(c.edge, P, 0.2).max() <= 0.2


def test_helix_radius():
    a, b = 100.0, 30.0  # radius of curvature of a helix: (a^2 + b^2) / a
    th = np.linspace(0, 6 * np.pi, 400)
    P = np.c_[a * np.cos(th), a * np.sin(th), b * th]
    c = fit(P, tol=0.02, name="helix")
    expect = (a * a + b * b) / a
    assert occ_deviation(c.edge, P, 0.02).max() <= 0.02
    _, radii = occ_min_radius(c.edge)
    inner = radii[len(radii) // 20 : -len(radii) // 20]  # the clamped ends wobble slightly
    assert np.all(np.abs(inner - expect) < 0.02 * expect)
    assert c.report.poles < len(P) / 4


def _corner(step=10.0, leg=1000.0):
    a = np.arange(0.0, leg + step / 2, step)
    return np.r_[np.c_[a, 0 * a, 0 * a], np.c_[leg + 0 * a[1:], a[1:], 0 * a[1:]]], len(a) - 1


def test_corner_is_rounded_locally():
    P, ic = _corner()
    c = fit(P, tol=1.0, r_min=R_MIN, name="corner")
    rmin, _ = occ_min_radius(c.edge)
    assert rmin >= R_MIN
    assert c.report.min_radius >= R_MIN
    d = occ_deviation(c.edge, P, 1.0)
    # the straight parts well away from the corner stay within tol
    far = np.abs(np.arange(len(P)) - ic) > 60  # > 600 mm of arc from the corner
    assert d[far].max() <= 1.0
    # the forced stretch contains the corner and is reported
    assert c.report.forced and not c.report.ok
    assert any(f.first <= ic <= f.last for f in c.report.forced)
    worst = max(c.report.forced, key=lambda f: f.max_dev)
    assert worst.max_dev == pytest.approx(d.max(), rel=0.05)
    # every point beyond tol lies in a reported stretch
    flagged = np.zeros(len(P), bool)
    for f in c.report.forced:
        flagged[f.first : f.last + 1] = True
    assert np.all(flagged[d > 1.0 + 1e-6])
    # an arc of r_min tangent to both legs strays r(sqrt2 - 1) = 52.7 mm; allow 2x for the spline
    assert d.max() < 2 * R_MIN * (np.sqrt(2) - 1)
    assert "forced" in str(c.report) and "corner" in str(c.report)


def test_line_and_report_fields():
    P = np.c_[np.linspace(0, 1000, 50), np.linspace(0, 500, 50), np.zeros(50)]
    c = fit(P, tol=0.5, r_min=200.0, name="line")
    r = c.report
    assert r.name == "line" and r.tol == 0.5 and r.r_min == 200.0
    assert r.ok and not r.forced and r.max_dev <= 0.5 and r.p95_dev <= r.max_dev
    assert r.min_radius > 1e6 or not np.isfinite(r.min_radius)
    assert c.sample(7).shape == (7, 3)
    assert np.allclose(c.sample(2), P[[0, -1]], atol=0.5)
    assert "line" in str(r) and "poles" in str(r)


def test_sample_agrees_with_occ():
    th = np.linspace(0, 3, 60)
    P = np.c_[200 * np.cos(th), 150 * np.sin(2 * th), 30 * th]
    c = fit(P, tol=0.1)
    X = c.sample(500)
    assert cKDTree(occ_samples(c.edge, 20000)).query(X)[0].max() < 0.1


def test_impossible_r_min_raises_with_location():
    # a tiny closed loop: no periodic curve round 4 points 10 mm apart can have r >= 1 km
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    P = np.c_[10 * np.cos(th), 10 * np.sin(th), 0 * th]
    with pytest.raises(GeometryError, match=r"loop.*radius.*r_min 1000.*arc length"):
        fit(P, tol=0.5, r_min=1000.0, periodic=True, name="loop")


# --- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "points, kw, match",
    [
        (np.zeros((3, 3)) + np.arange(3)[:, None], {}, "3 points"),
        (np.ones((10, 3)), {}, "coincide"),
        (np.r_[np.eye(3), [[np.nan, 0, 0]], np.eye(3)], {}, "point 3"),
        (np.r_[np.eye(3), [[np.inf, 0, 0]], np.eye(3)], {}, "non-finite"),
        (np.eye(3).repeat(2, 0) * 100, {"tol": 0.0}, "tol=0.0"),
        (np.eye(3).repeat(2, 0) * 100, {"tol": -1}, "tol=-1"),
        (np.eye(3).repeat(2, 0) * 100, {"r_min": 0.0}, "r_min=0.0"),
        (np.eye(3).repeat(2, 0) * 100, {"r_min": -5}, "r_min=-5"),
        (np.eye(3).repeat(2, 0) * 100, {"r_min": 20.0, "tube_radius": 21.2}, "tube radius"),
        (np.zeros((10, 2)), {}, "shape"),
        (np.eye(3).repeat(2, 0) * 100, {"degree": 7}, "degree"),
    ],
)
def test_bad_input(points, kw, match):
    kw = {"tol": 1.0, **kw}
    with pytest.raises(InputError, match=match):
        fit(points, name="bad", **kw)


def test_bad_input_is_value_error():
    with pytest.raises(ValueError):
        fit(np.zeros((2, 3)), tol=1.0)


# --- real recordings -------------------------------------------------------------------------
_thesis_points = thesis_points  # fabkernel.motion: cleaned and decimated as in the thesis


@pytest.fixture(scope="module")
def recordings():
    d = mocap_dir()
    files = ["85_02.c3d", "HDM_mm_01-02_03_120.c3d"]
    if not all((d / f).exists() for f in files):
        pytest.skip(f"recordings not in {d}")
    return {f: _thesis_points(d / f) for f in files}


SUBSET = ["LTOE", "RFIN", "C7", "LKNE"]


@pytest.mark.slow
def test_real_tol_vs_occ_approx(recordings):
    import build123d as bd

    t_occ = t_fit = 0.0
    p_occ = p_fit = 0
    data = recordings["85_02.c3d"]
    for label in SUBSET:
        P = data[label]
        t = time.perf_counter()
        e = bd.Edge.make_spline_approx([bd.Vector(*q) for q in P], tol=1.0)
        t_occ += time.perf_counter() - t
        p_occ += _curve(e).NbPoles()
        t = time.perf_counter()
        c = fit(P, tol=1.0, name=label)
        t_fit += time.perf_counter() - t
        p_fit += c.report.poles
        assert one_bspline(c.edge)
        assert occ_deviation(c.edge, P, 1.0).max() <= 1.0, label
        assert c.report.max_dev <= 1.0 and c.report.ok or c.report.min_radius >= 0
    assert p_fit < 0.8 * p_occ  # speed is measured by benchmarks/bench_curves_fit.py


@pytest.mark.slow
def test_real_long_recording_tol(recordings):
    P = recordings["HDM_mm_01-02_03_120.c3d"]["RFIN"]
    c = fit(P, tol=1.0, name="RFIN")
    assert occ_deviation(c.edge, P, 1.0).max() <= 1.0
    # OCC's approximator keeps about one pole per point; the issue asks for at most 0.6 x
    assert c.report.poles < 0.6 * len(P)


@pytest.mark.slow
@pytest.mark.parametrize("label", SUBSET)
def test_real_r_min(recordings, label):
    P = recordings["85_02.c3d"][label]
    c = fit(P, tol=1.0, r_min=R_MIN, name=label, tube_radius=21.2)
    rmin, _ = occ_min_radius(c.edge)
    assert rmin >= R_MIN * (1 - 1e-9), (label, rmin)
    d = occ_deviation(c.edge, P, 1.0)
    flagged = np.zeros(len(P), bool)
    for f in c.report.forced:
        flagged[f.first : f.last + 1] = True
    assert np.all(flagged[d > 1.0 + 1e-3])  # every point beyond tol is in a reported stretch
    # the report measures each point against the curve near its own parameter (the movement's
    # own stretch), so it can only be larger than the global distance measured here
    assert c.report.p95_dev >= np.percentile(d, 95) - 0.05
    assert c.report.max_dev >= d.max() - 0.05


@pytest.mark.slow
def test_real_r_min_is_local_against_global_smoothing(recordings, workers):
    """Rounding only where the movement turns too tight keeps most of it: the pooled p95
    deviation is a fraction of what one smoothing weight for the whole curve needs (the
    benchmark asks <= 0.25 over all 82 curves; a local smoothing penalty reached 0.8-0.9)."""
    from fabkernel.designs.stages import fit_job

    glob = load_benchmark("bench_curves_fit").global_smoothing  # one weight for the whole curve
    data = recordings["85_02.c3d"]
    labels = ["LFRM", "RELB", "RFHD"]
    fits = workers.map_async(fit_job, [(label, data[label], 1.0, R_MIN) for label in labels])  # on the workers
    base = [glob(data[label], R_MIN)[0] for label in labels]  # meanwhile here
    ours = []
    for label, c in zip(labels, fits.result()):
        assert occ_min_radius(c.edge)[0] >= R_MIN * (1 - 1e-9)
        ours.append(occ_deviation(c.edge, data[label], 1.0))
    ratio = np.percentile(np.concatenate(ours), 95) / np.percentile(np.concatenate(base), 95)
    assert ratio <= 0.4, ratio


def test_gentle_stretches_keep_tol_next_to_a_hairpin():
    """A wide S-curve (radii 600 mm) with one footfall-like hairpin: the hairpin is rounded
    (radius >= r_min everywhere), the S-curve far from it stays within tol."""
    t = np.linspace(0.0, 2 * np.pi, 400)
    S = np.c_[600 * np.sin(t), 600 * (1 - np.cos(t)) * np.sign(np.pi - t), 0 * t]
    S = S[np.r_[True, np.linalg.norm(np.diff(S, axis=0), axis=1) > 1e-9]]
    # a hairpin 300 mm down and back up at the start, legs 20 mm apart
    z = np.linspace(0.0, 300.0, 40)
    down = np.c_[0 * z - 10, 0 * z, 300 - z]
    up = np.c_[0 * z + 10, 0 * z, z]
    P = np.vstack([down, up, S + [10.0, 0.0, 300.0]])
    P = P[np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-6]]
    c = fit(P, tol=1.0, r_min=R_MIN, name="hairpin")
    assert occ_min_radius(c.edge)[0] >= R_MIN * (1 - 1e-9)
    d = occ_deviation(c.edge, P, 1.0)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    far = s > 600.0 + 4 * R_MIN  # past the hairpin (600 mm of legs) by four bend radii
    assert far.sum() > 200
    assert d[far].max() <= 1.0, d[far].max()
    # the hairpin itself needs about a bend radius; it is reported as forced
    assert R_MIN * 0.3 < d.max() < 2.5 * R_MIN
    assert c.report.forced and c.report.forced[0].first < 80


def _corner_then_s(n_s=400):
    """A 400 mm leg down onto the floor, a right-angled corner, then an S-curve on the floor
    (two turns of 600 mm radius, drawn out along x so that it never comes back past the
    corner) with a tremor on it: 3 mm up and down every 200 mm, gentler than r_min."""
    t = np.linspace(0.0, 2 * np.pi, n_s)
    S = np.c_[600 * np.sin(t) + 300 * t, 600 * (1 - np.cos(t)) * np.sign(np.pi - t), 0 * t]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(S, axis=0), axis=1))]
    S[:, 2] = 3.0 * np.sin(2 * np.pi * s / 200.0)
    z = np.linspace(400.0, 0.0, 40)
    P = np.vstack([np.c_[0 * z, 0 * z, z], S[1:]])
    return P[np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-6]]


def _nearest_deviation(P, r_min):
    """Each point's distance (OCC) to the curve nearest the points that keeps r_min: the
    fit's own starting curve, which no tol changes."""
    from fabkernel.curves._bspline import _to_edge
    from fabkernel.curves.fit import _nearest, _Problem

    near, _ = _nearest(_Problem(np.asarray(P, float), 3, False, 1.0), r_min, "nearest")
    edge = _to_edge(near, "nearest")
    assert occ_min_radius(edge)[0] >= r_min * (1 - 1e-9)
    return occ_deviation(edge, P, 1.0)


def occ_turning_deg(edge, n=20000):
    """Total turning of the edge (degrees): the angles between OCC's dense chords, summed."""
    X = occ_samples(edge, n)
    a = np.diff(X, axis=0)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return float(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a[1:], a[:-1]), -1.0, 1.0)).sum()))


def test_tol_decides_how_calm_a_rounded_curve_is():
    """Past a rounded corner the curve is back within tol of the movement at every tol; a
    larger tol makes it calmer (it turns less in all); and no point is ever farther from the
    curve than tol or, where the nearest curve keeping r_min is farther, that distance and a
    fifth of tol: the points beyond tol are the ones r_min forces."""
    P = _corner_then_s()
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    far = s > 400.0 + 4 * R_MIN  # four bend radii past the corner
    floor = _nearest_deviation(P, R_MIN)
    assert floor[far].max() <= 2.0  # the S-curve is gentler than r_min: nothing forced there
    dev, turn = {}, {}
    for tol in (2.0, 10.0):
        c = fit(P, tol=tol, r_min=R_MIN, name=f"corner {tol:g}")
        assert occ_min_radius(c.edge)[0] >= R_MIN * (1 - 1e-9)
        d = dev[tol] = occ_deviation(c.edge, P, tol)
        turn[tol] = occ_turning_deg(c.edge)
        assert d[far].max() <= tol, (tol, d[far].max())
        band = np.maximum(tol, floor + FIT_FORCED_SLACK * tol)
        assert np.all(d <= band + 0.05), (tol, (d - band).max())
        flagged = np.zeros(len(P), bool)
        for f in c.report.forced:
            flagged[f.first : f.last + 1] = True
        assert np.all(flagged[d > tol + 1e-3])
        assert not flagged[far].any()
    # the knob acts: tol 2 keeps the 3 mm tremor in part, tol 10 leaves it out
    assert turn[10.0] < 0.95 * turn[2.0], turn
    assert dev[2.0].mean() < dev[10.0].mean()
    assert np.mean(dev[2.0] <= 2.0) > np.mean(dev[10.0] <= 2.0)


@pytest.mark.slow
@pytest.mark.parametrize("label", ["LHEE", "LKNE"])
def test_real_rounded_curve_is_the_nearest_r_min_allows(recordings, label, workers):
    """At r_min 350 (the example's), 85_02's heel and knee turn tighter than r_min over most
    of their length. The curve is the nearest that keeps r_min, where the walker's rounded
    path alone lags the movement: its median deviation is at most 0.55 of the walker's (the
    walker's curve pulled once gave 0.52-0.64; sought in rounds it gives 0.43-0.49). At
    tol 5 and 25 no point is farther than its band (tol, or the nearest curve's distance and a
    fifth of tol), and the smaller tol gives the nearer curve on the whole."""
    from fabkernel.curves._bspline import _to_edge
    from fabkernel.curves.fit import _fit_rounded, _Problem
    from fabkernel.designs.stages import fit_job

    P = recordings["85_02.c3d"][label]
    tols = (5.0, 25.0)
    fits = workers.map_async(fit_job, [(label, P, tol, 350.0) for tol in tols])  # while the rest is measured here
    walker, _ = _fit_rounded(_Problem(np.asarray(P, float), 3, False, 5.0), 350.0, label)
    d_walk = occ_deviation(_to_edge(walker, label), P, 5.0)
    floor = _nearest_deviation(P, 350.0)
    dev = {}
    for tol, c in zip(tols, fits.result()):
        assert occ_min_radius(c.edge)[0] >= 350.0 * (1 - 1e-9)
        dev[tol] = d = occ_deviation(c.edge, P, tol)
        band = np.maximum(tol, floor + FIT_FORCED_SLACK * tol)
        assert np.all(d <= band + 0.05), (tol, (d - band).max())
        assert np.median(d) <= 0.55 * np.median(d_walk), (tol, np.median(d), np.median(d_walk))
    assert dev[5.0].mean() <= dev[25.0].mean()


@pytest.mark.slow
def test_a_smaller_tol_never_gives_a_farther_or_calmer_curve(recordings, workers):
    """HDM's left elbow at r_min 350 (its first 300 points, 10 s of the dance): r_min forces
    the curve off the movement over most of it. At tol 2, 5, 10 and 25 every point stays in
    its band, and as tol grows the mean distance of the points to the curve (OCC's
    projection of every point) never falls and the total turning (OCC's chords) never rises.
    Before the calm curves were made on a ladder of tolerances, tol 5's curve was farther
    from this elbow than tol 25's (60.63 against 60.45 mm on the mean). (Here no calmer
    curve is found at all: every rung of the ladder turns more than the nearest curve, so
    every tol gives the nearest curve; the knob acting is held by
    test_tol_decides_how_calm_a_rounded_curve_is and bench_curves_tol.)"""
    from fabkernel.designs.stages import fit_job

    P = np.asarray(recordings["HDM_mm_01-02_03_120.c3d"]["LELB"], float)[:300]
    tols = (2.0, 5.0, 10.0, 25.0)
    fits = workers.map_async(fit_job, [(f"LELB {tol:g}", P, tol, 350.0) for tol in tols])  # the fits on the workers
    floor = _nearest_deviation(P, 350.0)
    seen = []
    for tol, c in zip(tols, fits.result()):
        assert occ_min_radius(c.edge)[0] >= 350.0 * (1 - 1e-9)
        d = occ_deviation(c.edge, P, 0.0)
        band = np.maximum(tol, floor + FIT_FORCED_SLACK * tol)
        assert np.all(d <= band + 0.05), (tol, (d - band).max())
        assert c.report.max_dev == pytest.approx(d.max(), abs=1e-3)
        seen.append((tol, d.mean(), occ_turning_deg(c.edge)))
    for (t0, m0, a0), (t1, m1, a1) in zip(seen[:-1], seen[1:]):
        # a micrometre and a thousandth of a degree: what OCC's projection and chords leave
        assert m1 >= m0 - 1e-3, f"tol {t1:g} is nearer on the mean than tol {t0:g}: {m1:.4f} < {m0:.4f} mm"
        assert a1 <= a0 + 1e-3, f"tol {t1:g} turns more than tol {t0:g}: {a1:.3f} > {a0:.3f} deg"


def test_translated_curve_is_the_same_curve_moved():
    """A lifted design curve is exact: its poles and every point move by the offset, its knots
    and report stay."""
    from fabkernel.curves.fit import fit

    t = np.linspace(0, 2 * np.pi, 120)
    pts = np.c_[1500 * np.cos(t), 900 * np.sin(t), 300 + 200 * np.sin(2 * t)]
    dc = fit(pts, tol=5.0, r_min=300.0, name="ring")
    moved = dc.translated((10.0, -20.0, 175.5))
    assert np.allclose(moved.poles, dc.poles + (10.0, -20.0, 175.5), atol=1e-9)
    assert np.array_equal(moved.knots, dc.knots) and moved.report is dc.report
    for u in np.linspace(0.0, 1.0, 7):
        a, b = dc.edge.position_at(u), moved.edge.position_at(u)
        assert tuple(b - a) == pytest.approx((10.0, -20.0, 175.5), abs=1e-6)
