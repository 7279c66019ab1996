"""Welded bars between two tubes: the shop's rules for a bar, its passage past every other tube,
its saddle-cut ends and its holes (thesis 4.2.4: grid bars and supports welded onto the edges).

:func:`make_bar` turns one planned bar (two end points on the axes of the tubes it joins) into
a Part, or leaves it out with a :class:`~fabkernel.findings.Finding` saying why -- never made
badly, never dropped silently. It runs well on worker processes: the :class:`TubeIndex` is the
map's context. Any design with welded members (the climber's grids and supports, the bowl's
battens) uses it; the limits are rows of ``tables/rules.csv``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from fabkernel import tables
from fabkernel.curves import dist_to_polyline, segment_distance
from fabkernel.errors import FabError, InputError
from fabkernel.findings import Finding
from fabkernel.model import Joint, Part
from fabkernel.parts import mass_kg
from fabkernel.parts.tube_index import TubeIndex

from .holes import drill_part
from .saddle import bar_between

__all__ = ["BarJob", "BarResult", "bar_ends", "bar_passage", "bars_key", "branch_section", "make_bar", "steeper_ends"]


@dataclass(frozen=True)
class BarJob:
    """One planned bar: ``bar`` has ``id``, ``p0``/``p1`` (axis ends on the tubes' axes), ``rails``
    (the two tubes' names) and ``drill_points``; ``section`` is the wanted CHS."""

    bar: object
    section: tables.CHS
    family: str
    drill: bool = False
    material: str = "steel_chs"


@dataclass(frozen=True)
class BarResult:
    """The parts one planned bar became (one bar, the two halves of a bar split at a tube it
    crossed, or none) with the notes about them and their welds onto their tubes."""

    parts: tuple[Part, ...] = ()
    findings: tuple[Finding, ...] = ()
    joints: tuple[Joint, ...] = ()

    @property
    def part(self) -> Part | None:
        """The bar, when it was made whole."""
        return self.parts[0] if len(self.parts) == 1 else None


def _finding(rule: str, bar, advice: str, *, measured=None, limit=None, parts=(), location=None) -> Finding:
    return Finding.of(rule, measured=measured, limit=limit, parts=(bar.id, *parts), location=location, advice=advice)


def branch_section(section: tables.CHS, tube_ods: Sequence[float]) -> tables.CHS:
    """``section``, or the largest real section not wider than the branch ratio of the tubes."""
    limit = tables.rule_limit("bar.branch_ratio") * min(tube_ods)
    if section.od <= limit:
        return section
    fits = [c for c in tables.sections() if c.od <= limit]
    if not fits:
        raise InputError(f"no EN 10219 section is narrow enough ({limit:.1f} mm) to land on a {min(tube_ods):g} mm tube; "
                         "choose a larger edge tube")
    return max(fits, key=lambda c: (c.od, -abs(c.wall - section.wall)))


def _boxes_meet(lo: np.ndarray, hi: np.ndarray, pts: np.ndarray) -> bool:
    return bool(np.all(pts.min(axis=0) <= hi) and np.all(lo <= pts.max(axis=0)))


def bar_passage(bar, bar_radius: float, axes: Mapping[str, np.ndarray], radii: Mapping[str, float], tree=None):
    """How far the bar runs inside each of its two tubes, as the reach (mm, from its end point)
    that the cutting piece of that tube must cover; or, if the bar would also cross a tube
    anywhere else -- a third tube, or one of its own where it comes back -- a Finding.

    The bar (a cylinder of ``bar_radius``) and a tube overlap where the bar's axis comes within
    the sum of their radii of the tube's axis. From each end that holds for a first stretch
    (the bar starts on the tube's axis); the saddle cut removes it, if the cutting piece of the
    tube reaches past it. Anywhere else the bar would pass through steel: no cut can fix that.
    ``tree(name)``, when given, is a search tree of ``axes[name]``.
    """
    a, c = np.asarray(bar.p0, float), np.asarray(bar.p1, float)
    length = float(np.linalg.norm(c - a))
    s = np.append(np.arange(0.0, length, tables.figure("bar_axis_step_mm")), length)
    X = a + np.outer(s / length, c - a)
    stretch = {}
    lo, hi = X.min(axis=0), X.max(axis=0)
    for name, axis_pts in axes.items():
        reach = radii[name] + bar_radius
        if name not in bar.rails and not _boxes_meet(lo - reach, hi + reach, axis_pts):
            continue
        d = dist_to_polyline(X, axis_pts, tree(name) if tree else None)
        close = d < reach
        if name == bar.rails[0] and close[0]:
            k = int(np.argmin(close)) if not close.all() else len(close)
            stretch[0] = s[min(k, len(s) - 1)]
            close[:k] = False
        if name == bar.rails[1] and close[-1]:
            k = int(np.argmin(close[::-1])) if not close.all() else len(close)
            stretch[1] = length - s[max(len(s) - 1 - k, 0)]
            close[len(close) - k:] = False
        if close.any():
            i = int(np.argmax(close))
            e = i + int(np.argmin(close[i:])) if not close[i:].all() else len(close)
            j = i + int(np.argmin(d[i:e]))  # the closest approach of the run that enters the tube
            return _finding("bar.passage", bar,
                            f"would pass through tube-{name} {s[i]:.0f} mm from its end on {bar.rails[0]}; "
                            "move the grid or reroute the tube",
                            measured=float(d[j]), limit=reach, parts=(f"tube-{name}",), location=X[j])
    # the piece reaches past the stretch by the bar's radius and the tube's, for the slant
    # of the end faces
    return tuple(stretch.get(k, 0.0) + bar_radius + radii[r] for k, r in enumerate(bar.rails))


def _along(axis_pts: np.ndarray, p, offsets: np.ndarray, keep: float):
    """Points of the axis polyline ``axis_pts`` at arc-length ``offsets`` from its point nearest
    ``p``, and the offsets kept: those that stay at least ``keep`` from both ends of the axis."""
    seg = np.diff(axis_pts, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg_len)))
    i = int(np.argmin(np.linalg.norm(axis_pts - np.asarray(p, float), axis=1)))
    target = s[i] + offsets
    ok = (target >= keep) & (target <= s[-1] - keep)
    target, offsets = target[ok], offsets[ok]
    pts = np.column_stack([np.interp(target, s, axis_pts[:, j]) for j in range(3)])
    return pts, offsets


