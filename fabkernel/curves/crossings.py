"""Crossings of bent tubes resolved by rule: moved apart, or welded as a node.

Two edge tubes (or one tube and itself) *cross* where their axes come closer than the sum of
their radii plus a clear ``gap``. :func:`resolve_crossings` takes every bent centreline at once
and treats each crossing by one of two rules:

* **separate** -- both tubes are moved apart, half the shortfall each, along the line of
  closest approach (for axes that meet, along the normal to both tangents). The move is made on
  the line-arc centreline itself: the intersection points (IPs) on both sides of the crossing
  move by the full push, the IPs within ``fade_mm`` of arc beyond them by a share that falls to
  zero as cos^2. Every bend stays an arc of the die's CLR, so the minimum bend radius holds by
  construction; a move that would make a fillet overlap, a straight shorter than the clamp or
  a bend too sharp for one draw is refused. The bent tube, not the design curve, is what must
  clear: moving the design curve would leave the bender's fit (up to ``bend_tol`` off the curve)
  to undo the push.
* **join** -- the thinner tube (for equal tubes, the second of the pair) is pulled onto the axis
  of the thicker just far enough for its section to land wholly inside the thicker one
  (``d + r_thin <= r_thick``), then cut there; its two ends are saddle-cut onto the thicker
  tube (:mod:`fabkernel.parts.node`). This is the welded node a shop makes where two members
  truly cross.
* **join, steepened** -- a saddle weld needs the members to meet at ``min_angle_deg`` or more
  (a flatter cope is a long sliver no welder can close). Where two tubes cross flatter than
  that and cannot be moved apart within the limit, the thin tube is turned onto the thick one:
  on each side of the crossing a bend is put into it (or an existing bend changed) and the
  straight after it runs onto the thick tube's axis at ``min_angle_deg`` plus
  ``STEEP_MARGIN_DEG``. The thin tube is cut where each arm reaches that axis and the stretch
  between (inside the thick tube) is taken out; both arms are saddle-cut onto the thick tube,
  each on a straight at least as long as its cope and the clamp. Of the places tried for the
  two bends, the one that moves the tube least is taken, and only within ``limit_mm``.

With ``rule="auto"`` a crossing is separated when neither tube has to move more than
``limit_mm``, else joined when the pull stays within ``limit_mm``, else (too flat to weld)
joined steepened when that stays within ``limit_mm``, else it is left unresolved (the caller
reports it as a failing finding with its place). ``"separate"`` and ``"join"`` use
one rule only. All crossings are solved together: after every round of moves the clearances of
all tubes are measured again, so a push that brings a third tube too close is seen and resolved
in the next round.

Arc lengths are measured along each centreline from its start (mm).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from fabkernel.errors import GeometryError, InputError

from ._linearc_geom import _fillet
from .bending import Centreline
from .clearance import find_clashes_by_pair

__all__ = ["Crossing", "Node", "Resolution", "RULES", "crossing_angle", "cut_at", "point_at", "resolve_crossings", "sub_centreline"]

RULES = ("auto", "separate", "join")
#: rounds of measure-and-move before a crossing still short is given up
MAX_ROUNDS = 12
#: passes that re-rule one place each before a failing tube has all its places re-ruled at once
FEW_PASSES = 8
#: holds tried below the limit while crossings stay unresolved, in equal steps down to half of it
HOLD_STEPS = 8
#: a separated crossing is pushed this much (mm) past its need, so float noise cannot leave it short
OVERSHOOT_MM = 0.5
#: a joined crossing is seated when its axes are at most this much (mm) farther apart than the seat allows
SEAT_TOL_MM = 0.25
#: a joined thin tube's section lands at least this much (mm) inside the thick one's wall (when it is thinner)
SEAT_MARGIN_MM = 2.0
#: crossings found again within this many of their needs (mm) of a known one are the same crossing
SAME_PLACE = 4.0
#: arc positions closer than this (degrees of a bend) to a bend's end are cut on the straight
_ARC_SNAP_DEG = 0.5
#: a steepened node's arms meet the thick tube this much (degrees) steeper than the weldable angle
STEEP_MARGIN_DEG = 1.0
#: arc distances (mm) from a flat crossing at which a bend turning the thin tube onto the thick
#: one is tried (besides the bends already there)
_STEEP_REACH = (150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 500.0, 600.0, 800.0, 1000.0)


@dataclass(frozen=True)
class Crossing:
    """Two places closer than ``need`` (mm): on tube ``a`` at arc ``s_a`` and tube ``b`` at ``s_b``."""

    a: str
    b: str
    s_a: float
    s_b: float
    point_a: tuple[float, float, float]
    point_b: tuple[float, float, float]
    distance: float  #: of the axes (mm)
    need: float  #: radii plus the gap (mm)


@dataclass(frozen=True)
class Node:
    """A welded node: ``thin`` cut at ``s_thin`` and its two ends saddled onto ``thick``."""

    thin: str
    thick: str
    s_thin: float
    s_thick: float
    point: tuple[float, float, float]  #: on the thin tube's axis, where it is cut
    distance: float  #: of the axes after the pull (mm)
    pull_mm: float  #: how far the thin tube was moved to seat (mm)
    #: a steepened node: the thin tube's stretch (arc lengths from, to) taken out between the
    #: two arms turned onto the thick tube; None for a node cut at ``s_thin`` alone
    span: tuple[float, float] | None = None
    #: the angle (degrees) at which the thin tube meets the thick one (the smaller of the arms')
    angle_deg: float | None = None


@dataclass(frozen=True)
class Separation:
    """A crossing moved apart: first as found, and the clear distance of the axes after."""

    crossing: Crossing
    distance_after: float


@dataclass(frozen=True)
class Resolution:
    centrelines: dict[str, Centreline]
    separated: tuple[Separation, ...]
    nodes: tuple[Node, ...]
    unresolved: tuple[tuple[Crossing, str], ...]  #: each with the reason
    #: per tube, the largest distance (mm) any of its IPs was moved
    moved_mm: dict[str, float] = field(default_factory=dict)
    #: the moves were held within this (mm): the limit, or a smaller hold that resolved more
    held_mm: float = math.inf


# --- arc-length geometry of a line-arc centreline ------------------------------------------


def _layout(cl: Centreline):
    """[(kind, k, s0, s1)] in order along the centreline: straight k, then bend k."""
    f = cl._fillet if cl._fillet is not None else _fillet(cl.ips, cl.clr)
    out, s = [], 0.0
    for k in range(len(f.d)):
        length = float(np.linalg.norm(f.line_b[k] - f.line_a[k]))
        out.append(("line", k, s, s + length))
        s += length
        if k < len(f.theta):
            arc = float(cl.clr * f.theta[k])
            out.append(("arc", k, s, s + arc))
            s += arc
    return f, out


def point_at(cl: Centreline, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Point and unit tangent of ``cl`` at arc length ``s`` (clamped to its ends)."""
    f, lay = _layout(cl)
    s = min(max(float(s), 0.0), lay[-1][3])
    kind, k, s0, s1 = next(x for x in lay if x[2] - 1e-9 <= s <= x[3] + 1e-9)
    if kind == "line":
        return f.line_a[k] + (s - s0) * f.d[k], f.d[k].copy()
    a = (s - s0) / cl.clr
    p = f.centre[k] + cl.clr * (math.cos(a) * f.u[k] + math.sin(a) * f.v[k])
    return p, -math.sin(a) * f.u[k] + math.cos(a) * f.v[k]


