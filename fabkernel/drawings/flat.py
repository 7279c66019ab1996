"""Flat parts: what a laser cutter cuts, one value per part (a climbing panel now, a bowl rib
later), read from the Model.

A :class:`FlatPart` holds its outline and inner cuts as closed contours of lines and circular
arcs (a DXF LWPOLYLINE's vertices with bulges: ``bulge = tan(sweep / 4)``, positive
counter-clockwise), its holes as circles, its id text and its bend lines, in a frame of its
own (the outline's smallest box from the origin, its long side along x). Outlines are fitted
with arcs and lines within :data:`ARC_TOL_MM` of the true outline, never left as dense
polylines.

Lengths mm.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import GeometryError

__all__ = ["ARC_TOL_MM", "Contour", "FlatPart", "fit_contour", "flat_parts", "panel_flat"]

#: the fitted contour stays within this of the true outline
ARC_TOL_MM = 0.05
#: the fit aims this far inside the tolerance, for the rounding of the files that carry it
FIT_MARGIN = 0.8


@dataclass(frozen=True)
class Contour:
    """A closed chain of lines and arcs: vertices (N,2) and the bulge of the span from each
    vertex to the next (the last span closes the chain)."""

    points: np.ndarray
    bulges: np.ndarray

    def __post_init__(self):
        if len(self.points) < 2 or len(self.points) != len(self.bulges):
            raise GeometryError("a contour needs at least two vertices and one bulge per vertex")

    @property
    def area(self) -> float:
        """Signed area (mm^2): positive counter-clockwise; the arcs' segments counted exactly."""
        p, q = self.points, np.roll(self.points, -1, axis=0)
        poly = 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))
        c = np.linalg.norm(q - p, axis=1)
        theta = 4.0 * np.arctan(self.bulges)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.abs(theta) > 1e-12, c / (2.0 * np.sin(np.abs(theta) / 2.0)), 0.0)
        seg = 0.5 * r * r * (np.abs(theta) - np.sin(np.abs(theta)))
        return poly + float(np.sum(np.sign(self.bulges) * seg))

    @property
    def length(self) -> float:
        p, q = self.points, np.roll(self.points, -1, axis=0)
        c = np.linalg.norm(q - p, axis=1)
        theta = np.abs(4.0 * np.arctan(self.bulges))
        with np.errstate(divide="ignore", invalid="ignore"):
            arc = np.where(theta > 1e-12, c * (theta / 2.0) / np.sin(theta / 2.0), c)
        return float(np.sum(arc))

    @property
    def spans(self) -> int:
        return len(self.points)

    def sampled(self, chord_tol: float = 0.01) -> np.ndarray:
        """Points along the contour, arcs within ``chord_tol`` (closed ring, no repeat)."""
        out = []
        p, q = self.points, np.roll(self.points, -1, axis=0)
        for a, b, bulge in zip(p, q, self.bulges):
            out.append(a)
            if abs(bulge) < 1e-12:
                continue
            theta = 4.0 * math.atan(bulge)
            c = float(np.linalg.norm(b - a))
            r = c / (2.0 * math.sin(abs(theta) / 2.0))
            n = max(2, int(math.ceil(abs(theta) / (2.0 * math.acos(max(0.0, 1.0 - chord_tol / r))))))
            centre = _centre(a, b, bulge)
            a0 = math.atan2(a[1] - centre[1], a[0] - centre[0])
            for t in np.linspace(0.0, theta, n + 1)[1:-1]:
                out.append(centre + r * np.array([math.cos(a0 + t), math.sin(a0 + t)]))
        return np.asarray(out)

    def transformed(self, m: np.ndarray) -> "Contour":
        """Under the 2D rigid motion ``m`` (3x3); a reflection would flip the bulges."""
        pts = self.points @ m[:2, :2].T + m[:2, 2]
        flip = np.linalg.det(m[:2, :2]) < 0
        return Contour(pts, -self.bulges if flip else self.bulges.copy())

    def reversed(self) -> "Contour":
        pts = self.points[::-1]
        # the span i -> i+1 of the reversed chain is the span (n-2-i) -> (n-1-i) of this one, backwards
        b = -np.roll(self.bulges[::-1], -1)
        return Contour(pts.copy(), b)