def steeper_ends(bar, index: TubeIndex, min_angle_deg: float, window_mm: float, step_mm: float = 10.0):
    """The bar with its two end points slid along their rails, each by at most ``window_mm``,
    so that it meets both at ``min_angle_deg`` or more; of all such, the one whose larger slide
    is least (then whose slides sum least), with the two slides (mm, signed along the rails'
    sampled direction); None when there is none. Its drill points keep their places along it,
    as fractions of its length. Each end stays two tube diameters from its tube's ends."""
    offsets = np.arange(-window_mm, window_mm + step_mm / 2.0, step_mm)
    ends, tangents, slid = [], [], []
    for r, q in zip(bar.rails, (bar.p0, bar.p1)):
        pts, off = _along(index.axes[r], q, offsets, keep=2.0 * index.sections[r].od)
        if not len(off):
            return None
        ends.append(pts), slid.append(off)
        tangents.append(np.array([index.tangent(r, x) for x in pts]))
    d = ends[1][None, :, :] - ends[0][:, None, :]
    u = d / np.maximum(np.linalg.norm(d, axis=2), 1e-9)[:, :, None]
    cos0 = np.abs(np.einsum("ijk,ik->ij", u, tangents[0]))
    cos1 = np.abs(np.einsum("ijk,jk->ij", u, tangents[1]))
    steep = np.degrees(np.arccos(np.minimum(1.0, np.maximum(cos0, cos1)))) >= min_angle_deg
    if not steep.any():
        return None
    a0, a1 = np.abs(slid[0])[:, None], np.abs(slid[1])[None, :]
    cost = np.where(steep, np.maximum(a0, a1) + 1e-3 * (a0 + a1), np.inf)
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    p0, p1 = ends[0][i], ends[1][j]
    a, c = np.asarray(bar.p0, float), np.asarray(bar.p1, float)
    L2 = float(np.dot(c - a, c - a))
    drills = tuple(tuple(map(float, p0 + float(np.dot(np.asarray(h) - a, c - a) / L2) * (p1 - p0))) for h in bar.drill_points)
    moved = dataclasses.replace(bar, p0=tuple(map(float, p0)), p1=tuple(map(float, p1)), drill_points=drills)
    return moved, (float(slid[0][i]), float(slid[1][j]))


