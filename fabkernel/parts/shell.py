"""The bowl's concrete: the shell (transition and flat bottom, one solid) and the deck round the lip.

The shell is made frame by frame (:mod:`fabkernel.forms.transition`): in each frame a closed
profile, the riding arc of radius r from the lip down to its foot, straight down by the
thickness, the concentric arc of radius r + t back up to the lip's height (the shell's back,
the riding arc offset by t), and across the top of the wall to the lip. The profiles are
lofted round the lip into a ring, and the flat bottom, bounded by the ring's own edge at the
arcs' feet, is the slab under it; the two are fused into one solid.

Between two frames the loft is an interpolation, not the exact arc: :func:`concrete_shell`
measures how far the riding face strays from the exact arcs half way between the frames, and
halves the frame spacing until that is within ``loft_tol``.

Where the bowl has a coping, every profile has its seat (:class:`Seat`): the wall's top and the
riding arc give way to a round groove concentric with the pipe, ``bed`` mm wider than it, so
that the pipe, rolled within its tolerance of the set-back lip, lies in a mortar bed and shares
no concrete; the riding arc then starts where it leaves the groove.

The deck is a planar slab round the top of the wall, ``width`` wide and ``depth`` deep, its
outer top edge rounded (EN 14974: accessible edges chamfered or rounded at least 3 mm; OCC's
chamfer refuses the deck's smooth free-form edge, its fillet does not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError
from ..forms.transition import Frames, frames_at, lip_edge, transition_frames

__all__ = ["Seat", "ShellSolid", "concrete_shell", "deck_slab", "face_area", "level_faces", "loft_deviation",
           "riding_faces", "shell_quantities"]

#: Frame spacing is halved at most this many times while the loft strays beyond its tolerance.
LOFT_REFINEMENTS = 4
#: Angles (share of the quarter turn) at which the loft is measured between frames.
LOFT_CHECK_SHARES = (0.125, 0.375, 0.625, 0.875)
#: The smallest round of an accessible concrete edge (mm, EN 14974 as the thesis quotes it).
MIN_EDGE_ROUND_MM = 3.0
#: The deck's outer edge: the wall's back sampled this many times, offset in plan, and fitted
#: through points this far apart within this tolerance (mm).
DECK_EDGE_SAMPLES = 720
DECK_EDGE_STEP_MM = 50.0
DECK_EDGE_TOL_MM = 1.0


@dataclass(frozen=True)
class Seat:
    """The coping's groove in the top of the wall (mm): the pipe's outside diameter, how far it
    stands forward of the riding face and up from the wall's top (as
    :func:`fabkernel.parts.coping.coping_axis` places it), and the bed round it."""

    od: float
    forward: float
    upward: float
    bed: float

    def __post_init__(self):
        for name in ("od", "forward", "upward", "bed"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"coping seat {name} {v!r}: give a positive length in mm")
        if self.upward >= self.od or self.forward >= self.od / 2.0:
            raise InputError(f"coping seat: a pipe of {self.od:g} mm standing {self.forward:g} mm forward and "
                             f"{self.upward:g} mm up does not sit in the wall")

    @property
    def radius(self) -> float:
        return self.od / 2.0 + self.bed

    def centre(self) -> tuple[float, float]:
        """The pipe's axis in a frame: (inward of the lip, up from it)."""
        return self.forward - self.od / 2.0, self.upward - self.od / 2.0

    def cuts(self, r: float, t: float) -> tuple[float, float, float, float]:
        """Where the groove meets the wall's top (inward of the lip, a negative distance) and the
        riding arc of radius ``r`` (its angle from the top, rad), and the angles (rad, about its
        centre, counter-clockwise from inward) of those two ends."""
        cx, cz = self.centre()
        rho = self.radius
        if abs(cz) >= rho:
            raise InputError(f"coping seat: a bed of {self.bed:g} mm leaves the groove clear of the wall's top")
        x_top = cx - np.sqrt(rho * rho - cz * cz)
        if x_top <= -t:
            raise InputError(f"coping seat: the groove ({2 * rho:.0f} mm) is wider than the wall ({t:g} mm)")
        # the riding arc (centre (r, 0), radius r, theta from the top) against the groove: bisection
        f = lambda th: np.hypot(r - r * np.cos(th) - cx, -r * np.sin(th) - cz) - rho  # noqa: E731
        lo, hi = 0.0, np.pi / 2
        if f(lo) > 0:
            raise InputError("coping seat: the groove does not reach the riding face; give a smaller forward projection")
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
        th = 0.5 * (lo + hi)
        a_top = np.arctan2(-cz, x_top - cx)
        a_ride = np.arctan2(-r * np.sin(th) - cz, r - r * np.cos(th) - cx)
        return float(x_top), float(th), float(a_top), float(a_ride)