def rail_stations(cl: Centreline, *, max_turn_deg: float = 3.0, max_step_mm: float = 250.0):
    """Arc lengths, points and unit tangents along ``cl``: every straight's and bend's ends,
    bends in steps of at most ``max_turn_deg`` and straights of at most ``max_step_mm``. The
    tangents are the exact ones of the lines and arcs (not differences of the points)."""
    f, lay = _layout(cl)
    s_all: list[float] = []
    for kind, _k, s0, s1 in lay:
        if s1 - s0 <= 1e-9:
            continue
        step = max_step_mm if kind == "line" else cl.clr * math.radians(max_turn_deg)
        n = max(1, int(math.ceil((s1 - s0) / step)))
        s_all.extend(np.linspace(s0, s1, n + 1)[:-1])
    s_all.append(lay[-1][3])
    s = np.asarray(s_all)
    s = s[np.r_[True, np.diff(s) > 1e-6]]
    pts, tan = zip(*(point_at(cl, x) for x in s))
    return s, np.asarray(pts), np.asarray(tan)


def _ip_positions(cl: Centreline) -> np.ndarray:
    """Arc position of every IP: the ends at 0 and L, each bend's IP at the middle of its arc."""
    _, lay = _layout(cl)
    arcs = [(s0 + s1) / 2.0 for kind, _, s0, s1 in lay if kind == "arc"]
    return np.array([0.0] + arcs + [lay[-1][3]])


def cut_at(cl: Centreline, s: float) -> tuple[Centreline, Centreline]:
    """``cl`` cut at arc length ``s`` into the piece before and the piece after, anywhere: on a
    straight, or inside a bend (the bend is shared: the piece before ends on its first part, the
    piece after starts on the rest). The pieces meet at the same point with the same tangent."""
    f, lay = _layout(cl)
    length = lay[-1][3]
    if not 0.0 < s < length:
        raise InputError(f"cut at s={s:.1f} mm is not inside the centreline (0 to {length:.1f} mm)")
    kind, k, s0, s1 = next(x for x in lay if x[2] <= s <= x[3])
    if kind == "arc":
        snap = math.radians(_ARC_SNAP_DEG) * cl.clr
        if s - s0 < snap:
            kind, s = "line", s0
        elif s1 - s < snap:
            kind, k, s = "line", k + 1, s1
    if kind == "line":
        p = f.line_a[k] + (s - next(x[2] for x in lay if x[0] == "line" and x[1] == k)) * f.d[k]
        before = np.vstack([cl.ips[: k + 1], p])
        after = np.vstack([p, cl.ips[k + 1:]])
    else:
        a, theta = (s - s0) / cl.clr, float(f.theta[k])
        p, t = point_at(cl, s)
        ip1 = f.t_in[k] + cl.clr * math.tan(a / 2.0) * f.d[k]
        ip2 = p + cl.clr * math.tan((theta - a) / 2.0) * t
        before = np.vstack([cl.ips[: k + 1], ip1, p])
        after = np.vstack([p, ip2, cl.ips[k + 2:]])
    return cl.with_ips(before), cl.with_ips(after)