def _angles(bar, index: TubeIndex) -> list[float]:
    """The angles (deg) at which the bar meets its two rails."""
    axis = np.subtract(bar.p1, bar.p0)
    u = axis / np.linalg.norm(axis)
    return [float(np.degrees(np.arccos(min(1.0, abs(float(np.dot(u, index.tangent(r, q))))))))
            for r, q in zip(bar.rails, (bar.p0, bar.p1))]


def bar_ends(bar, index: TubeIndex) -> tuple[tuple, tuple]:
    """The axis ends :func:`make_bar` welds the bar at: its planned ends, or the ends slid along
    the rails where it meets one too flat (:func:`steeper_ends`). What must keep clear of the
    bar before it is made (the panels) reads these."""
    if min(_angles(bar, index)) >= tables.rule_limit("bar.min_angle"):
        return bar.p0, bar.p1
    found = steeper_ends(bar, index, tables.rule_limit("bar.min_angle"), tables.rule_limit("bar.ends_slid"))
    return (found[0].p0, found[0].p1) if found else (bar.p0, bar.p1)


def _slid(job: BarJob, index: TubeIndex, split: bool, angles: list[float], min_angle: float) -> BarResult:
    """The bar made with its ends slid along the rails (:func:`steeper_ends`), with a note saying
    by how much; or the ``bar.min_angle`` finding when no slide within the window helps. The
    parts made keep, beside their holes, where those holes were planned (``planned_holes``), so
    the ropes find them."""
    b = job.bar
    k = int(np.argmin(angles))
    window = tables.rule_limit("bar.ends_slid")
    found = steeper_ends(b, index, min_angle, window)
    if found is None:
        return BarResult((), (_finding("bar.min_angle", b, f"meets tube-{b.rails[k]} too flat for a saddle weld, and no end "
                                         f"points within {window:g} mm along the rails meet both at {min_angle:g} deg",
                                         measured=min(angles), parts=(f"tube-{b.rails[k]}",),
                                         location=(b.p0, b.p1)[k]),))
    moved, (s0, s1) = found
    made = make_bar(dataclasses.replace(job, bar=moved), index, split=split, slide=False)
    planned = dict(zip(moved.drill_points, b.drill_points))
    parts = tuple(dataclasses.replace(p, fabrication={**p.fabrication, "planned_holes": tuple(
        planned[h] for h in p.fabrication.get("holes", ()))}) for p in made.parts)
    note = _finding("bar.ends_slid", b, f"met tube-{b.rails[k]} at {min(angles):.1f} deg: its ends slid {s0:+.0f} mm along "
                    f"tube-{b.rails[0]} and {s1:+.0f} mm along tube-{b.rails[1]} to meet both at {min_angle:g} deg or more",
                    measured=max(abs(s0), abs(s1)), limit=window, location=(b.p0, b.p1)[k])
    return BarResult(parts, (note,) + made.findings, made.joints)


def bars_key(index: TubeIndex, jobs: Sequence[BarJob]) -> tuple:
    """What the bars :func:`make_bar` cuts from ``jobs`` onto ``index`` depend on, as a key for
    a BuildCache: every tube's bend points, die and section, and the jobs themselves (ends,
    section, family, drill points), as a digest."""
    import hashlib
    import pickle

    tubes = tuple(sorted((name, digest, index.sections[name].name) for name, (digest, _) in index.geometry.items()))
    return ("bars", tubes, hashlib.sha256(pickle.dumps(list(jobs), protocol=pickle.HIGHEST_PROTOCOL)).hexdigest())


