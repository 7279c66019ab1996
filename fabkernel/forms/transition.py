"""The bowl's transition (thesis 4.3.2-4.3.3): frames across the lip, and in each a quarter arc.

At divisions of the lip (a closed plane curve, the top of the riding surface) a frame stands
perpendicular to it. In each, a 90 degree arc of radius ``r`` starts at the lip going straight
down (its top tangent to the vertical under the lip) and ends level, ``r`` inside and ``r``
below: its centre is the lip point moved ``r`` inward, at the lip's height. The arcs' feet
bound the flat bottom.

Every arc is a quarter of the circle of radius ``r`` round the lip's inward offset by ``r``
(the spine), so the arcs of neighbouring frames never cross where that offset is a simple
curve: the lip must turn no tighter than ``r`` towards the bowl (locally) and no two stretches
of it may come within ``2 r`` across the bowl (a neck). Both are checked here, and either
failure is a GeometryError with its place, never a self-intersecting shell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError

__all__ = ["Frames", "frames_at", "lip_edge", "loop_frames", "transition_frames"]

#: The lip must lie in one horizontal plane to within this (mm).
LIP_PLANE_TOL_MM = 1e-6
#: An arc's centre nearer than (1 - this) x r to another stretch of the lip is a neck.
NECK_SHARE = 1e-3
#: The plan curvature is sampled this densely (points per frame spacing) for the local check.
CURVATURE_SAMPLES_PER_FRAME = 8


@dataclass(frozen=True)
class Frames:
    """The lip's frames: arc length (mm), lip point, unit tangent and unit inward normal (plan)
    of each, the arc radius and the lip's height."""

    s: np.ndarray
    points: np.ndarray
    tangents: np.ndarray
    inward: np.ndarray
    radius: float
    level: float
    #: +1 where the lip runs counter-clockwise in plan, -1 otherwise
    sign: float = 1.0

    @property
    def spine(self) -> np.ndarray:
        """Each arc's centre: the lip point ``radius`` inward, at the lip's height."""
        return self.points + self.radius * self.inward

    @property
    def feet(self) -> np.ndarray:
        """Each arc's lower end, where the flat bottom begins."""
        return self.spine - np.array([0.0, 0.0, self.radius])

    def arc(self, i: int, theta: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Points of frame ``i``'s arc (or the concentric arc of ``radius``) at angles
        ``theta`` (0 at the top, pi / 2 at the foot), (len(theta), 3)."""
        rr = self.radius if radius is None else radius
        th = np.asarray(theta, float)[:, None]
        return self.spine[i] - rr * (np.cos(th) * self.inward[i] + np.sin(th) * np.array([0.0, 0.0, 1.0]))


def lip_edge(lip):
    """The edge of ``lip``: a build123d Edge, or a DesignCurve's edge."""
    return lip.edge if hasattr(lip, "report") else lip


def transition_frames(lip, radius: float, spacing: float) -> Frames:
    """Frames about ``spacing`` mm apart along ``lip`` (a closed build123d Edge or a
    DesignCurve, in one horizontal plane), for arcs of ``radius``; GeometryError where the
    lip turns tighter than ``radius`` towards the bowl or comes within 2 ``radius`` of itself
    across it."""
    from shapely.geometry import LinearRing

    edge = lip_edge(lip)
    if not np.isfinite(radius) or radius <= 0:
        raise InputError(f"transition radius {radius!r}: give a positive radius in mm")
    if not np.isfinite(spacing) or spacing <= 0:
        raise InputError(f"transition frame spacing {spacing!r}: give a positive length in mm")
    length = float(edge.length)
    n = max(int(np.ceil(length / spacing)), 8)
    m = n * CURVATURE_SAMPLES_PER_FRAME
    fr = np.arange(m) / m
    P, T, N, sign = loop_frames(edge, fr)
    if np.ptp(P[:, 2]) > LIP_PLANE_TOL_MM:
        raise InputError(f"the lip rises and falls by {np.ptp(P[:, 2]):.3g} mm; a bowl's lip lies in one horizontal plane")
    if np.linalg.norm(P[0] - np.array(tuple(edge.position_at(1.0)))) > 1e-6:
        raise InputError("the lip is not a closed curve")
    # the plan curvature towards the inside, from OCC's own curvature of the edge
    k_in = np.array([_curvature_towards(edge, f, nn) for f, nn in zip(fr, N)])
    worst = int(np.argmax(k_in))
    if k_in[worst] * radius >= 1.0:
        p = P[worst]
        raise GeometryError(
            f"the lip turns towards the bowl on a radius of {1.0 / k_in[worst]:.0f} mm at ({p[0]:.0f}, {p[1]:.0f}) mm, "
            f"tighter than the transition radius {radius:g} mm: the arcs of neighbouring frames would cross; rebuild "
            f"the lip with r_min above {radius:g} mm or choose a smaller radius")
    # each arc's centre lies r from its own lip point; nearer to another stretch of the lip,
    # the arcs from that side reach it first: a neck narrower than 2 r
    import shapely

    spine = P[:, :2] + radius * N[:, :2]
    d = shapely.distance(LinearRing(P[:, :2]), shapely.points(spine))
    worst = int(np.argmin(d))
    if d[worst] < radius * (1.0 - NECK_SHARE):
        p = P[worst]
        raise GeometryError(
            f"the lip comes within {2.0 * radius:g} mm of itself across the bowl near ({p[0]:.0f}, {p[1]:.0f}) mm "
            f"(the bowl is {radius + d[worst]:.0f} mm across there): the arcs from both sides would meet before they "
            f"reach the flat; choose a radius under half of the narrowest width or widen the bowl there")
    keep = np.arange(0, m, CURVATURE_SAMPLES_PER_FRAME)
    return Frames(fr[keep] * length, P[keep], T[keep], N[keep], float(radius), float(P[0, 2]), sign)


def frames_at(edge, fractions: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lip points, unit plan tangents and unit inward normals at length ``fractions`` of
    ``edge`` (``sign`` +1 where the lip runs counter-clockwise in plan, -1 otherwise)."""
    P = np.array([tuple(edge.position_at(f)) for f in fractions])
    T = np.array([tuple(edge.tangent_at(f)) for f in fractions])
    T[:, 2] = 0.0
    n = np.linalg.norm(T, axis=1, keepdims=True)
    T /= np.where(n > 0, n, 1.0)  # (a lip standing upright has none in places: refused by the caller)
    N = sign * np.column_stack([-T[:, 1], T[:, 0], np.zeros(len(T))])
    return P, T, N


def loop_frames(edge, fractions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """:func:`frames_at` at ``fractions`` going once round the closed ``edge``, with the sense
    read off those same points (+1 counter-clockwise in plan: the inside on the left):
    (points, tangents, inward normals, sense)."""
    P, T, N = frames_at(edge, fractions, 1.0)
    x, y = P[:, 0], P[:, 1]
    sign = 1.0 if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0 else -1.0
    return P, T, sign * N, sign


def _curvature_towards(edge, f: float, inward: np.ndarray) -> float:
    """Signed plan curvature (1/mm) at length fraction ``f``: positive where the lip turns
    towards ``inward``."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepLProp import BRepLProp_CLProps
    from OCP.gp import gp_Dir

    c = BRepAdaptor_Curve(edge.wrapped)
    u = edge.param_at(f)
    props = BRepLProp_CLProps(c, u, 2, 1e-9)
    k = props.Curvature()
    if k <= 1e-15:
        return 0.0
    nd = gp_Dir()
    props.Normal(nd)
    return k * float(np.dot([nd.X(), nd.Y(), nd.Z()], inward))
