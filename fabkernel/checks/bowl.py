"""The skate bowl's checks (thesis 4.3.1-4.3.2, after BS EN 14974:2006 as the thesis quotes it),
each measured on the built solids and their B-rep faces, never on the project's values.

* ``bowl.flat_width``: the flat bottom across, from its border along the border's inward
  normal to the other side, against the transition radius (the half-pipe's flat);
* ``bowl.free_fall``: 1 m out from the lip in plan, down to the surface there (the deck's top,
  the wall's top, the bowl itself, or the ground round the deck);
* ``bowl.coping_forward``, ``bowl.coping_upward``, ``bowl.coping_od``: the coping pipes cut by
  each frame's plane: how far the cut stands inward of the lip's vertical and above the deck's
  top, and its narrowest width across (a caliper);
* ``bowl.edge_round``: the curvature of the deck's round face along its outer edge;
* ``bowl.arc_radius`` (and ``bowl.arc_radius_thesis``): the riding face's curvature in each
  frame's plane.

A rule broken somewhere gives one finding per place; a rule that holds everywhere gives one
``info`` finding with its worst measured value and where it was found, so that every check
shows in the findings. Everything here works face by face (surface evaluation, wires
discretised, plane sections of the coping pipes): no boolean on the lofted shell solid.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import tables
from ..findings import Finding, Severity
from ..parts.coping import FORWARD_RANGE_MM, UPWARD_RANGE_MM
from ..parts.shell import level_faces, riding_faces

__all__ = ["CopingCut", "arc_radius", "bowl_checks", "caliper_width", "coping_cuts", "coping_forward", "coping_od",
           "coping_upward", "edge_round", "flat_width", "free_fall", "profile_radii", "wire_points"]

#: the flat's border is divided this far apart (mm) for its width across
FLAT_STEP_MM = 250.0
#: a division's normal is square to the chord between the border's points this far (mm) either side
TANGENT_BASE_MM = 50.0
#: outlines are read as polygons with points this far apart (mm)
OUTLINE_STEP_MM = 20.0
#: EN 14974 as the thesis quotes it: the free fall is measured this far (mm) out from the perimeter
FREE_FALL_REACH_MM = 1000.0
#: the frame's plane cuts the coping's faces that come within half this (mm) of the lip point in
#: plan, and the cut is kept there
CUT_SQUARE_MM = 300.0
#: points per edge of a coping cut
CUT_SAMPLES = 361
#: a cut narrower than this share of the typical one (a piece's end in the frame's plane) is
#: made again this far (mm) along the lip either side
JOINT_NARROW = 0.9
JOINT_SHIFT_MM = 2.0
#: shares of the riding arc (below the coping's groove) at which its radius is measured
ARC_SHARES = (0.2, 0.5, 0.8)
#: the round face is sampled on this grid (u x v)
ROUND_GRID = (60, 5)
#: the EN 14974 wall ramp's radius range (mm, thesis 4.3.1 Fig. 142)
ARC_RANGE_MM = (1000.0, 3000.0)

def _held(breaches: list[Finding], worst: Finding) -> list[Finding]:
    """The breaches, or where there are none, the worst measure as one ``info`` finding."""
    return breaches if breaches else [replace(worst, severity=Severity.INFO)]


def _loc(p) -> tuple[float, float, float]:
    return tuple(float(c) for c in p)  # type: ignore[return-value]


def wire_points(wire, step: float) -> np.ndarray:
    """Points of ``wire`` (a build123d Wire or Edge) about ``step`` mm apart along it (OCC's
    uniform abscissa), (n, 3), once round a closed one."""
    from OCP.BRepAdaptor import BRepAdaptor_CompCurve, BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_UniformAbscissa
    from OCP.TopoDS import TopoDS

    w = wire.wrapped
    curve = BRepAdaptor_CompCurve(TopoDS.Wire_s(w)) if w.ShapeType().name == "TopAbs_WIRE" else BRepAdaptor_Curve(w)
    length = float(wire.length)
    n = max(int(np.ceil(length / step)), 8)
    ua = GCPnts_UniformAbscissa(curve, n + 1, 1e-6)  # closed: the last point is the first again
    P = []
    for k in range(1, ua.NbPoints()):
        p = curve.Value(ua.Parameter(k))
        P.append((p.X(), p.Y(), p.Z()))
    return np.array(P)


def _plan_polygon(face):
    """The planar ``face``'s outline in plan, holes and all, as a shapely Polygon."""
    from shapely.geometry import Polygon

    outer = face.outer_wire()
    holes = [w for w in face.wires() if not w.wrapped.IsSame(outer.wrapped)]
    return Polygon(wire_points(outer, OUTLINE_STEP_MM)[:, :2],
                   [wire_points(h, OUTLINE_STEP_MM)[:, :2] for h in holes]).buffer(0)