def make_bar(job: BarJob, index: TubeIndex, *, split: bool = True, slide: bool = True) -> BarResult:
    """One bar between two tubes of ``index``, saddle-cut onto both and drilled (see module).
    A bar that would run through a third tube is split there, as a welder would, into two bars
    saddle-cut onto it (``<id>-via-<tube>-1`` from the first rail, ``-2`` to the second), each
    held to every rule a bar is; with ``split`` False it is left out instead. A bar that meets a
    rail flatter than ``bar.min_angle`` has its ends slid along the rails within the window of
    ``bar.ends_slid`` first (with ``slide`` False it is left out instead)."""
    b = job.bar
    radii = index.radii
    section = branch_section(job.section, (2 * radii[b.rails[0]], 2 * radii[b.rails[1]]))
    notes = []
    if section is not job.section:
        notes.append(_finding("bar.branch_ratio", b, f"{job.section.name} narrowed to {section.name}",
                              measured=job.section.od / min(2 * radii[r] for r in b.rails),
                              parts=tuple(f"tube-{r}" for r in b.rails)))
    axis = np.subtract(b.p1, b.p0)
    length = float(np.linalg.norm(axis))
    mid = tuple(np.add(b.p0, b.p1) / 2.0)
    clear = length - radii[b.rails[0]] - radii[b.rails[1]]
    min_clear = tables.rule_limit("bar.min_clear")
    if clear < min_clear * section.od:
        return BarResult((), (_finding("bar.min_clear", b, f"only {clear:.0f} mm between the tubes {b.rails[0]} and "
                                         f"{b.rails[1]}: weld the tubes to each other instead",
                                         measured=clear / section.od, location=mid),))
    angles = _angles(b, index)
    min_angle = tables.rule_limit("bar.min_angle")
    if min(angles) < min_angle:
        if slide:
            return _slid(job, index, split, angles, min_angle)
        k = int(np.argmin(angles))
        return BarResult((), (_finding("bar.min_angle", b, f"meets tube-{b.rails[k]} too flat for a saddle weld",
                                         measured=min(angles), parts=(f"tube-{b.rails[k]}",),
                                         location=(b.p0, b.p1)[k]),))
    passage = bar_passage(b, section.radius, index.axes, radii, index.axis_tree)
    if isinstance(passage, Finding):
        if split and passage.parts[1][5:] not in b.rails:
            return _split_at(job, index, passage)
        return BarResult((), (passage,))
    try:
        # each end is cut by the piece of its tube that holds all of the bar inside that tube
        ends = tuple(index.near_envelope(r, q, reach, neighbours=0) for r, q, reach in zip(b.rails, (b.p0, b.p1), passage))
        solid, cut = bar_between(b.p0, b.p1, section, ends_on=ends)
        m = tables.material(job.material)
        part = Part(b.id, job.family, m.name, solid, section.name, None,
                    {"cut_length_mm": cut, "axis_length_mm": b.length, "mass_kg": mass_kg(solid.volume)},
                    tables.colour(job.family), {"axis": (tuple(b.p0), tuple(b.p1)), "radius_mm": section.radius})
        if job.drill and b.drill_points:
            # holes across the bar, perpendicular to it and horizontal where possible
            side = np.cross(axis, (0.0, 0.0, 1.0))
            if np.linalg.norm(side) < 1e-6 * length:
                side = np.cross(axis, (1.0, 0.0, 0.0))
            part = drill_part(part, b.drill_points, tuple(side / np.linalg.norm(side)), tables.figure("rope_ring_hole_mm"))
    except FabError as exc:
        return BarResult((), (_finding("bar.not_made", b, str(exc), location=mid),))
    # a fresh Solid on the same B-rep: boolean results carry an OCC history that does not pickle
    part = dataclasses.replace(part, shape=type(part.shape)(part.shape.wrapped))
    welds = tuple(Joint(b.id, f"tube-{r}", "weld", q) for r, q in zip(b.rails, (b.p0, b.p1)))
    return BarResult((part,), tuple(notes), welds)