def sub_centreline(cl: Centreline, s0: float, s1: float) -> Centreline:
    """The stretch of ``cl`` between arc lengths ``s0`` < ``s1`` (clamped to its ends)."""
    length = cl.length
    s0, s1 = max(0.0, s0), min(length, s1)
    if s1 - s0 <= 1e-6:
        raise InputError(f"empty stretch {s0:.1f}-{s1:.1f} mm of a {length:.1f} mm centreline")
    piece = cut_at(cl, s1)[0] if s1 < length - 1e-6 else cl
    return cut_at(piece, s0)[1] if s0 > 1e-6 else piece


# --- finding and moving ---------------------------------------------------------------------


def _crossings(cls: Mapping[str, Centreline], radii: Mapping[str, float], gap: float) -> list[Crossing]:
    """Every passage of two tubes (or one and itself) closer than their radii plus ``gap``.

    A passage is a connected stretch of both closer than that: it is looked for with each
    pair's own need (one search per distinct need), so that two approaches of thin tubes that
    a thicker pair's reach would join into one are each seen (a close one, such as a node, would
    otherwise hide a shallower one beside it from the rounds)."""
    names = list(cls)
    r = np.array([radii[n] for n in names])
    need = r[:, None] + r[None, :] + gap
    return [Crossing(names[c.a], names[c.b], c.s_a, c.s_b, c.point_a, c.point_b, c.distance, float(need[c.a, c.b]))
            for c in find_clashes_by_pair([cls[n].sample() for n in names], need)]


def _weights(positions: np.ndarray, s: float, fade: float, rigid: np.ndarray) -> np.ndarray:
    """Share of a push at arc ``s`` each IP takes: 1 for the IPs on both sides of it, falling as
    cos^2 to 0 over ``fade`` mm of arc beyond them. The two IPs of a ``rigid`` segment (a short
    straight: one near the clamp length, which a move must not shorten) take the same share,
    the larger of theirs."""
    i0 = int(np.clip(np.searchsorted(positions, s, side="right") - 1, 0, len(positions) - 2))
    lo, hi = positions[i0], positions[i0 + 1]
    beyond = np.maximum(lo - positions, 0.0) + np.maximum(positions - hi, 0.0)
    w = np.where(beyond < fade, np.cos(0.5 * np.pi * beyond / fade) ** 2, 0.0)
    w[i0] = w[i0 + 1] = 1.0
    for k in np.flatnonzero(rigid):  # outwards from the crossing, so a chain of short straights moves as one
        if k >= i0:
            w[k + 1] = max(w[k], w[k + 1])
    for k in np.flatnonzero(rigid)[::-1]:
        if k < i0:
            w[k] = max(w[k], w[k + 1])
    return w


def _rigid(cl: Centreline) -> np.ndarray:
    """Per IP segment, whether it is a short inner straight (under twice the clamp length)."""
    st = np.asarray(cl.straights, float)
    out = st < 2.0 * cl.clamp
    out[0] = out[-1] = False
    return out


def _direction(c: Crossing, cls: Mapping[str, Centreline]) -> np.ndarray:
    """Unit vector from b's axis to a's along their closest approach (the common normal when
    the axes meet)."""
    d = np.subtract(c.point_a, c.point_b)
    n = float(np.linalg.norm(d))
    if n > 1e-6:
        return d / n
    ta, tb = point_at(cls[c.a], c.s_a)[1], point_at(cls[c.b], c.s_b)[1]
    m = np.cross(ta, tb)
    if np.linalg.norm(m) < 1e-9:
        m = np.cross(ta, [0.0, 0.0, 1.0]) if abs(ta[2]) < 0.9 else np.cross(ta, [1.0, 0.0, 0.0])
    return m / np.linalg.norm(m)


def _seat(c: Crossing, radii: Mapping[str, float]) -> tuple[str, str, float]:
    """(thin, thick, axis distance at which the thin tube's section lands inside the thick)."""
    ra, rb = radii[c.a], radii[c.b]
    thin, thick = (c.a, c.b) if ra < rb else (c.b, c.a)
    return thin, thick, max(0.0, abs(ra - rb) - SEAT_MARGIN_MM)


def _keep_straights(original: Centreline, ips: np.ndarray, rounds: int = 20) -> np.ndarray:
    """``ips`` with every inner straight that the move made shorter than the clamp (or than it
    was, if it was shorter) lengthened again along itself: its two IPs step apart by half the
    shortfall each. A move turns the segments next to a short straight, and the bends at its
    ends take longer tangents; this gives the straight back its clamp length, a few mm."""
    ips = np.array(ips, float)
    floor = np.minimum(original.clamp, np.asarray(original.straights, float))
    for _ in range(rounds):
        f = _fillet(ips, original.clr)
        short = np.flatnonzero(f.straights[1:-1] < floor[1:-1] - 1e-9) + 1
        if not len(short):
            break
        for k in short:
            step = 0.5 * (floor[k] - f.straights[k]) + 1e-6
            ips[k] -= step * f.d[k]
            ips[k + 1] += step * f.d[k]
    return ips


