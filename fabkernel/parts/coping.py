"""The bowl's coping (thesis 4.3.4): a steel pipe along the lip, roll-bent as a chain of arcs.

The pipe's axis follows the lip (the top of the riding surface) set back and down so that the
pipe stands ``forward`` mm out over the riding surface and ``upward`` mm above the deck, the
two projections EN 14974 (as the thesis quotes it) holds to 3-12 mm and 3-30 mm, on a pipe of
at least 40 mm. A three-roll bender makes arcs of any radius above its limit, so the axis is a
G1 chain of arcs (:func:`fabkernel.curves.biarc.biarc_chain`) within ``tol`` of the set-back
lip and no tighter than the roll radius; its roll table lists, per arc, where it starts along
the pipe, its radius, angle and length, and which way it turns, and rebuilds the axis from
the first point and tangent alone.

The closed chain is cut into pieces no longer than a stock length, at the joints between arcs
(an arc longer than a stock length is cut in two), each swept as a tube of its own: a closed
pipe swept in one goes round onto its own end face. Not made yet: the splices joining the
pieces and their sealed ends, which come with the bowl's design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import tables
from ..errors import InputError
from ..forms.transition import lip_edge, loop_frames

__all__ = ["Coping", "CopingSplice", "coping_splices", "make_coping", "rebuild_axis", "roll_table", "split_chain"]

#: EN 14974 as the thesis quotes it (4.3.4): the coping's outside diameter at least this (mm) ...
COPING_MIN_OD_MM = 40.0
#: ... standing forward of the riding surface by this much (mm) ...
FORWARD_RANGE_MM = (3.0, 12.0)
#: ... and above the deck by this much (mm).
UPWARD_RANGE_MM = (3.0, 30.0)
#: The set-back lip is handed to the arc fit as points this far apart (mm).
AXIS_STEP_MM = 20.0


@dataclass(frozen=True)
class Coping:
    """The coping: its section, projections (mm), the arc chain of its whole axis, and per
    piece its own chain and solid."""

    section: tables.CHS
    forward_mm: float
    upward_mm: float
    chain: object  #: fabkernel.curves.biarc.ArcChain
    pieces: tuple  #: ArcChain per piece, in order round the lip
    solids: tuple


def _split_arc(a, share: float):
    """Arc ``a`` cut at ``share`` of its length: two arcs."""
    from ..curves.biarc import Arc

    mid = tuple(float(v) for v in a.point(share))
    if a.is_straight:
        first = Arc(a.index, a.start, mid, a.tangent, a.radius, 0.0, a.length * share, None, None)
        second = Arc(a.index, mid, a.end, a.tangent, a.radius, 0.0, a.length * (1 - share), None, None)
        return first, second
    c = np.asarray(a.centre)
    u = (np.asarray(mid) - c) / a.radius
    n = np.asarray(a.normal)
    t2 = tuple(float(v) for v in np.cross(n, u))
    first = Arc(a.index, a.start, mid, a.tangent, a.radius, a.angle_deg * share, a.length * share, a.centre, a.normal)
    second = Arc(a.index, mid, a.end, t2, a.radius, a.angle_deg * (1 - share), a.length * (1 - share), a.centre,
                 a.normal)
    return first, second


def split_chain(chain, stock: float) -> list:
    """The closed ``chain`` as open chains of at most ``stock`` mm each, cut between arcs (an
    arc longer than ``stock`` is cut within), as few and as even as that allows."""
    from ..curves.biarc import ArcChain

    n = max(int(math.ceil(chain.length / stock)), 2)
    target = chain.length / n
    arcs = list(chain.arcs)
    out, cur, run = [], [], 0.0
    while arcs:
        a = arcs.pop(0)
        if run + a.length > stock + 1e-9:
            if not cur or a.length > stock:
                a, rest = _split_arc(a, (min(stock, target) - run) / a.length)
                arcs.insert(0, rest)
                cur.append(a)
            else:
                arcs.insert(0, a)
            out.append(cur)
            cur, run = [], 0.0
            continue
        cur.append(a)
        run += a.length
        if run >= target - 1e-9 and len(out) < n - 1:
            out.append(cur)
            cur, run = [], 0.0
    if cur:
        out.append(cur)
    return [ArcChain(tuple(p), False, chain.r_min, chain.tol, chain.deviation) for p in out]


def _take(arcs, length: float, from_end: bool) -> list:
    """The first (or last) ``length`` mm of the chain of ``arcs``, as arcs."""
    seq = list(reversed(arcs)) if from_end else list(arcs)
    out, run = [], 0.0
    for a in seq:
        if run + a.length >= length - 1e-9:
            share = (length - run) / a.length
            first, second = _split_arc(a, 1.0 - share if from_end else share)
            out.append(second if from_end else first)
            break
        out.append(a)
        run += a.length
    else:
        raise InputError(f"coping piece of {run:.0f} mm is shorter than the {length:.0f} mm a splice sleeve reaches into it")
    return list(reversed(out)) if from_end else out


@dataclass(frozen=True)
class CopingSplice:
    """One splice of the coping: its rolled sleeve (a Part), the welds, and the cut (mm)."""

    sleeve: object  #: fabkernel.model.Part
    joints: tuple
    point: tuple[float, float, float]


def coping_splices(coping: Coping, ids) -> list[CopingSplice]:
    """The splices joining the coping's pieces (Parts named ``ids``, in order) round the loop:
    after piece k, the sleeve ``splice-<id k>``, rolled along the last and first half sleeve
    length of the two pieces it joins."""
    from ..model import Joint, Part
    from .splice import FAMILY, SLEEVE_MATERIAL, splice_size
    from .tube import sweep_tube

    ids = list(ids)
    if len(ids) != len(coping.pieces):
        raise InputError(f"{len(coping.pieces)} coping pieces but {len(ids)} ids; give one id per piece")
    size = splice_size(coping.section)
    half = size.length / 2.0
    out = []
    for k, (a, b) in enumerate(zip(coping.pieces, coping.pieces[1:] + coping.pieces[:1])):
        from ..curves.biarc import ArcChain

        arcs = _take(a.arcs, half, True) + _take(b.arcs, half, False)
        sid = f"splice-{ids[k]}"
        solid = sweep_tube(ArcChain(tuple(arcs), False, a.r_min, a.tol, a.deviation), size.sleeve, name=sid)
        cut = tuple(float(c) for c in b.arcs[0].start)
        plugs = (tuple(float(c) for c in _take(a.arcs, half / 2.0, True)[0].start),
                 tuple(float(c) for c in _take(b.arcs, half / 2.0, False)[-1].end))
        sleeve = Part(sid, FAMILY, SLEEVE_MATERIAL, solid, size.sleeve.name, None,
                      {"cut_length_mm": round(size.length, 3), "mass_kg": size.mass_kg, "count": 1,
                       "play_mm": round(size.play, 3)},
                      colour=tables.colour(FAMILY),
                      fabrication={"fits": size.tube.name, "plug_welds": plugs,
                                   "rolled_radii_mm": tuple(sorted({round(x.radius, 1) for x in arcs}))})
        b_id = ids[(k + 1) % len(ids)]
        joints = (Joint(ids[k], b_id, "weld", cut), Joint(sid, ids[k], "weld", plugs[0]), Joint(sid, b_id, "weld", plugs[1]))
        out.append(CopingSplice(sleeve, joints, cut))
    return out


def _check_range(name: str, value: float, lo: float, hi: float) -> float:
    if not np.isfinite(value) or not lo <= value <= hi:
        raise InputError(f"coping {name} projection {value!r} mm: EN 14974 asks {lo:g}-{hi:g} mm")
    return float(value)


def coping_axis(lip, od: float, forward: float, upward: float) -> np.ndarray:
    """Points of the pipe's axis, AXIS_STEP_MM apart along the lip: each lip point moved
    ``forward - od / 2`` inward and ``upward - od / 2`` up (the pipe's front then stands
    ``forward`` over the riding surface, its top ``upward`` over the deck)."""
    edge = lip_edge(lip)
    n = max(int(math.ceil(float(edge.length) / AXIS_STEP_MM)), 16)
    P, _, N, _ = loop_frames(edge, np.arange(n) / n)
    A = P + (forward - od / 2.0) * N + np.array([0.0, 0.0, upward - od / 2.0])
    return np.vstack([A, A[:1]])


def make_coping(lip, *, section, forward: float, upward: float, roll_r_min: float, tol: float,
                stock: float | None = None) -> Coping:
    """The coping pipe of ``section`` (an EN 10219 CHS) along ``lip``, ``forward`` and
    ``upward`` mm proud, roll-bent no tighter than ``roll_r_min`` within ``tol`` mm, in pieces
    of at most ``stock`` mm (the longest CHS stock length if not given)."""
    from ..curves.biarc import biarc_chain
    from .tube import sweep_tube

    chs = tables.chs(section)
    if chs.od < COPING_MIN_OD_MM:
        raise InputError(f"coping {chs.name}: EN 14974 asks a coping of at least {COPING_MIN_OD_MM:g} mm; "
                         f"choose a CHS of {COPING_MIN_OD_MM:g} mm or more")
    forward = _check_range("forward", forward, *FORWARD_RANGE_MM)
    upward = _check_range("upward", upward, *UPWARD_RANGE_MM)
    chain = biarc_chain(coping_axis(lip, chs.od, forward, upward), r_min=roll_r_min, tol=tol, od=chs.od, closed=True)
    stock = float(max(tables.stock_lengths("chs"))) if stock is None else float(stock)
    if not np.isfinite(stock) or stock <= 0:
        raise InputError(f"coping stock length {stock!r}: give a positive length in mm")
    pieces = split_chain(chain, stock)
    solids = tuple(sweep_tube(p, chs, name=f"coping-{i + 1:02d}") for i, p in enumerate(pieces))
    return Coping(chs, forward, upward, chain, tuple(pieces), solids)


def roll_table(chain) -> list[dict]:
    """The roll-bender's table: per arc of ``chain``, where it starts along the pipe (mm), its
    radius (mm, inf for a straight), angle (deg), arc length (mm) and which way it turns seen
    from above (``left``/``right``; ``straight``)."""
    rows, s = [], 0.0
    for a in chain.arcs:
        if a.is_straight:
            turn = "straight"
        else:
            turn = "left" if (a.normal[2] if a.normal is not None else 0.0) > 0 else "right"
        rows.append({"arc": a.index, "start_mm": s, "radius_mm": a.radius, "angle_deg": a.angle_deg,
                     "arc_length_mm": a.length, "turn": turn})
        s += a.length
    return rows


def rebuild_axis(rows: list[dict], start, tangent, step: float = 10.0) -> np.ndarray:
    """The axis a bender makes from ``rows`` (:func:`roll_table`), in plan at the start's
    height, from the first point and tangent alone: each arc fed its length at its radius about its
    centre on its side (as a roller makes it), each straight run along the tangent. Points about ``step`` mm apart."""
    p = np.asarray(start, float)[:2].copy()
    t = np.asarray(tangent, float)[:2]
    t = t / np.linalg.norm(t)
    out = [p.copy()]
    for r in rows:
        n = max(int(math.ceil(r["arc_length_mm"] / step)), 1)
        if r["turn"] == "straight":
            for k in range(1, n + 1):
                out.append(p + t * r["arc_length_mm"] * k / n)
            p = out[-1].copy()
            continue
        side = 1.0 if r["turn"] == "left" else -1.0
        left = np.array([-t[1], t[0]]) * side
        c = p + r["radius_mm"] * left
        # the roller sets a radius and feeds a length: the turn is the length over the radius (an
        # arc's angle, rounded in its table, loses most of itself on the chain's millimetre arcs)
        a_total = r["arc_length_mm"] / r["radius_mm"] * side
        u = p - c
        for k in range(1, n + 1):
            a = a_total * k / n
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            out.append(c + rot @ u)
        rot = np.array([[math.cos(a_total), -math.sin(a_total)], [math.sin(a_total), math.cos(a_total)]])
        p, t = out[-1].copy(), rot @ t
    z = float(np.asarray(start, float)[2])
    return np.column_stack([np.asarray(out), np.full(len(out), z)])