# --- the flat bottom ------------------------------------------------------------------------


def flat_width(solid, z: float, radius: float, *, part: str = "shell") -> list[Finding]:
    """``bowl.flat_width``: the planar face of ``solid`` at height ``z`` (the flat bottom),
    from each division of its outer border (about FLAT_STEP_MM apart) along the border's inward
    normal in plan to where it leaves the flat again, against ``radius``."""
    from shapely.geometry import LineString, Point

    faces = level_faces(solid, z)
    if not faces:
        return [Finding.of("bowl.flat_width", measured=0.0, limit=radius, parts=(part,),
                           advice=f"the {part} has no flat face at z = {z:.0f} mm: no flat bottom to ride out on")]
    flat = max(faces, key=lambda f: f.area)
    poly = _plan_polygon(flat)
    # the border as points OUTLINE_STEP_MM apart; each division's normal square to the chord
    # between its neighbours TANGENT_BASE_MM either side (the lofted border wavers by a few
    # mm round the arcs' feet, where its own tangent turns)
    D = wire_points(flat.outer_wire(), OUTLINE_STEP_MM)
    k, m = max(int(round(FLAT_STEP_MM / OUTLINE_STEP_MM)), 1), max(int(round(TANGENT_BASE_MM / OUTLINE_STEP_MM)), 1)
    at = np.arange(0, len(D), k)
    P, T = D[at], D[(at + m) % len(D)] - D[(at - m) % len(D)]
    reach = 2.0 * float(np.hypot(*np.ptp(np.asarray(poly.exterior.coords), axis=0)))
    out, worst = [], None
    for p, t in zip(P, T):
        n = np.array([-t[1], t[0]])
        n /= np.linalg.norm(n)
        if not poly.contains(Point(*(p[:2] + 1.0 * n))):
            n = -n
        hit = LineString([p[:2], p[:2] + reach * n]).intersection(poly.boundary)
        pts = np.array([c for g in getattr(hit, "geoms", [hit]) for c in g.coords]) if not hit.is_empty else np.zeros((0, 2))
        d = np.linalg.norm(pts - p[:2], axis=1) if len(pts) else np.array([])
        d = d[d > 1.0]
        width = float(d.min()) if len(d) else 0.0
        f = Finding.of("bowl.flat_width", measured=width, limit=radius, parts=(part,), location=_loc(p),
                       advice=f"the flat bottom is {width:.0f} mm across from here, the transition radius "
                              f"{radius:.0f} mm")
        if width < radius:
            out.append(replace(f, advice=f.advice + ": narrower than a half-pipe's flat"))
        if worst is None or width < worst.measured:
            worst = f
    return _held(out, worst)


# --- the free fall --------------------------------------------------------------------------


def _top_face(solid):
    """The largest planar face at the top of ``solid`` and its height."""
    z = float(solid.bounding_box().max.Z)
    faces = level_faces(solid, z)
    return (max(faces, key=lambda f: f.area) if faces else None), z


def _drop_onto(faces, p) -> float | None:
    """The highest point of ``faces`` on the vertical through ``p`` below it, or None."""
    from OCP.BRepIntCurveSurface import BRepIntCurveSurface_Inter
    from OCP.gp import gp_Dir, gp_Lin, gp_Pnt

    best = None
    line = gp_Lin(gp_Pnt(float(p[0]), float(p[1]), float(p[2])), gp_Dir(0.0, 0.0, -1.0))
    for face in faces:
        inter = BRepIntCurveSurface_Inter()
        inter.Init(face.wrapped, line, 1e-6)
        while inter.More():
            z = inter.Pnt().Z()
            if z <= p[2] + 1e-6 and (best is None or z > best):
                best = z
            inter.Next()
    return best


