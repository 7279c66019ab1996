"""Saddle cuts: a straight CHS bar welded onto the surface of a tube (thesis 4.2.4: "all the rest of
the steel structure is straight pipes that are welded on the main structure").

:func:`bar_between` makes the hollow bar from ``p0`` to ``p1``; at an end that sits on a tube
the bar is first extended into it and then cut by the tube's outer envelope, so the bar ends
exactly on the tube's outside surface (the fish-mouth a tube laser cuts) and no two solids
overlap. The tube may be given hollow or as its solid envelope: material of the bar that the cut
leaves inside the tube's bore is a separate piece and is dropped.

The cut length is the longest generator of the cut bar: the longest line along the bar's outer
surface, from end to end (the stock length the laser needs per bar).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from fabkernel.errors import GeometryError, InputError
from fabkernel.parts import (
    checked_solid,
    distinct,
    hollow_rod,
    piece_containing,
    point3,
    section_of,
    solids_of,
)

#: First extension of a cut end into its tube, in bar diameters; enough for a bar meeting a tube
#: of any size at up to ~60 degrees off the normal. Doubled (up to :data:`MAX_EXTENSION_TRIES`
#: times) while the cut leaves the bar's extended end face standing.
EXTENSION_OF_OD = 1.5

#: Doublings of the extension tried before giving up.
MAX_EXTENSION_TRIES = 4

#: The saddle cut is OCC's boolean with this fuzzy tolerance (mm), far below any shop's: the
#: exact boolean of a 21.3 mm bar and the piece of its 33.7 mm rail it ends in ran for minutes
#: and took 24 GB before the system killed it (the example rebuilt with 35 mm edge tubes,
#: support-upper-RWRA-RELB-2); with 1e-3 mm it takes 0.13 s.
CUT_FUZZY_MM = 1e-3

#: Generators are traced this far (mm) inside the bar's outer surface: a line exactly on the
#: cylinder is tangent to it and has no clean intersection. The length error this makes is
#: about this distance times the slope of the cut, i.e. below 1e-3 mm.
GENERATOR_INSET_MM = 1e-4

#: Angular samples of the generators before the longest is refined by a bounded 1D search; the
#: saddle profile is smooth with at most two crests, so 10 degree steps bracket the longest.
GENERATOR_SAMPLES = 36

#: An extended end face counts as left standing when the cut bar reaches this close (mm) to it.
_END_LEFT_MM = 1e-6


def _frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def _axial_extent(solid, origin: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Smallest and largest axial coordinate of the solid's vertices and edge samples."""
    vals = []
    for e in solid.edges():
        for t in np.linspace(0.0, 1.0, 17):
            p = e.position_at(t)
            vals.append((np.array([p.X, p.Y, p.Z]) - origin) @ u)
    return min(vals), max(vals)


def generator_lengths(solid, origin, axis, radius: float, angles: Sequence[float]) -> np.ndarray:
    """Length (mm) of the bar's generator at each angle (rad): the span of the line parallel to
    ``axis`` at ``radius`` (less :data:`GENERATOR_INSET_MM`) inside ``solid``; 0 if it misses."""
    from OCP.BRepIntCurveSurface import BRepIntCurveSurface_Inter
    from OCP.gp import gp_Dir, gp_Lin, gp_Pnt

    o = np.asarray(origin, float)
    u = np.asarray(axis, float)
    u = u / np.linalg.norm(u)
    e1, e2 = _frame(u)
    r = radius - GENERATOR_INSET_MM
    out = []
    for th in angles:
        p = o + r * (math.cos(th) * e1 + math.sin(th) * e2)
        line = gp_Lin(gp_Pnt(*p), gp_Dir(*u))
        inter = BRepIntCurveSurface_Inter()
        inter.Init(solid.wrapped, line, 1e-7)
        ws = []
        while inter.More():
            ws.append(inter.W())
            inter.Next()
        out.append(max(ws) - min(ws) if len(ws) >= 2 else 0.0)
    return np.asarray(out)