def _ok(cl: Centreline, original: Centreline) -> str | None:
    """Why a moved centreline cannot be bent, or None."""
    floor = min(original.clamp, original.min_inner_straight) - 1e-6
    if cl.min_inner_straight < floor:
        return f"a straight between bends would be {cl.min_inner_straight:.0f} mm, shorter than the clamp"
    if min(cl.straights[0], cl.straights[-1]) < -1e-6:
        return "an end straight would vanish"
    return None


def _clear_near(a: Centreline, b: Centreline, at: np.ndarray, within: float, nodes=(), need: float = 0.0) -> float:
    """Closest distance (mm) of the axes of ``a`` and ``b`` within ``within`` of the point ``at``
    (on 2 mm samples: the clear distance after a separation, for the report). Where the two
    are welded at a node (``nodes``: its points), the stretches of both that run into it
    closer than ``need`` are left out: there they come together by design."""
    from scipy.spatial import cKDTree

    pa, pb = a.sample(), b.sample()
    keep_a, keep_b = np.ones(len(pa), bool), np.ones(len(pb), bool)
    if len(nodes):
        da, db = cKDTree(pb).query(pa)[0], cKDTree(pa).query(pb)[0]
        for point in nodes:
            keep_a &= ~_run_around(da < need, int(np.argmin(np.linalg.norm(pa - point, axis=1))))
            keep_b &= ~_run_around(db < need, int(np.argmin(np.linalg.norm(pb - point, axis=1))))
    pa = pa[keep_a & (np.linalg.norm(pa - at, axis=1) < within)]
    pb = pb[keep_b & (np.linalg.norm(pb - at, axis=1) < within)]
    if not len(pa) or not len(pb):
        return math.inf
    return float(cKDTree(pb).query(pa)[0].min())


def _run_around(close: np.ndarray, k: int) -> np.ndarray:
    """The run of True in ``close`` that holds index ``k`` (none if ``close[k]`` is False)."""
    out = np.zeros(len(close), bool)
    if not close[k]:
        return out
    lo = k - int(np.argmin(close[k::-1])) + 1 if not close[: k + 1].all() else 0
    hi = k + int(np.argmin(close[k:])) - 1 if not close[k:].all() else len(close) - 1
    out[lo : hi + 1] = True
    return out


class _Place:
    """One crossing as the resolution follows it: its rule, the crossing as first found, where
    it is now on both tubes, and how far a node's thin tube was pulled."""

    def __init__(self, rule: str, c: Crossing):
        self.rule, self.first = rule, c
        self.pa, self.pb = np.array(c.point_a), np.array(c.point_b)
        self.pull = 0.0  #: how far this place has pushed its tubes (mm): a node's pull, a separation's pushes
        self.why = ""
        self.last = c  #: the crossing as last found
        self.steep_tried = False  #: a steepened join was already tried here

    def matches(self, c: Crossing) -> bool:
        f = self.first
        if {f.a, f.b} != {c.a, c.b}:
            return False
        pa, pb = (c.point_a, c.point_b) if f.a == c.a else (c.point_b, c.point_a)
        near = SAME_PLACE * c.need
        straight = np.linalg.norm(np.subtract(pa, self.pa)) < near and np.linalg.norm(np.subtract(pb, self.pb)) < near
        swapped = f.a == f.b and np.linalg.norm(np.subtract(pb, self.pa)) < near and np.linalg.norm(np.subtract(pa, self.pb)) < near
        return bool(straight or swapped)

    def follow(self, c: Crossing) -> None:
        f = self.first
        self.last = c
        self.pa, self.pb = (np.array(c.point_a), np.array(c.point_b)) if f.a == c.a else (np.array(c.point_b), np.array(c.point_a))


def crossing_angle(c: Crossing, cls: Mapping[str, Centreline]) -> float:
    """The acute angle (degrees) between the two axes at the crossing."""
    return math.degrees(_acute(point_at(cls[c.a], c.s_a)[1], point_at(cls[c.b], c.s_b)[1]))


def _joinable(c: Crossing, cls, radii, limit: float, min_angle: float) -> str:
    """Why a crossing cannot be welded as a node ("" when it can)."""
    thin, _, seat = _seat(c, radii)
    pull = max(0.0, c.distance - seat)
    if pull > limit:
        return f"seating a node pulls tube {thin} {pull:.0f} mm, more than the limit of {limit:g} mm"
    angle = crossing_angle(c, cls)
    if angle < min_angle:
        return f"the tubes cross at {angle:.0f} degrees, too flat for a saddle weld (at least {min_angle:g})"
    return ""


def _steepable(c: Crossing, cls, rule: str, min_angle: float) -> bool:
    """Whether a crossing too flat to weld may be tried as a steepened join."""
    return rule != "separate" and c.a != c.b and crossing_angle(c, cls) < min_angle


def _choose(c: Crossing, cls, radii, rule: str, limit: float, min_angle: float) -> tuple[str, str]:
    """The rule a crossing takes when first found, or "unresolved" with the reason (a separation
    is tried when the two tubes could share its shortfall within the limit)."""
    push = 0.5 * (c.need - c.distance) + OVERSHOOT_MM
    if rule in ("auto", "separate") and push <= limit:
        return "separate", ""
    no_join = _joinable(c, cls, radii, limit, min_angle) if rule != "separate" else ""
    if rule in ("auto", "join") and not no_join:
        return "join", ""
    if _steepable(c, cls, rule, min_angle):
        return "steep", ""
    why = []
    if rule != "join":
        why.append(f"separating moves each tube {push:.0f} mm, more than the limit of {limit:g} mm")
    if no_join:
        why.append(no_join)
    return "unresolved", "; ".join(why)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / float(np.linalg.norm(v))