def free_fall(shell, deck, *, ground_mm: float, deck_part: str = "deck", shell_part: str = "shell") -> list[Finding]:
    """``bowl.free_fall``: at every division of the lip (the shell's frames), the point
    FREE_FALL_REACH_MM out from it in plan (away from the bowl), and the height from the lip
    down to the surface there: the deck's top or the wall's top where the point lies on them
    (their top faces' outlines), the shell's highest face under it where it lies over the bowl
    again (the riding face), else the ground ``ground_mm`` under the deck's top."""
    from shapely.geometry import Point, Polygon

    fr = shell.frames
    deck_top, z_deck = _top_face(deck)
    tops = [(deck_part, _plan_polygon(deck_top), z_deck)] if deck_top is not None else []
    tops += [(shell_part, _plan_polygon(f), fr.level) for f in level_faces(shell.solid, fr.level)]
    bowl_plan = Polygon(fr.points[:, :2]).buffer(0)
    ride = None
    z_ground = z_deck - float(ground_mm)
    out, worst = [], None
    for L, n in zip(fr.points, fr.inward):
        q = L[:2] - FREE_FALL_REACH_MM * n[:2]
        where = next(((part, z) for part, poly, z in tops if poly.covers(Point(*q))), None)
        if where is None and bowl_plan.contains(Point(*q)):  # back over the bowl: its topmost face there
            ride = shell.solid.faces() if ride is None else ride
            z = _drop_onto(ride, (q[0], q[1], fr.level))
            where = (shell_part, z) if z is not None else None
        part, z = where if where is not None else ("ground", z_ground)
        fall = float(L[2] - z)
        fall = 0.0 if abs(fall) < 1e-6 else fall
        f = Finding.of("bowl.free_fall", measured=fall, parts=(shell_part,) + ((part,) if part != shell_part else ()),
                       location=(q[0], q[1], z),
                       advice=f"1 m out from the lip the {'ground' if part == 'ground' else 'surface of the ' + part} "
                              f"lies {fall:.0f} mm below it")
        if fall > f.limit:
            out.append(replace(f, advice=f.advice + ": widen the deck or raise the ground round it"))
        if worst is None or fall > worst.measured:
            worst = f
    return _held(out, worst)


# --- the coping -----------------------------------------------------------------------------


@dataclass(frozen=True)
class CopingCut:
    """A frame's plane through the coping: the frame's index, lip point, the pieces it cut, and
    the cut's points as (inward of the lip, up from the deck's top) in mm."""

    frame: int
    point: np.ndarray
    parts: tuple[str, ...]
    x: np.ndarray
    z: np.ndarray


def coping_cuts(solids, ids, frames, z_deck: float) -> list[CopingCut]:
    """The coping pipes (``solids``, named ``ids``) cut by every frame's plane (the plane
    through the lip point square to the lip), within CUT_SQUARE_MM of the lip point. Where a
    piece's end lies in the frame's plane the cut catches only part of the ring: a cut much
    narrower than most is made again JOINT_SHIFT_MM either side, and the widest kept."""
    faces = [(pid, f, f.bounding_box(optimal=False)) for pid, solid in zip(ids, solids) for f in solid.faces()]
    out = []
    for i, (L, T, N) in enumerate(zip(frames.points, frames.tangents, frames.inward)):
        cut = _cut(faces, i, L, T, N, z_deck, 0.0)
        if cut is not None:
            out.append(cut)
    if not out:
        return out
    widths = [caliper_width(np.column_stack([c.x, c.z])) for c in out]
    typical = float(np.median(widths))
    for k, (c, w) in enumerate(zip(out, widths)):
        if w < JOINT_NARROW * typical:
            L, T, N = frames.points[c.frame], frames.tangents[c.frame], frames.inward[c.frame]
            again = [x for x in (_cut(faces, c.frame, L, T, N, z_deck, d) for d in (-JOINT_SHIFT_MM, JOINT_SHIFT_MM))
                     if x is not None]
            out[k] = max([c] + again, key=lambda x: caliper_width(np.column_stack([x.x, x.z])))
    return out