def longest_generator(solid, origin, axis, radius: float) -> float:
    """Longest generator (mm) of a bar of outer ``radius`` about ``axis`` through ``origin``."""
    from scipy.optimize import minimize_scalar

    n = GENERATOR_SAMPLES
    angles = np.arange(n) * 2 * math.pi / n
    lengths = generator_lengths(solid, origin, axis, radius, angles)
    i = int(np.argmax(lengths))
    step = 2 * math.pi / n
    res = minimize_scalar(
        lambda th: -generator_lengths(solid, origin, axis, radius, [th])[0],
        bounds=(angles[i] - step, angles[i] + step),
        method="bounded",
        options={"xatol": 1e-7},
    )
    return float(max(lengths[i], -res.fun))


def _cut(shape, tools):
    """``shape`` less ``tools`` (build123d shapes), by OCC's boolean with CUT_FUZZY_MM."""
    from build123d import Compound
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.TopTools import TopTools_ListOfShape

    args, cutters = TopTools_ListOfShape(), TopTools_ListOfShape()
    args.Append(shape.wrapped)
    for t in tools:
        cutters.Append(t.wrapped)
    op = BRepAlgoAPI_Cut()
    op.SetArguments(args)
    op.SetTools(cutters)
    op.SetFuzzyValue(CUT_FUZZY_MM)
    op.Build()
    if not op.IsDone():
        raise GeometryError("the saddle cut failed in OCC's boolean")
    return Compound(op.Shape())


def bar_between(p0, p1, section, *, ends_on: tuple = (None, None)):
    """The hollow bar of ``section`` from ``p0`` to ``p1``, saddle-cut to the tubes it ends on.

    ``ends_on`` = (tube at p0, tube at p1), each a build123d Solid or None (plain square cut at
    that point). Returns ``(solid, cut_length_mm)``. A cut end's point should lie on (or in) its
    tube: the bar is extended from it into the tube before the cut.
    """
    s = section_of(section, "bar section")
    a = np.array(point3(p0, "bar p0"))
    b = np.array(point3(p1, "bar p1"))
    length = distinct(a, b, "bar p0, p1")
    try:
        ends = tuple(ends_on)
    except TypeError:
        raise InputError(f"bar ends_on = {ends_on!r} must be a pair (tube at p0 or None, tube at p1 or None)") from None
    if len(ends) != 2:
        raise InputError(f"bar ends_on has {len(ends)} entries; give a pair (tube at p0 or None, tube at p1 or None)")
    for i, t in enumerate(ends):
        if t is not None and (not hasattr(t, "wrapped") or not solids_of(t)):
            raise InputError(f"bar ends_on[{i}] = {t!r} is not a build123d Solid (nor None)")
    u = (b - a) / length
    e1, _ = _frame(u)
    probe = tuple(0.5 * (a + b) + (s.radius - s.wall / 2) * e1)  # in the bar wall, mid-length
    fmt = lambda q: "(" + ", ".join(f"{c:g}" for c in q) + ")"  # noqa: E731
    who = f"bar {fmt(a)}->{fmt(b)}"

    ext = EXTENSION_OF_OD * s.od
    for _ in range(MAX_EXTENSION_TRIES + 1):
        e0 = ext if ends[0] is not None else 0.0
        e1_ = ext if ends[1] is not None else 0.0
        start, stop = a - e0 * u, b + e1_ * u
        raw = hollow_rod(tuple(start), tuple(stop), s.radius, s.inner_radius)
        tools = [t for t in ends if t is not None]
        bar = piece_containing(_cut(raw, tools), probe, who, "bar") if tools else raw
        lo, hi = _axial_extent(bar, a, u)
        left = [
            i
            for i, (standing, t) in enumerate(
                [(lo <= -e0 + _END_LEFT_MM, ends[0]), (hi >= length + e1_ - _END_LEFT_MM, ends[1])]
            )
            if standing and t is not None
        ]
        if not left:
            break
        ext *= 2.0
    else:
        i = left[0]
        raise InputError(
            f"{who}: p{i} does not end on ends_on[{i}]: {ext / 2:g} mm past p{i} part of the bar still passes "
            f"beside the tube (p{i} off the tube, or the bar lands off-centre / wider than the tube there); "
            f"put p{i} on the tube's surface and aim the bar at its axis, or use a smaller bar"
        )
    bar = checked_solid(bar, who, "bar")
    cut = longest_generator(bar, a, u, s.radius) if tools else length
    return bar, cut


__all__ = ["bar_between", "generator_lengths", "longest_generator"]