def _acute(a: np.ndarray, b: np.ndarray) -> float:
    """The acute angle (radians) between the lines of unit vectors ``a`` and ``b``."""
    return math.acos(min(1.0, abs(float(a @ b))))


def _steep_anchors(cl: Centreline, s: float, side: int):
    """Where a bend that turns a tube onto another at arc ``s`` can go on one side of it (side -1
    before, +1 after): a new bend on a straight at each of _STEEP_REACH (a clamp of straight
    left on both sides of it) and each bend or end already there within the farthest reach.
    Each as (point, split): the IPs kept are ips[:split] before it or ips[split:] after it."""
    _, lay = _layout(cl)
    out = []
    for reach in _STEEP_REACH:
        x = s + side * reach
        el = next((e for e in lay if e[2] <= x <= e[3]), None)
        if el is None or el[0] != "line" or min(x - el[2], el[3] - x) < cl.clamp:
            continue
        out.append((point_at(cl, x)[0], el[1] + 1))  # line k runs from ips[k] to ips[k+1]
    pos = _ip_positions(cl)
    for j, x in enumerate(pos):
        if 0.5 * _STEEP_REACH[0] <= side * (x - s) <= _STEEP_REACH[-1]:
            out.append((cl.ips[j].copy(), j if side < 0 else j + 1))
    return out


def _steepen(thin: Centreline, thick: Centreline, s_thin: float, s_thick: float, r_thin: float, r_thick: float,
             *, original: Centreline, min_angle: float, limit: float):
    """``thin`` turned onto ``thick`` at a flat crossing (the module text's steepened join):
    (centreline, (T1, T2), angle in degrees, largest distance from ``original`` in mm), where
    T1 and T2 are the IPs inside the thick tube that bound the stretch taken out; or the reason
    no place for the bends works."""
    from scipy.spatial import cKDTree

    phi = math.radians(min_angle + STEEP_MARGIN_DEG)
    sigma = 1.0 if float(point_at(thin, s_thin)[1] @ point_at(thick, s_thick)[1]) >= 0.0 else -1.0

    # an arm may end off the thick tube's axis by as much as its section still lands inside the
    # thick one (the seat), towards the side the thin tube lies on
    seat = max(0.0, r_thick - r_thin - SEAT_MARGIN_MM)
    o, u = point_at(thick, s_thick)
    w = point_at(thin, s_thin)[0] - o
    w -= float(w @ u) * u
    off = seat * _unit(w) if np.linalg.norm(w) > 1e-6 else np.zeros(3)

    def on_axis(p: np.ndarray, side: int) -> float | None:
        """Arc position on the thick tube where a line from ``p`` meets its axis at phi (side -1:
        p lies before the crossing, the line runs on along the thin tube's way)."""
        sa = s_thick
        for _ in range(8):
            o, u = point_at(thick, sa)
            w = p - (o + off)
            f = float(w @ (sigma * u))
            h = float(np.linalg.norm(w - f * sigma * u))
            step = f - side * h / math.tan(phi)
            sa += sigma * step
            if not 0.0 < sa < thick.length:
                return None
            if abs(step) < 1e-3:
                return sa
        return None

    base = original.sample()
    tree = cKDTree(base)
    floor = min(original.clamp, original.min_inner_straight) - 1e-6
    best, least = None, math.inf
    for p1, i1 in _steep_anchors(thin, s_thin, -1):
        sa = on_axis(p1, -1)
        if sa is None:
            continue
        a1, u1 = point_at(thick, sa)
        a1 = a1 + off
        d1 = _unit(a1 - p1)
        for p2, i2 in _steep_anchors(thin, s_thin, +1):
            sb = on_axis(p2, +1)
            if sb is None or sigma * (sb - sa) <= 0.0:
                continue
            a2, u2 = point_at(thick, sb)
            a2 = a2 + off
            d2 = _unit(p2 - a2)
            t1 = t2 = thin.clr * math.tan(0.5 * phi)
            for _ in range(30):  # the fillets at T1, T2 start where the arms reach the axis
                m = _unit(a2 - t2 * d2 - a1 - t1 * d1)
                n1 = thin.clr * math.tan(0.5 * math.acos(min(1.0, max(-1.0, float(d1 @ m)))))
                n2 = thin.clr * math.tan(0.5 * math.acos(min(1.0, max(-1.0, float(m @ d2)))))
                done = abs(n1 - t1) + abs(n2 - t2) < 1e-6
                t1, t2 = n1, n2
                if done:
                    break
            T1, T2 = a1 + t1 * d1, a2 - t2 * d2
            if float((T2 - T1) @ (sigma * u1)) <= t1 + t2:
                continue  # no room between the arms for the stretch taken out
            ips = np.vstack([thin.ips[:i1], p1, T1, T2, p2, thin.ips[i2:]])
            try:
                cl = thin.with_ips(ips)
            except (GeometryError, InputError):
                continue
            j1 = _bend_at(cl, T1, T2)
            if j1 is None:
                continue
            j2 = j1 + 1
            st = np.asarray(cl.straights, float)
            psi1, psi2 = _acute(d1, u1), _acute(d2, u2)
            if min(psi1, psi2) < math.radians(min_angle):
                continue
            # each arm: a straight as long as its cope (onto the thick tube's outside) and the clamp
            need1 = max(cl.clamp, r_thick / math.sin(psi1) + r_thin / math.tan(psi1))
            need2 = max(cl.clamp, r_thick / math.sin(psi2) + r_thin / math.tan(psi2))
            inner = np.delete(st[1:-1], j1 - 1) if len(st) > 2 else st[1:-1]
            if st[j1 - 1] < need1 or st[j2] < need2 or (len(inner) and inner.min() < floor) or min(st[0], st[-1]) < -1e-6:
                continue
            s1, s2 = _span(cl, T1, T2)
            if np.linalg.norm(point_at(cl, s1)[0] - a1) > 0.5 or np.linalg.norm(point_at(cl, s2)[0] - a2) > 0.5:
                continue
            pts = cl.sample()
            arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
            kept = pts[(arc <= s1) | (arc >= s2)]
            far = float(tree.query(kept)[0].max())
            if far < least:
                least = far
                if far <= limit:
                    best = (cl, (T1, T2), math.degrees(min(psi1, psi2)), far)
    if best is not None:
        return best
    if math.isfinite(least):
        return f"turning it onto the thick tube at {min_angle + STEEP_MARGIN_DEG:g} degrees moves it {least:.0f} mm, more than the limit of {limit:g} mm"
    return "there is no room on it for the bends that would turn it onto the thick tube"