@dataclass(frozen=True)
class ShellSolid:
    """The shell as one solid, its frames, and the loft's largest distance from the exact
    arcs half way between frames (mm)."""

    solid: object
    frames: Frames
    loft_deviation_mm: float
    #: the coping's groove in the wall's top, if it has one
    seat: Seat | None = None


def _v(p):
    from build123d import Vector

    return Vector(*map(float, p))


def _ride_start(fr: Frames, seat: Seat | None) -> float:
    """The angle (rad from the top) at which the riding arc starts: 0, or below the seat."""
    return 0.0 if seat is None else seat.cuts(fr.radius, 1e9)[1]


def _profile(fr: Frames, i: int, t: float, seat: Seat | None = None):
    from build123d import Edge, Wire

    r, z = fr.radius, np.array([0.0, 0.0, 1.0])
    L, n, C = fr.points[i], fr.inward[i], fr.spine[i]
    if seat is None:
        top = [Edge.make_line(_v(L - t * n), _v(L))]
        start, a0 = L, 0.0
    else:
        x_top, a0, a_top, a_ride = seat.cuts(r, t)
        cx, cz = seat.centre()
        centre = L + cx * n + cz * z
        start = fr.arc(i, np.array([a0]))[0]
        a_mid = 0.5 * (a_top + (a_ride if a_ride > a_top else a_ride + 2 * np.pi))
        groove = centre + seat.radius * (np.cos(a_mid) * n + np.sin(a_mid) * z)
        top = [Edge.make_line(_v(L - t * n), _v(L + x_top * n)),
               Edge.make_three_point_arc(_v(L + x_top * n), _v(groove), _v(start))]
    mid = np.array([0.5 * (a0 + np.pi / 2)])
    return Wire([
        Edge.make_three_point_arc(_v(start), _v(fr.arc(i, mid)[0]), _v(C - r * z)),
        Edge.make_line(_v(C - r * z), _v(C - (r + t) * z)),
        Edge.make_three_point_arc(_v(C - (r + t) * z), _v(fr.arc(i, np.array([np.pi / 4]), r + t)[0]), _v(L - t * n)),
        *top,
    ])


def _ring(fr: Frames, t: float, seat: Seat | None = None):
    """The profiles lofted round the lip: the ring's faces (a shell closing on itself at the
    first profile, which is given again last; no end caps)."""
    from build123d import Shell
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    loft = BRepOffsetAPI_ThruSections(False, False, 1e-6)  # faces only: the ring closes on itself, no end caps
    for i in list(range(len(fr.s))) + [0]:  # the first profile again: the loft closes on itself
        loft.AddWire(_profile(fr, i, t, seat).wrapped)
    loft.Build()
    if not loft.IsDone():
        raise GeometryError("bowl shell: OpenCascade could not loft the transition's profiles round the lip")
    return Shell(loft.Shape())


def _riding_face(ring, fr: Frames, seat: Seat | None = None):
    """The ring's face through the riding arcs: the one that holds their tops and the feet."""
    top, foot = fr.arc(0, np.array([_ride_start(fr, seat)]))[0], fr.feet[0]
    best = None
    for f in ring.faces():
        if f.geom_type.name != "BSPLINE":
            continue
        d = f.distance_to(_v(top)) + f.distance_to(_v(foot)) + f.distance_to(_v(fr.arc(0, np.array([np.pi / 4]))[0]))
        if best is None or d < best[0]:
            best = (d, f)
    if best is None or best[0] > 1e-3:
        raise GeometryError("bowl shell: the lofted ring has no face through the riding arcs")
    return best[1]