def _cut(faces, i: int, L, T, N, z_deck: float, shift: float) -> CopingCut | None:
    """Frame ``i``'s cut of the coping's faces, by its plane moved ``shift`` mm along the lip."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Section
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt

    half = CUT_SQUARE_MM / 2.0
    O = np.asarray(L, float) + shift * np.asarray(T, float)
    near = [(pid, f) for pid, f, bb in faces
            if bb.min.X - half <= O[0] <= bb.max.X + half and bb.min.Y - half <= O[1] <= bb.max.Y + half
            and _box_crosses(bb, O, T)]
    if not near:
        return None
    plane = gp_Pln(gp_Pnt(*map(float, O)), gp_Dir(*map(float, T)))
    pts, parts = [], []
    for pid, f in near:
        sec = BRepAlgoAPI_Section(f.wrapped, plane)
        exp = TopExp_Explorer(sec.Shape(), TopAbs_EDGE)
        while exp.More():
            c, kept = BRepAdaptor_Curve(TopoDS.Edge_s(exp.Current())), False
            for u in np.linspace(c.FirstParameter(), c.LastParameter(), CUT_SAMPLES):
                p = c.Value(float(u))
                if abs(p.X() - O[0]) <= half and abs(p.Y() - O[1]) <= half:
                    pts.append((p.X(), p.Y(), p.Z()))
                    kept = True
            if kept and pid not in parts:
                parts.append(pid)
            exp.Next()
    if not pts:
        return None
    Q = np.array(pts) - L
    return CopingCut(i, L, tuple(parts), Q @ N, Q[:, 2] + L[2] - z_deck)


def _box_crosses(bb, p, n) -> bool:
    """Whether the plane through ``p`` square to ``n`` passes through the box ``bb``."""
    corners = np.array([(x, y, z) for x in (bb.min.X, bb.max.X) for y in (bb.min.Y, bb.max.Y)
                        for z in (bb.min.Z, bb.max.Z)])
    side = (corners - p) @ n
    return bool(side.min() <= 1e-6 and side.max() >= -1e-6)


def _range_check(rule: str, values, lo: float, hi: float, places, parts, advice) -> tuple[list[Finding], Finding | None]:
    """Findings of ``rule`` for values held to ``lo``-``hi``: the breaches, and the value
    nearest a bound (against that bound)."""
    out, worst, margin = [], None, None
    for v, p, pt in zip(values, places, parts):
        bound = lo if abs(v - lo) <= abs(hi - v) else hi
        f = Finding.of(rule, measured=float(v), limit=bound, parts=pt, location=_loc(p), advice=advice(v))
        if not lo <= v <= hi:
            out.append(f)
        m = min(v - lo, hi - v)
        if margin is None or m < margin:
            worst, margin = f, m
    return out, worst


def _coping_range(rule: str, cuts, values, lo, hi, what: str, n_frames) -> list[Finding]:
    out, worst = _range_check(rule, values, lo, hi, [c.point for c in cuts], [c.parts for c in cuts],
                              lambda v: f"the coping stands {v:.1f} mm {what} (EN 14974: {lo:g}-{hi:g} mm)")
    have = {c.frame for c in cuts}
    out += [Finding.of(rule, measured=0.0, limit=lo, advice=f"frame {i} of the lip crosses no coping")
            for i in range(n_frames or 0) if i not in have]
    return out if out or worst is None else _held(out, worst)


def coping_forward(cuts: list[CopingCut], n_frames: int | None = None) -> list[Finding]:
    """``bowl.coping_forward``: at each frame, how far the coping's cut reaches inward of the
    lip's vertical (the riding face's top is tangent to it), 3-12 mm. Each of the ``n_frames``
    frames the coping does not cross is a breach of its own."""
    return _coping_range("bowl.coping_forward", cuts, [c.x.max() for c in cuts], *FORWARD_RANGE_MM,
                         "forward of the riding face", n_frames)


def coping_upward(cuts: list[CopingCut], n_frames: int | None = None) -> list[Finding]:
    """``bowl.coping_upward``: at each frame, how far the coping's cut stands above the deck's
    top, 3-30 mm."""
    return _coping_range("bowl.coping_upward", cuts, [c.z.max() for c in cuts], *UPWARD_RANGE_MM, "above the deck",
                         n_frames)


def caliper_width(points_2d: np.ndarray, steps: int = 720) -> float:
    """The narrowest width of a set of plan points across all directions (a caliper)."""
    th = np.linspace(0.0, np.pi, steps, endpoint=False)
    U = np.column_stack([np.cos(th), np.sin(th)])
    proj = points_2d @ U.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def coping_od(cuts: list[CopingCut]) -> list[Finding]:
    """``bowl.coping_od``: at each frame, the coping's cut measured across by a caliper (its
    narrowest width: the pipe's diameter, also where the plane meets it askew), at least 40 mm."""
    limit = tables.rule_limit("bowl.coping_od")
    out, worst = [], None
    for c in cuts:
        od = caliper_width(np.column_stack([c.x, c.z]))
        f = Finding.of("bowl.coping_od", measured=od, parts=c.parts, location=_loc(c.point),
                       advice=f"the coping is {od:.1f} mm across")
        if od < limit:
            out.append(f)
        if worst is None or od < worst.measured:
            worst = f
    return _held(out, worst) if worst is not None else []