def _bend_at(cl: Centreline, T1: np.ndarray, T2: np.ndarray) -> int | None:
    """The index in ``cl.ips`` of the inner IP ``T1`` when the next IP is ``T2`` (a steepened
    node's two bends inside the thick tube), else None."""
    j = [k for k, q in enumerate(cl.ips) if np.allclose(q, T1, atol=1e-9)]
    if len(j) != 1 or not 0 < j[0] < len(cl.ips) - 2 or not np.allclose(cl.ips[j[0] + 1], T2, atol=1e-9):
        return None
    return j[0]


def _span(cl: Centreline, T1: np.ndarray, T2: np.ndarray) -> tuple[float, float] | None:
    """The arc stretch of ``cl`` between the start of its bend at IP ``T1`` and the end of its
    bend at IP ``T2`` (a steepened node's stretch taken out)."""
    j = _bend_at(cl, T1, T2)
    if j is None:
        return None
    _, lay = _layout(cl)
    return (next(e[2] for e in lay if e[0] == "arc" and e[1] == j - 1),
            next(e[3] for e in lay if e[0] == "arc" and e[1] == j))


def _steep_all(cls, places, original, radii, limit, min_angle) -> dict:
    """The steepened joins of ``places`` made on ``cls`` (in place), one after another; a place
    where none can be made becomes unresolved with the reason. Returns place -> (thin, thick,
    T1, T2, angle, distance moved)."""
    made = {}
    for p in places:
        if p.rule != "steep":
            continue
        c = p.last
        ra, rb = radii[c.a], radii[c.b]
        options = [(c.b, c.a, c.s_b, c.s_a)] if ra > rb else [(c.a, c.b, c.s_a, c.s_b)] if ra < rb else \
            [(c.b, c.a, c.s_b, c.s_a), (c.a, c.b, c.s_a, c.s_b)]
        tried = []
        for thin, thick, s_thin, s_thick in options:
            got = _steepen(cls[thin], cls[thick], s_thin, s_thick, radii[thin], radii[thick], original=original[thin],
                           min_angle=min_angle, limit=limit)
            tried.append((thin, thick, got))
        ok = [t for t in tried if not isinstance(t[2], str)]
        if not ok:
            thin, _, why = tried[0]
            p.rule, p.why = "unresolved", f"tube {thin} is too flat to weld and cannot be steepened: {why}"
            continue
        thin, thick, (cl, (T1, T2), angle, far) = min(ok, key=lambda t: t[2][3])
        cls[thin] = cl
        made[p] = (thin, thick, T1, T2, angle, far)
    return made