def _centre(a: np.ndarray, b: np.ndarray, bulge: float) -> np.ndarray:
    theta = 4.0 * math.atan(bulge)
    c = b - a
    chord = float(np.linalg.norm(c))
    r = chord / (2.0 * math.sin(abs(theta) / 2.0))
    mid = 0.5 * (a + b)
    left = np.array([-c[1], c[0]]) / chord
    h = math.sqrt(max(r * r - chord * chord / 4.0, 0.0))
    # counter-clockwise (bulge > 0) minor arcs turn about a centre on the chord's left
    sign = 1.0 if (bulge > 0) == (abs(theta) < math.pi) else -1.0
    return mid + sign * h * left


def _arc_through(p0, pm, p1):
    """(bulge, centre, radius) of the arc p0 -> p1 through pm; bulge 0 for a straight."""
    d1, d2 = pm - p0, p1 - p0
    cross = d2[0] * d1[1] - d2[1] * d1[0]  # < 0: pm right of p0->p1, the arc runs counter-clockwise
    chord = float(np.linalg.norm(d2))
    if chord < 1e-9:
        return None
    sag = abs(cross) / chord
    if sag < 1e-7:
        return 0.0, None, math.inf
    a, b = np.dot(d1, d1), np.dot(d2, d2)
    den = 2.0 * (d1[0] * d2[1] - d1[1] * d2[0])
    cx = (d2[1] * a - d1[1] * b) / den
    cy = (d1[0] * b - d2[0] * a) / den
    centre = p0 + np.array([cx, cy])
    r = float(np.hypot(cx, cy))
    # the sweep p0 -> p1 passing pm
    ang = lambda p: math.atan2(p[1] - centre[1], p[0] - centre[0])  # noqa: E731
    a0, am, a1 = ang(p0), ang(pm), ang(p1)
    ccw = cross < 0
    sweep = (a1 - a0) % (2 * math.pi) if ccw else -((a0 - a1) % (2 * math.pi))
    swm = (am - a0) % (2 * math.pi) if ccw else -((a0 - am) % (2 * math.pi))
    if abs(swm) > abs(sweep):
        return None
    return math.tan(sweep / 4.0), centre, r


