"""The bowl's formwork battens (thesis 4.3.4, Fig. 155): straight timber strips between the
seats of two neighbouring ribs' slots (:mod:`fabkernel.parts.ribs`), and what placing them so
asks of the slots: how far a batten flush with two ribs' curved edges would reach into the
shell's back between them (so that every batten is set down by the most any needs), and how
far a batten askew of a rib, twisted between its seats, passes its seat where it crosses the
rib's faces (so that the slots are widened and deepened by as much)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["askew", "batten_solid", "excursions", "frames_between", "reach_into_shell", "seat"]

#: Between two ribs, the straight battens are measured against the shell's back at this many
#: places (shares of the bay) to set them down clear of it.
BAY_SAMPLES = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)


def frames_between(edge, sign: float, s, share: float):
    """Frames ``share`` of the way from each frame at the lip's lengths ``s`` to the next (the
    last to the first round the loop) of the lip ``edge``: lip points, tangents and inward
    normals (``sign`` as :func:`fabkernel.forms.transition.frames_at` takes it)."""
    from ..forms.transition import frames_at

    length = float(edge.length)
    gap = np.diff(np.r_[s, s[0] + length])
    return frames_at(edge, ((s + share * gap) % length) / length, sign)


def seat(spec, point, inward, angle: float, w: float, h: float, set_down: float) -> np.ndarray:
    """The batten's section where it sits in a rib's slot (4, 3), in the rib's mid-plane: centred
    in the slot's width, its face ``set_down`` under the curved edge (the slot is deeper still by
    what the batten's twist across the rib's thickness takes)."""
    from .ribs import arc_point, place, slot_axes

    radial, tang = slot_axes(angle)
    bottom = arc_point(spec, spec.r_in + set_down + h, [angle])[0]
    q = [bottom - w / 2 * tang, bottom + w / 2 * tang, bottom + w / 2 * tang - h * radial, bottom - w / 2 * tang - h * radial]
    return place(point, inward, np.array(q))


def batten_solid(a: np.ndarray, b: np.ndarray, who: str):
    """The batten from its seat ``a`` in one rib to its seat ``b`` in the next (two sections
    of 4 corners): straight long edges between them, its ends the seats (cut in the ribs' planes)."""
    from build123d import Polyline, Solid, Vector, Wire
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    from . import checked_solid

    loft = BRepOffsetAPI_ThruSections(True, True, 1e-6)
    for q in (a, b):
        loft.AddWire(Wire(Polyline(*[Vector(*map(float, c)) for c in q], close=True)).wrapped)
    loft.Build()
    return checked_solid(Solid(loft.Shape()), who, "batten")


def askew(pts, T) -> float:
    """The largest angle (rad) between a batten and the normal of a rib it ends in: ``pts`` per
    rib the battens' centres in its slots, ``T`` per rib its normal (the lip's tangent)."""
    worst = 0.0
    for i in range(len(pts)):
        j = (i + 1) % len(pts)
        d = pts[j] - pts[i]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        for t in (T[i], T[j]):
            worst = max(worst, float(np.arccos(np.clip(np.abs(d @ t), 0.0, 1.0)).max()))
    return worst


def excursions(spec, P, N, T, slots, w: float, h: float, set_down: float) -> tuple[float, float]:
    """How far (mm) the battens' corners pass beyond their seats where they cross the ribs'
    faces (half the plywood's thickness either side of a rib's plane, the batten askew or
    twisted there): the most sideways beyond half the batten's width, and the most beyond its
    seat's bottom, over every batten at both its ends."""
    from .ribs import slot_axes

    k = len(P)
    half = spec.sheet_thickness / 2.0
    side = depth = 0.0
    for s, th in enumerate(slots):
        radial, tang = slot_axes(th)
        seats = [seat(spec, P[r], N[r], th, w, h, set_down) for r in range(k)]
        for i in range(k):
            j = (i + 1) % k
            a, b = seats[i], seats[j]
            for r, own in ((i, a), (j, b)):
                up = np.array([0.0, 0.0, 1.0])
                rad3 = radial[0] * N[r] + radial[1] * up
                tan3 = tang[0] * N[r] + tang[1] * up
                centre = own.mean(axis=0)
                for off in (-half, half):
                    d = b - a
                    t = (float((P[r] + off * T[r] - a[0]) @ T[r]) - (a - a[0]) @ T[r]) / (d @ T[r])
                    x = a + t[:, None] * d - centre  # the four long edges where they cross the rib's face
                    side = max(side, float(np.abs(x @ tan3).max()) - w / 2.0)
                    depth = max(depth, float((x @ rad3).max()) - h / 2.0)
    return side, depth


def reach_into_shell(spec, edge, sign: float, s_kept, P, N, slots) -> tuple[float, np.ndarray]:
    """How far (mm) a straight batten whose face is flush with the curved edges of the two ribs
    it joins reaches into the shell's back between them, at most over every bay and slot, and
    where: the face's centre line against the exact back in frames across the bay."""
    from .ribs import arc_point, place

    k = len(P)
    up = np.array([0.0, 0.0, 1.0])
    face = [place(p, n, arc_point(spec, spec.r_in, slots)) for p, n in zip(P, N)]
    worst, where = 0.0, P[0]
    for f in BAY_SAMPLES:
        Pm, Tm, Nm = frames_between(edge, sign, s_kept, f)
        for i in range(k):
            a, b = face[i], face[(i + 1) % k]
            for s, th in enumerate(slots):
                q = place(Pm[i], Nm[i], arc_point(spec, spec.back_radius, [th]))[0]
                radial = -math.cos(th) * Nm[i] - math.sin(th) * up
                d = b[s] - a[s]
                x = a[s] + float((Pm[i] - a[s]) @ Tm[i]) / float(d @ Tm[i]) * d
                if -float((x - q) @ radial) > worst:
                    worst, where = -float((x - q) @ radial), q
    return worst, where