def loft_deviation(face, lip, fr: Frames) -> np.ndarray:
    """Per interval between two frames, the largest distance (mm) from the exact riding arc
    half way between them to the lofted ``face`` (OCC's projection onto its surface)."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    edge = lip_edge(lip)
    length = float(edge.length)
    s = np.r_[fr.s, length]
    P, _, N = frames_at(edge, 0.5 * (s[:-1] + s[1:]) / length, fr.sign)
    surf = BRep_Tool.Surface_s(face.wrapped)
    theta = np.asarray(LOFT_CHECK_SHARES) * np.pi / 2
    out = np.zeros(len(P))
    for k, (p, n) in enumerate(zip(P, N)):
        c = p + fr.radius * n
        for th in theta:
            q = c - fr.radius * (np.cos(th) * n + np.sin(th) * np.array([0.0, 0.0, 1.0]))
            proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), surf)
            out[k] = max(out[k], proj.LowerDistance() if proj.NbPoints() else np.inf)
    return out


def _refined(lip, fr: Frames, over: np.ndarray) -> Frames:
    """``fr`` with a frame half way through every interval of ``over``."""
    edge = lip_edge(lip)
    length = float(edge.length)
    s = np.r_[fr.s, length]
    s_new = np.sort(np.r_[fr.s, 0.5 * (s[:-1] + s[1:])[over]])
    P, T, N = frames_at(edge, s_new / length, fr.sign)
    return Frames(s_new, P, T, N, fr.radius, fr.level, fr.sign)


def concrete_shell(lip, *, radius: float, thickness: float, spacing: float, loft_tol: float,
                   seat: Seat | None = None) -> ShellSolid:
    """The transition and the flat bottom of the bowl under ``lip`` as one concrete solid of
    ``thickness`` (mm), the riding arcs of ``radius``, frames ``spacing`` apart and more
    between them wherever the loft strays farther than ``loft_tol`` from the exact arcs.

    The solid's boundary: the lofted riding face, the wall's back and its top band, the flat
    bottom inside the arcs' feet and the underside a thickness below; sewn, no boolean."""
    from build123d import Face, Solid, Wire
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing
    from OCP.ShapeFix import ShapeFix_Solid
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    if not np.isfinite(thickness) or thickness <= 0:
        raise InputError(f"bowl shell thickness {thickness!r}: give a positive thickness in mm")
    if not np.isfinite(loft_tol) or loft_tol <= 0:
        raise InputError(f"bowl loft tolerance {loft_tol!r}: give a positive distance in mm")
    fr = transition_frames(lip, radius, spacing)
    for _ in range(LOFT_REFINEMENTS + 1):
        ring = _ring(fr, thickness, seat)
        face = _riding_face(ring, fr, seat)
        dev = loft_deviation(face, lip, fr)
        if dev.max() <= loft_tol:
            break
        fr = _refined(lip, fr, dev > loft_tol)
    else:
        raise GeometryError(f"bowl shell: the loft strays {dev.max():.1f} mm from the exact arcs with {len(fr.s)} "
                            f"frames (tolerance {loft_tol:g} mm): the lip turns too sharply for the transition")
    fz = fr.level - radius

    def level_edges(z):
        return [e for e in ring.edges() if abs(e.start_point().Z - z) < 1e-6 and abs(e.end_point().Z - z) < 1e-6
                and abs(e.center().Z - z) < 1e-6]

    feet, under = level_edges(fz), level_edges(fz - thickness)
    # the ring's face between those two edges (straight down from the feet) gives way to the
    # flat bottom and its underside
    inner = [f for f in ring.faces() if abs(f.bounding_box().max.Z - fz) < 1e-6
             and abs(f.bounding_box().min.Z - (fz - thickness)) < 1e-6]
    if len(feet) != 1 or len(under) != 1 or len(inner) != 1:
        raise GeometryError("bowl shell: the lofted ring has no single edge at the arcs' feet to bound the flat bottom")
    sew = BRepBuilderAPI_Sewing(1e-6)
    for f in ring.faces():
        if not f.wrapped.IsSame(inner[0].wrapped):
            sew.Add(f.wrapped)
    sew.Add(Face(Wire(feet)).wrapped)
    sew.Add(Face(Wire(under)).wrapped)
    sew.Perform()
    exp = TopExp_Explorer(sew.SewedShape(), TopAbs_SHELL)
    if not exp.More():
        raise GeometryError("bowl shell: the transition and the flat bottom do not close into one shell")
    fix = ShapeFix_Solid(BRepBuilderAPI_MakeSolid(TopoDS.Shell_s(exp.Current())).Solid())
    fix.Perform()
    solid = Solid(fix.Solid())
    if not solid.is_valid or solid.volume <= 0:
        raise GeometryError("bowl shell: the transition and the flat bottom do not make one valid solid")
    return ShellSolid(solid, fr, float(dev.max()), seat)