# --- the deck's edge ------------------------------------------------------------------------


def _principal(surface, u: float, v: float):
    """(point, unit normal, k1, d1, k2, d2) of a face (its BRepAdaptor_Surface) at (u, v):
    OCC's principal curvatures and their directions; None where they are not defined."""
    from OCP.BRepLProp import BRepLProp_SLProps
    from OCP.gp import gp_Dir

    props = BRepLProp_SLProps(surface, u, v, 2, 1e-9)
    p = props.Value()
    if not props.IsCurvatureDefined():
        return None
    nrm = props.Normal()
    d1, d2 = gp_Dir(), gp_Dir()
    props.CurvatureDirections(d1, d2)
    vec = lambda d: np.array([d.X(), d.Y(), d.Z()])  # noqa: E731
    return (np.array([p.X(), p.Y(), p.Z()]), vec(nrm), props.MaxCurvature(), vec(d1), props.MinCurvature(), vec(d2))


def edge_round(deck, *, part: str = "deck") -> list[Finding]:
    """``bowl.edge_round``: the deck's round faces (its curved faces from its top down that stop
    short of its bottom), the tightest radius measured on them (OCC's curvature on a grid), at
    least 3 mm. A deck with no round face breaks the rule with 0 mm."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools

    bb = deck.bounding_box()
    top, bottom = bb.max.Z, bb.min.Z
    rounds = [f for f in deck.faces() if f.geom_type.name != "PLANE" and abs(f.bounding_box().max.Z - top) < 1e-3
              and f.bounding_box().min.Z > bottom + 1e-3]
    if not rounds:
        return [Finding.of("bowl.edge_round", measured=0.0, parts=(part,), location=(bb.max.X, bb.center().Y, top),
                           advice="the deck's outer top edge is not rounded")]
    limit = tables.rule_limit("bowl.edge_round")
    out, worst = [], None
    for face in rounds:
        u0, u1, v0, v1 = BRepTools.UVBounds_s(face.wrapped)
        surface = BRepAdaptor_Surface(face.wrapped)
        tightest = None
        for u in np.linspace(u0, u1, ROUND_GRID[0]):
            for v in np.linspace(v0, v1, ROUND_GRID[1] + 2)[1:-1]:
                got = _principal(surface, float(u), float(v))
                if got is None:
                    continue
                k = max(abs(got[2]), abs(got[4]))
                r = 1.0 / k if k > 0 else np.inf
                if tightest is None or r < tightest[0]:
                    tightest = (r, got[0])
        if tightest is None:
            continue
        f = Finding.of("bowl.edge_round", measured=tightest[0], parts=(part,), location=_loc(tightest[1]),
                       advice=f"the deck's edge is rounded to {tightest[0]:.1f} mm here")
        if tightest[0] < limit:
            out.append(f)
        if worst is None or tightest[0] < worst.measured:
            worst = f
    return _held(out, worst)


# --- the transition's radius ----------------------------------------------------------------


def profile_radii(shell) -> list[tuple[int, np.ndarray, float]]:
    """At every frame and ARC_SHARES of its riding arc (below the coping's groove): (frame,
    point, radius of the riding face in the frame's plane), from OCC's principal curvatures
    and directions there (Euler: k = k1 cos^2 a + k2 sin^2 a, a from the first direction to
    the face's direction in the frame's plane)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    fr = shell.frames
    face = riding_faces(shell)[0]
    surf, surface = BRep_Tool.Surface_s(face.wrapped), BRepAdaptor_Surface(face.wrapped)
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face.wrapped)
    proj = GeomAPI_ProjectPointOnSurf()
    proj.Init(surf, u0, u1, v0, v1)
    th0 = 0.0 if shell.seat is None else shell.seat.cuts(fr.radius, 1e9)[1]
    theta = th0 + np.asarray(ARC_SHARES) * (np.pi / 2 - th0)
    out = []
    for i in range(len(fr.s)):
        for q in fr.arc(i, theta):
            proj.Perform(gp_Pnt(*map(float, q)))
            if not proj.NbPoints():
                continue
            u, v = proj.LowerDistanceParameters()
            got = _principal(surface, u, v)
            if got is None:
                continue
            p, nrm, k1, d1, k2, d2 = got
            d = np.cross(nrm, fr.tangents[i])
            d /= np.linalg.norm(d)
            k = k1 * float(d @ d1) ** 2 + k2 * float(d @ d2) ** 2
            out.append((i, p, 1.0 / abs(k) if k else np.inf))
    return out