def _attempt(original, radii, gap, limit, rule, fade, min_angle, forced):
    """One pass of rounds from the original centrelines, with the rules ``forced`` on the places
    a failed pass gave up. Returns (centrelines, displacements, places, failure); the failure is
    None or (tube name, why) of the first move that could not be made."""
    cls = dict(original)
    disp = {n: np.zeros_like(cl.ips) for n, cl in cls.items()}
    positions = {n: _ip_positions(cl) for n, cl in cls.items()}
    rigid = {n: _rigid(cl) for n, cl in cls.items()}
    places: list[_Place] = []
    for _ in range(MAX_ROUNDS):
        moves: dict[str, list[tuple[float, np.ndarray, _Place]]] = {}
        for c in _crossings(cls, radii, gap):
            place = next((p for p in places if p.matches(c)), None)
            if place is None:
                old = next((p for p in forced if p.matches(c)), None)
                chosen = _choose(c, cls, radii, rule, limit, min_angle) if old is None else (old.rule, old.why)
                place = _Place(chosen[0], c)
                place.why = chosen[1]
                place.steep_tried = old is not None and old.steep_tried
                places.append(place)
            place.follow(c)
            if place.rule in ("unresolved", "steep"):  # a steepened join is made after the moves
                continue
            n = _direction(c, cls)
            if place.rule == "separate":
                push = 0.5 * (c.need - c.distance) + OVERSHOOT_MM
                moves.setdefault(c.a, []).append((c.s_a, push * n, place))
                moves.setdefault(c.b, []).append((c.s_b, -push * n, place))
                place.pull += push
                continue
            thin, _, seat = _seat(c, radii)
            if c.distance > seat + SEAT_TOL_MM:
                # the thin tube (for a tube crossing itself, its branch at s_b) moves onto the thick
                toward, s_thin = (-n, c.s_a) if thin == c.a and c.a != c.b else (n, c.s_b)
                moves.setdefault(thin, []).append((s_thin, (c.distance - seat) * toward, place))
                place.pull += c.distance - seat
        if not moves:
            break
        for name, pushes in moves.items():
            trial = disp[name].copy()
            for s, v, _p in pushes:
                trial += _weights(positions[name], s, fade, rigid[name])[:, None] * v[None, :]
            # the place that moved this tube most is the one re-ruled if the move fails
            worst = max(pushes, key=lambda x: x[2].pull)[2]
            far = float(np.linalg.norm(trial, axis=1).max())
            if far > limit + 1e-6:
                return cls, disp, places, (name, f"it would move {far:.0f} mm in all, more than the limit of {limit:g} mm", worst)
            try:
                trial = _keep_straights(original[name], original[name].ips + trial) - original[name].ips
                moved = original[name].with_ips(original[name].ips + trial)
            except GeometryError as exc:
                return cls, disp, places, (name, str(exc), worst)
            why = _ok(moved, original[name])
            if why is not None:
                return cls, disp, places, (name, why, worst)
            disp[name], cls[name] = trial, moved
    return cls, disp, places, None


def resolve_crossings(
    centrelines: Mapping[str, Centreline],
    radii: Mapping[str, float],
    *,
    gap: float,
    limit_mm: float,
    rule: str = "auto",
    fade_mm: float = 1500.0,
    min_angle_deg: float = 25.0,
    map_fn: Callable | None = None,
    batch: int = 1,
) -> Resolution:
    """Every crossing of ``centrelines`` (name -> bent centreline; ``radii`` name -> outside
    radius, mm) resolved by ``rule`` (see the module text). Returns the moved centrelines, what
    was separated, the nodes to cut and weld, what stays unresolved, and how far each tube moved.

    A pass whose move cannot be made (past the limit, or not bendable) is started again from the
    original centrelines with the crossings of that tube re-ruled: under ``"auto"`` a separation
    becomes a node where the pull allows, otherwise the crossing stays unresolved.

    The rounds are greedy, so a larger limit is not always better: it lets an early push go
    farther and make a crossing elsewhere. So the moves are first held within ``limit_mm``, and
    while crossings stay unresolved, within holds of ``HOLD_STEPS`` smaller shares of it down to
    half; the first hold that resolves everything is taken, else the one that leaves fewest
    unresolved (then fewest nodes, then the largest hold). Any resolution found within a smaller
    limit is thus one a larger limit finds too. ``map_fn(fn, holds, context=...)`` (a
    :class:`fabkernel.parallel.Workers` map) tries ``batch`` holds at a time."""
    if rule not in RULES:
        raise InputError(f"crossing rule {rule!r}: choose one of {', '.join(RULES)}")
    for label, v in (("gap", gap), ("limit_mm", limit_mm), ("fade_mm", fade_mm)):
        if not math.isfinite(v) or v < 0 or (label == "fade_mm" and v == 0):
            raise InputError(f"resolve_crossings: {label} = {v!r}; give a finite distance in mm")
    context = (dict(centrelines), dict(radii), gap, rule, fade_mm, min_angle_deg)
    run = map_fn or (lambda fn, items, context: [fn(x, context) for x in items])
    # the limit alone first (it mostly resolves everything), then ``batch`` smaller holds at a
    # time (a limit of 0 has no smaller ones)
    smaller = [limit_mm * (1.0 - 0.5 * k / HOLD_STEPS) for k in range(1, HOLD_STEPS + 1)] if limit_mm > 0 else []
    step = max(1, batch)
    tried: list[Resolution] = []
    for chunk in [[limit_mm]] + [smaller[k:k + step] for k in range(0, len(smaller), step)]:
        tried += run(_held, chunk, context=context)
        done = next((r for r in tried if not r.unresolved), None)
        if done is not None:
            return done
    return min(tried, key=lambda r: (len(r.unresolved), len(r.nodes), -r.held_mm))


def _held(hold: float, context) -> Resolution:
    """:func:`_resolve` with every move held within ``hold`` mm (a worker's item)."""
    original, radii, gap, rule, fade, min_angle = context
    return dataclasses.replace(_resolve(original, radii, gap, hold, rule, fade, min_angle), held_mm=float(hold))