#: a plane face is level when its normal leans off the vertical by less than this (rad): over
#: the 10 m of a large bowl its ends then differ in height by less than 1e-5 mm
LEVEL_NORMAL_RAD = 1e-9
#: a face on a surface of another kind is taken as plane when its surface lies within this of one (mm)
LEVEL_PLANE_TOL_MM = 1e-7


def _level_heights(shape) -> list[tuple[float, object]]:
    """(height, face) of every face of ``shape`` that lies level: a plane whose normal is the
    vertical, read from the plane itself, or, for a face on another kind of surface (a wall top
    made from a lofted edge), from the plane OCC finds its surface lies in within
    LEVEL_PLANE_TOL_MM. (OCC's box of a face is no measure of its height: it may enclose a
    lofted face's poles, and boxing it optimally takes long on a large shell.)"""
    from build123d import GeomType
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomLib import GeomLib_IsPlanarSurface

    out = []
    for f in shape.faces():
        if f.geom_type == GeomType.PLANE:
            plane = BRepAdaptor_Surface(f.wrapped).Plane()
        else:
            found = GeomLib_IsPlanarSurface(BRep_Tool.Surface_s(f.wrapped), LEVEL_PLANE_TOL_MM)
            if not found.IsPlanar():
                continue
            plane = found.Plan()
        n = plane.Axis().Direction()
        if np.hypot(n.X(), n.Y()) < LEVEL_NORMAL_RAD:
            out.append((plane.Location().Z(), f))
    return out


def _at(heights, z: float) -> list:
    """The faces of ``heights`` (:func:`_level_heights`) that lie level at height ``z``."""
    return [f for h, f in heights if abs(h - z) < 1e-6]


def level_faces(shape, z: float) -> list:
    """The flat faces of ``shape`` at height ``z`` (the deck's top, the flat bottom)."""
    return _at(_level_heights(shape), z)


def riding_faces(shell: ShellSolid, solid=None) -> list:
    """The faces a rider meets on the shell (or on ``solid``, the shell read back): the lofted
    transition below the coping's groove and the flat bottom's top."""
    solid = shell.solid if solid is None else solid
    fr = shell.frames
    return [_riding_face(solid, fr, shell.seat)] + level_faces(solid, fr.level - fr.radius)