def _split_at(job: BarJob, index: TubeIndex, crossing: Finding) -> BarResult:
    """The two bars a planned bar becomes at the tube it would cross: both end on that tube's
    axis at the point nearest the planned bar's axis; each keeps the holes on its side that lie
    clear of the tube."""
    b = job.bar
    tube = crossing.parts[1][5:]
    a, c = np.asarray(b.p0, float), np.asarray(b.p1, float)
    axis = index.axes[tube]
    u = (c - a) / np.linalg.norm(c - a)
    t = np.clip((axis - a) @ u, 0.0, float(np.linalg.norm(c - a)))
    k = int(np.argmin(np.linalg.norm(a + np.outer(t, u) - axis, axis=1)))
    q, tq = axis[k], float(t[k])
    keep = index.radii[tube] + tables.figure("rope_ring_hole_mm")
    holes = [(float((np.asarray(h) - a) @ u), h) for h in b.drill_points]
    first = tuple(h for s, h in holes if s < tq - keep)
    second = tuple(h for s, h in holes if s > tq + keep)
    dropped = len(holes) - len(first) - len(second)
    halves = (
        dataclasses.replace(b, id=f"{b.id}-via-{tube}-1", p1=tuple(map(float, q)), rails=(b.rails[0], tube), drill_points=first),
        dataclasses.replace(b, id=f"{b.id}-via-{tube}-2", p0=tuple(map(float, q)), rails=(tube, b.rails[1]), drill_points=second),
    )
    made = [make_bar(dataclasses.replace(job, bar=h), index, split=False, slide=False) for h in halves]
    note = _finding("bar.split", b, f"split at tube-{tube} into {halves[0].id} and {halves[1].id}"
                    + (f"; {dropped} hole(s) inside the tube dropped" if dropped else ""),
                    measured=crossing.measured, limit=crossing.limit,
                    parts=(halves[0].id, halves[1].id, f"tube-{tube}"), location=tuple(q))
    return BarResult(tuple(p for m in made for p in m.parts), (note,) + tuple(f for m in made for f in m.findings),
                     tuple(j for m in made for j in m.joints))


def crowded(bars: Sequence[Part], others: Sequence[Part], *, most_mm3: float = 1.0) -> tuple[list[Part], list[Finding]]:
    """The ``bars`` that share no steel with a bar kept before them or with one of the
    ``others`` (footings), and a finding for each one left out. Two bars of neighbouring bays
    land on their middle rail at one point and fold onto each other where the bays turn sharply;
    a footing's ring may stand where a bar lands. Checked by OCC booleans on pairs whose boxes
    meet; ``most_mm3`` is the share allowed to the slivers of touching faces."""
    from fabkernel.parts import common_volume

    def box(p):
        b = p.shape.bounding_box()
        return np.array(tuple(b.min)), np.array(tuple(b.max))

    def meet(a, b):
        return bool(np.all(a[0] <= b[1]) and np.all(b[0] <= a[1]))

    def near(a, b):  # the axes first: most pairs whose boxes meet stand apart
        if "axis" in a.fabrication and "axis" in b.fabrication:
            (p0, p1), (q0, q1) = (np.asarray(x.fabrication["axis"], float) for x in (a, b))
            return segment_distance(p0, p1, q0, q1) <= a.fabrication["radius_mm"] + b.fabrication["radius_mm"] + 1e-3
        return True  # (OCC's distance is slower here than the boolean itself: 1.5 s against 0.15 s)

    fixed = [(p, box(p)) for p in others if p.shape is not None]
    kept, notes = [], []
    for bar in bars:
        bb = box(bar)
        hit = next((p for p, pb in fixed if meet(bb, pb) and near(bar, p)
                    and common_volume(bar.shape, p.shape) > most_mm3), None)
        if hit is None:
            kept.append(bar)
            fixed.append((bar, bb))
            continue
        mid = tuple(float(x) for x in 0.5 * (bb[0] + bb[1]))
        notes.append(Finding.of("bar.crowded", parts=(bar.id, hit.id), location=mid,
                                advice=f"would share steel with {hit.id}; left out"))
    return kept, notes