def _resolve(original, radii, gap, limit_mm, rule, fade_mm, min_angle_deg) -> Resolution:
    """The greedy passes of rounds, every move within ``limit_mm``."""
    forced: list[_Place] = []
    attempts = 0
    while True:
        cls, disp, places, failure = _attempt(original, radii, gap, limit_mm, rule, fade_mm, min_angle_deg, forced)
        if failure is None:
            made = _steep_all(cls, places, original, radii, limit_mm, min_angle_deg)
            result = _classify(places, made, cls, radii, gap, disp)
            # a flat crossing that its separation did not clear (it slid along the tubes, or stayed
            # short) is tried as a steepened join in a pass of its own
            failed = {id(c) for c, _ in result.unresolved}
            again = [p for p in places if p.rule == "separate" and id(p.first) in failed and not p.steep_tried
                     and _steepable(p.first, original, rule, min_angle_deg)]
            if not again:
                return result
            for p in again:
                p.rule, p.steep_tried = "steep", True
            forced = places
            continue
        # the place that moved the failing tube most is ruled again, and the pass starts over;
        # after a few such passes, every place of that tube at once (a knot of crossings would
        # otherwise take a pass per place)
        name, why, worst = failure
        attempts += 1
        again = [worst] if attempts <= FEW_PASSES else \
            [p for p in places if p.rule not in ("unresolved", "steep") and name in (p.first.a, p.first.b)]
        for p in again:
            no_join = _joinable(p.first, original, radii, limit_mm, min_angle_deg)
            if p.rule == "separate" and rule == "auto" and not no_join:
                p.rule = "join"  # the separation ran into a limit: weld the crossing instead
            elif p.rule == "separate" and _steepable(p.first, original, rule, min_angle_deg):
                p.rule = "steep"  # too flat to weld as it lies: turn the thin tube onto the thick one
            else:
                p.rule, p.why = "unresolved", f"moving tube {name}: {why}" + (f"; {no_join}" if no_join else "")
        forced = places


def _classify(places, made, cls, radii, gap, disp) -> Resolution:
    """What became of every place once the moves and the steepened joins are made."""
    final = _crossings(cls, radii, gap)
    separated, nodes, unresolved = [], [], []
    moved = {n: float(np.linalg.norm(d, axis=1).max()) for n, d in disp.items() if np.any(d)}
    slid = []  # separations the last rounds did not see again: measured once the nodes are known
    for p in places:
        c = p.first
        here = [x for x in final if p.matches(x)]
        if p.rule == "unresolved":
            unresolved.append((c, p.why))
        elif p.rule == "steep":
            thin, thick, T1, T2, angle, far = made[p]
            span = _span(cls[thin], T1, T2)
            if span is None:
                unresolved.append((c, f"the steepened node on tube {thin} was undone by a later one"))
                continue
            mid = 0.5 * (span[0] + span[1])
            at = point_at(cls[thin], mid)[0]
            K = cls[thick].sample()
            arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(K, axis=0), axis=1))]
            k = int(np.argmin(np.linalg.norm(K - at, axis=1)))
            nodes.append(Node(thin, thick, float(mid), float(arc[k]), tuple(map(float, at)), float(np.linalg.norm(K[k] - at)),
                              float(far), (float(span[0]), float(span[1])), float(angle)))
            moved[thin] = max(moved.get(thin, 0.0), float(far))
        elif p.rule == "separate":
            if here:
                unresolved.append((c, f"still {here[0].distance:.0f} mm apart after {MAX_ROUNDS} rounds of moves"))
            else:
                slid.append(p)
        elif here:  # a node (unless the moves of other crossings took the tubes apart)
            x = here[0]
            thin, thick, seat = _seat(x, radii)
            if x.a == x.b:
                s_thin, s_thick, at = x.s_b, x.s_a, x.point_b
            else:
                s_thin, s_thick, at = (x.s_a, x.s_b, x.point_a) if thin == x.a else (x.s_b, x.s_a, x.point_b)
            if x.distance > seat + 2 * SEAT_TOL_MM:
                unresolved.append((c, f"the node could not be seated: the axes stay {x.distance:.1f} mm apart"))
                continue
            nodes.append(Node(thin, thick, float(s_thin), float(s_thick), tuple(map(float, at)), float(x.distance), float(p.pull),
                              angle_deg=crossing_angle(x, cls)))
    for p in slid:
        # where the two tubes run into a node of theirs they come closer than the need by design
        c = p.first
        at_nodes = [np.asarray(n.point) for n in nodes if {n.thin, n.thick} == {c.a, c.b}]
        clear = _clear_near(cls[c.a], cls[c.b], p.pa, SAME_PLACE * c.need, at_nodes, c.need)
        if clear < c.need - 2.0 * OVERSHOOT_MM:  # it slid along the tubes, out of sight of the rounds
            unresolved.append((c, f"still {clear:.0f} mm apart near here after the moves"))
        else:
            separated.append(Separation(c, clear))
    for x in final:  # a crossing the last round's moves made, which no round saw
        if not any(p.matches(x) for p in places):
            unresolved.append((x, f"made by the moves of the last of {MAX_ROUNDS} rounds"))
    return Resolution(cls, tuple(separated), tuple(nodes), tuple(unresolved), moved)