def _span_ok(P: np.ndarray, i: int, j: int, tol: float):
    """The line or arc from P[i] to P[j] through their middle point, if every point between lies
    within ``tol`` of it (and the span's own middle within ``tol`` of the polyline)."""
    if j - i == 1:
        return 0.0
    fit = _arc_through(P[i], P[(i + j) // 2], P[j])
    if fit is None:
        return None
    bulge, centre, r = fit
    inner = P[i + 1:j]
    if centre is None or r > 1e7:
        a, b = P[i], P[j]
        d = b - a
        t = np.clip(((inner - a) @ d) / max(float(d @ d), 1e-18), 0.0, 1.0)
        dist = np.linalg.norm(inner - (a + t[:, None] * d), axis=1)
        return 0.0 if float(dist.max()) <= tol else None
    dist = np.abs(np.linalg.norm(inner - centre, axis=1) - r)
    if float(dist.max()) > tol:
        return None
    # the arc between two polyline points bows off their chord by its sagitta
    seg = P[i:j + 1]
    chords = np.linalg.norm(np.diff(seg, axis=0), axis=1)
    sag = r - np.sqrt(np.maximum(r * r - (chords / 2.0) ** 2, 0.0))
    return bulge if float(sag.max()) <= tol else None


def fit_contour(ring, tol: float = ARC_TOL_MM * FIT_MARGIN) -> Contour:
    """A closed polyline (N,2, no repeat) as lines and arcs within ``tol`` of it, greedily
    taking the longest span that holds from a corner on."""
    P = np.asarray(ring, float)
    if len(P) > 1 and np.linalg.norm(P[0] - P[-1]) < 1e-9:
        P = P[:-1]
    n = len(P)
    if n < 3:
        raise GeometryError("a flat outline needs at least three corners")
    # start at the sharpest corner, so that no span runs across it
    d_in = P - np.roll(P, 1, axis=0)
    d_out = np.roll(P, -1, axis=0) - P
    cosang = np.sum(d_in * d_out, axis=1) / np.maximum(np.linalg.norm(d_in, axis=1) * np.linalg.norm(d_out, axis=1), 1e-18)
    start = int(np.argmin(cosang))
    Q = np.vstack([np.roll(P, -start, axis=0), np.roll(P, -start, axis=0)[:1]])
    pts, bulges, i = [], [], 0
    while i < n:
        lo, hi = i + 1, i + 1
        step = 1
        while hi + step <= n and _span_ok(Q, i, hi + step, tol) is not None:  # gallop, then bisect
            lo = hi + step
            hi, step = lo, step * 2
        top = min(hi + step, n)
        lo = hi
        hi = top
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if _span_ok(Q, i, mid, tol) is not None:
                lo = mid
            else:
                hi = mid
        if _span_ok(Q, i, hi, tol) is not None:
            lo = hi
        pts.append(Q[i])
        bulges.append(_span_ok(Q, i, lo, tol))
        i = lo
    return Contour(np.asarray(pts), np.asarray(bulges, float))


@dataclass(frozen=True)
class FlatPart:
    """One part as it is cut from a sheet, in its own frame."""

    id: str
    source: str  # the Model part it is cut for
    material: str
    thickness_mm: float
    outline: Contour  # counter-clockwise
    cuts: tuple[Contour, ...] = ()  # clockwise
    holes: tuple[tuple[float, float, float], ...] = ()  # (x, y, diameter)
    text: str = ""
    text_at: tuple[float, float] = (0.0, 0.0)
    text_height: float = 20.0
    text_angle_deg: float = 0.0
    bend_lines: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()
    #: the 2D rigid motion from the source's own development to this frame (3x3)
    frame: np.ndarray = field(default_factory=lambda: np.eye(3), repr=False)

    @property
    def area(self) -> float:
        """Net area (mm^2): outline less inner cuts and holes."""
        holes = sum(math.pi * d * d / 4.0 for _, _, d in self.holes)
        return self.outline.area - sum(abs(c.area) for c in self.cuts) - holes

    @property
    def cut_length(self) -> float:
        return self.outline.length + sum(c.length for c in self.cuts) + sum(math.pi * d for _, _, d in self.holes)

    @property
    def pierces(self) -> int:
        """Where the laser starts a cut: once per contour and per hole."""
        return 1 + len(self.cuts) + len(self.holes)

    def polygon(self, chord_tol: float = 0.05):
        """The part as a shapely Polygon (outline and inner cuts; holes are inside the part and
        take nothing on the sheet)."""
        from shapely.geometry import Polygon

        return Polygon(self.outline.sampled(chord_tol), [c.sampled(chord_tol) for c in self.cuts])

    def size(self) -> tuple[float, float]:
        pts = self.outline.sampled(0.5)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(hi[0] - lo[0]), float(hi[1] - lo[1])

    def placed(self, m: np.ndarray) -> "FlatPart":
        """This part moved by the 2D rigid motion ``m`` (3x3) onto a sheet."""
        pts = lambda a: tuple(float(c) for c in (m[:2, :2] @ np.asarray(a, float) + m[:2, 2]))  # noqa: E731
        return FlatPart(self.id, self.source, self.material, self.thickness_mm, self.outline.transformed(m),
                        tuple(c.transformed(m) for c in self.cuts),
                        tuple((*pts((x, y)), d) for x, y, d in self.holes), self.text, pts(self.text_at), self.text_height,
                        self.text_angle_deg + math.degrees(math.atan2(m[1, 0], m[0, 0])),
                        tuple((pts(a), pts(b)) for a, b in self.bend_lines), m @ self.frame)


def _rigid(angle: float, dx: float, dy: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, dx], [s, c, dy], [0.0, 0.0, 1.0]])


#: Flat patterns made lately, by their outline, cuts, holes, bend lines, material and thickness:
#: parts alike (the ribs of a bowl) are fitted once (:func:`outline_flat`).
_MADE: "OrderedDict[tuple, FlatPart]" = OrderedDict()
_MADE_MAX = 256