def arc_radius(shell, *, part: str = "shell") -> list[Finding]:
    """``bowl.arc_radius``: the riding face's radius in every frame's plane (profile_radii),
    within the wall ramp's 1000-3000 mm; ``bowl.arc_radius_thesis``: at most the thesis's
    2500 mm."""
    lo, hi = ARC_RANGE_MM
    thesis = tables.rule_limit("bowl.arc_radius_thesis")
    radii = profile_radii(shell)
    out, worst = _range_check("bowl.arc_radius", [r for _, _, r in radii], lo, hi, [p for _, p, _ in radii],
                              [(part,)] * len(radii),
                              lambda r: f"the riding face's radius across is {r:.0f} mm here (EN 14974 wall ramp: "
                                        f"{lo:g}-{hi:g} mm)")
    out = _held(out, worst) if worst is not None else []
    over, worst = [], None
    for _, p, r in radii:
        f = Finding.of("bowl.arc_radius_thesis", measured=r, parts=(part,), location=_loc(p),
                       advice=f"the riding face's radius across is {r:.0f} mm here (the thesis keeps at most "
                              f"{thesis:g} mm)")
        if r > thesis:
            over.append(f)
        if worst is None or r > worst.measured:
            worst = f
    return out + (_held(over, worst) if worst is not None else [])


# --- all of them ----------------------------------------------------------------------------


def bowl_checks(shell, deck, coping_solids, coping_ids, *, ground_mm: float) -> list[Finding]:
    """Every check of this module on the built bowl: the shell (a
    :class:`fabkernel.parts.shell.ShellSolid`), the deck solid, the coping's pieces and their
    part ids, and the ground's level under the deck's top (mm)."""
    fr = shell.frames
    _, z_deck = _top_face(deck)
    cuts = coping_cuts(coping_solids, coping_ids, fr, z_deck)
    return (flat_width(shell.solid, fr.level - fr.radius, fr.radius)
            + free_fall(shell, deck, ground_mm=ground_mm)
            + coping_forward(cuts, len(fr.s)) + coping_upward(cuts, len(fr.s)) + coping_od(cuts)
            + edge_round(deck) + arc_radius(shell))