def face_area(face, eps: float = 1e-7) -> float:
    """The area (mm2) of one face by OCC's surface integration to the relative accuracy ``eps``
    (build123d's ``Face.area``, without it, reads the bowl's flat bottom 0.4 % small)."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(getattr(face, "wrapped", face), props, eps)
    return float(props.Mass())


def shell_quantities(shell: ShellSolid, volume_mm3: float, solid=None) -> dict[str, float]:
    """The shell's concrete per element, read from its B-rep (``solid``: the shell read back):
    the transition's riding face and the flat bottom's top (m2), and their volumes (m3).

    The bottom is a slab: the flat face and, a thickness below, the underside, the one face
    :func:`concrete_shell` makes from the foot edge's copy a thickness down, the loft's face
    between them straight down; so it is the flat's area times the distance between the two
    faces (GeometryError if the underside is not the flat's outline). The transition is the
    rest of ``volume_mm3`` (the solid's volume, measured by the caller)."""
    solid = shell.solid if solid is None else solid
    fr = shell.frames
    heights = _level_heights(solid)
    ride, flat = _riding_face(solid, fr, shell.seat), max(_at(heights, fr.level - fr.radius), key=face_area)
    # the underside is the lowest level face (the solid's box is no measure of it: OCC's box
    # of a lofted face encloses its poles, which may dip below the face itself)
    z_under = min(h for h, _ in heights)
    under = _at(heights, z_under)
    a_flat = face_area(flat)
    if len(under) != 1 or abs(face_area(under[0]) - a_flat) > 1e-6 * a_flat \
            or np.hypot(*np.subtract(tuple(under[0].center()), tuple(flat.center()))[:2]) > 1e-3:
        raise GeometryError("bowl shell: the flat bottom's underside is not its top a thickness down")
    bottom = a_flat * (fr.level - fr.radius - z_under)
    a_ride = face_area(ride)
    return {"riding_area_m2": (a_ride + a_flat) / 1e6, "transition_area_m2": a_ride / 1e6, "bottom_area_m2": a_flat / 1e6,
            "transition_volume_m3": (volume_mm3 - bottom) / 1e9, "bottom_volume_m3": bottom / 1e9}


def _outer_wire(face):
    from build123d import Face

    return max(face.wires(), key=lambda w: Face(w).area)


def deck_slab(shell: ShellSolid, *, width: float, depth: float, edge_round: float):
    """The deck: a planar slab from the shell's back at the lip's height, ``width`` out,
    ``depth`` deep, its top at the lip; its outer top edge rounded to ``edge_round`` mm."""
    from build123d import Face, Solid, Vector, Wire

    for name, v in (("width", width), ("depth", depth)):
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"bowl deck {name} {v!r}: give a positive length in mm")
    if not np.isfinite(edge_round) or edge_round < MIN_EDGE_ROUND_MM:
        raise InputError(f"bowl deck edge round {edge_round!r} mm: EN 14974 asks at least {MIN_EDGE_ROUND_MM:g} mm "
                         "on accessible edges")
    if edge_round >= min(depth, width):
        raise InputError(f"bowl deck edge round {edge_round:g} mm: give less than the deck's depth {depth:g} mm "
                         f"and width {width:g} mm")
    z0 = shell.frames.level
    top = level_faces(shell.solid, z0)
    if len(top) != 1:
        raise GeometryError(f"bowl deck: the shell has {len(top)} flat faces at the lip's height, not the one wall top")
    # the wall top is a band between the lip and the shell's back (its two closed edges; the
    # loft's seam joins them): the back is the one round the larger area
    loops = [e for e in top[0].edges() if (e.start_point() - e.end_point()).length < 1e-6 and e.length > 1.0]
    if len(loops) != 2:
        raise GeometryError(f"bowl deck: the wall top has {len(loops)} closed edges, not the lip and the shell's back")
    back = max((Wire([e]) for e in loops), key=lambda w: Face(w).area)
    # the deck's outer edge: the back offset by the width in plan (round where the back turns
    # away from the bowl tighter than the width), as one smooth periodic curve within
    # DECK_EDGE_TOL_MM of that offset
    from shapely.geometry import Polygon

    from ..curves.fit import fit

    samples = np.array([tuple(back.position_at(f)) for f in np.linspace(0.0, 1.0, DECK_EDGE_SAMPLES, endpoint=False)])
    ring = Polygon(samples[:, :2]).buffer(float(width), quad_segs=32).exterior
    ring = ring.segmentize(DECK_EDGE_STEP_MM)
    Q = np.column_stack([np.asarray(ring.coords)[:-1], np.full(len(ring.coords) - 1, z0)])
    outer = Wire([fit(Q, tol=DECK_EDGE_TOL_MM, periodic=True, name="deck edge").edge])
    down = Vector(0.0, 0.0, -float(depth))
    slab = Solid.extrude(Face(outer), down).cut(Solid.extrude(Face(back), down))
    slab = slab.solids()[0] if len(slab.solids()) == 1 else None
    if slab is None:
        raise GeometryError("bowl deck: the slab round the wall did not come out as one solid")
    deck_top = max(level_faces(slab, z0), key=lambda f: f.area)
    rim = _outer_wire(deck_top).edges()
    slab = slab.fillet(float(edge_round), rim)
    if not slab.is_valid:
        raise GeometryError("bowl deck: the slab with its rounded edge is not a valid solid")
    return slab