def outline_flat(part_id: str, material: str, thickness: float, ring, *, cuts=(), holes=(), hole_diameter=0.0,
                 bend_lines=()) -> FlatPart:
    """The flat pattern of a part from its outline in its own plane (points, mm), its inner
    cuts, holes and bend lines: the outline fitted with arcs, the id engraved in its largest
    inscribed circle, all turned so that the outline's smallest box lies along x from the
    origin. A part with the same outline, cuts, holes and bends as one made lately is that
    pattern under its own id."""
    ring = np.asarray(ring, float)
    key = (material, float(thickness), ring.shape, ring.tobytes(), tuple(np.asarray(c, float).tobytes() for c in cuts),
           np.asarray(holes, float).tobytes(), float(hole_diameter), repr(bend_lines))
    if key in _MADE:
        _MADE.move_to_end(key)
        return replace(_MADE[key], id=part_id, source=part_id, text=part_id)
    made = _outline_flat(part_id, material, thickness, ring, cuts, holes, hole_diameter, bend_lines)
    _MADE[key] = made
    while len(_MADE) > _MADE_MAX:
        _MADE.popitem(last=False)
    return made


def _outline_flat(part_id, material, thickness, ring, cuts, holes, hole_diameter, bend_lines) -> FlatPart:
    from shapely import maximum_inscribed_circle, minimum_rotated_rectangle
    from shapely.geometry import Polygon

    rect = np.asarray(minimum_rotated_rectangle(Polygon(ring)).exterior.coords)[:4]
    e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
    long_side = e1 if np.linalg.norm(e1) >= np.linalg.norm(e2) else e2
    m = _rigid(-math.atan2(long_side[1], long_side[0]), 0.0, 0.0)
    turned = ring @ m[:2, :2].T
    lo = turned.min(axis=0)
    m = _rigid(-math.atan2(long_side[1], long_side[0]), -lo[0], -lo[1])
    outline = fit_contour(ring @ m[:2, :2].T + m[:2, 2])
    if outline.area < 0:
        outline = outline.reversed()
    inner = []
    for ring_in in cuts:
        c = fit_contour(np.asarray(ring_in, float) @ m[:2, :2].T + m[:2, 2])
        inner.append(c if c.area < 0 else c.reversed())  # inner contours run clockwise
    drilled = tuple((float(x), float(y), float(hole_diameter))
                    for x, y in (np.asarray(holes, float).reshape(-1, 2) @ m[:2, :2].T + m[:2, 2]))
    poly = Polygon(outline.sampled(0.5), [c.sampled(0.5) for c in inner])
    circle = maximum_inscribed_circle(poly, 0.5)
    centre = np.asarray(circle.coords[0])
    height = float(min(40.0, max(5.0, 0.5 * float(circle.length))))
    bends = tuple((tuple(float(c) for c in m[:2, :2] @ np.asarray(a) + m[:2, 2]),
                   tuple(float(c) for c in m[:2, :2] @ np.asarray(b) + m[:2, 2])) for a, b in bend_lines)
    return FlatPart(part_id, part_id, material, float(thickness), outline, tuple(inner), drilled, part_id,
                    (float(centre[0]), float(centre[1])), height, 0.0, bends, m)


def panel_flat(part) -> FlatPart:
    """The flat pattern of a climbing panel Part (its ``fabrication["panel"]``): the outline
    of the panel's development, its holes, id and bend lines (:func:`outline_flat`)."""
    panel = part.fabrication["panel"]
    return outline_flat(part.id, part.fabrication.get("material", part.material),
                        float(part.quantities.get("thickness_mm", 0.0)), panel.outline,
                        cuts=getattr(panel, "cuts", ()), holes=panel.holes, hole_diameter=panel.hole_diameter_mm,
                        bend_lines=panel.bend_lines)


def rib_flat(part) -> FlatPart:
    """The flat pattern of a formwork rib's piece (its ``fabrication["outline"]``, in
    the frame's plane)."""
    return outline_flat(part.id, part.fabrication["material"], float(part.quantities["thickness_mm"]),
                        part.fabrication["outline"])


#: Part families cut flat, and how each becomes a FlatPart
FLAT_FAMILIES = {"panel": panel_flat, "rib": rib_flat}


def flat_parts(model) -> list[FlatPart]:
    """Every part of the Model that is cut from sheet, as a FlatPart, in the Model's order."""
    return [FLAT_FAMILIES[p.family](p) for p in model.parts if p.family in FLAT_FAMILIES]
