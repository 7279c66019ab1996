"""Edge tubes as a shop delivers them: bent on a rotary-draw die, cut into pieces no longer than
the stock they come from, spliced back together, capped on their open ends.

Two jobs run on the workers: :func:`bend_job` (a design curve to its bent centreline) and, once
the crossings are resolved, :func:`split_sweep` (the centreline cut at its welded nodes and to
stock, each piece swept, the pieces next to a node coped); :func:`edge_tube_parts` turns that
into Parts and the joints between them. One tube named ``LHEE`` is the part ``tube-LHEE`` when
it is one piece, else the pieces ``tube-LHEE-1`` ... ``tube-LHEE-n``: a splice sleeve
``splice-tube-LHEE-k`` joins two stock pieces, a node joins a piece's end to a thicker tube.
Whatever was planned on the whole tube (a bar's weld, a footing's ring, a finding) is moved onto
the piece at its place by :meth:`EdgeTubes.rename`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from fabkernel import tables
from fabkernel.errors import InputError
from fabkernel.findings import Finding
from fabkernel.model import Joint, Part

from .cap import make_cap
from .splice import splice_pieces
from .tube import bent_tube, sweep_tube

__all__ = ["EdgeTubes", "NodeCut", "bend_job", "edge_tube_parts", "split_sweep"]


def bend_job(job):
    """``(name, design edge, section, bend tolerance)`` -> the bent line-arc centreline. Runs on
    a worker process."""
    name, edge, sec, bend_tol = job
    return bent_tube(name, edge, sec, bend_tol, sweep=False)


@dataclass(frozen=True)
class NodeCut:
    """Where a tube is cut at a welded node: arc length on it, the thick tube and the stretch of
    its centreline the cope is cut with, and the thick tube's outside radius."""

    s: float
    thick: str
    rod: object  # Centreline
    radius: float
    point: tuple[float, float, float]
    #: a steepened node: the tube resumes here (mm of arc), the stretch from ``s`` taken out
    upto: float | None = None

    @property
    def end(self) -> float:
        """Where the tube resumes after the node (mm of arc)."""
        return self.s if self.upto is None else self.upto


def split_sweep(job):
    """``(name, centreline, section, stock length, node cuts, avoid)`` -> (centreline, pieces,
    one swept solid per piece, links, ends). The tube is cut at its nodes into runs, each run into
    pieces that fit the stock, with no cut inside the ``avoid`` arc intervals; ``links[k]`` says how piece k meets piece k+1 (``"splice"`` or the
    thick tube of a node), ``ends`` how the tube starts and ends (``"cap"`` or a thick tube).
    Pieces next to a node are coped onto the thick tube. Runs on a worker process."""
    from fabkernel.curves import split_centreline
    from fabkernel.curves.crossings import cut_at

    from .node import cope, node_rod

    name, cl, sec, stock, cuts, avoid = job
    runs, starts, seams, rest, done = [], [], [], cl, 0.0  # the runs, and where each starts on the tube (mm)
    ends = ["cap", "cap"]
    for c in sorted(cuts, key=lambda c: c.s):
        local, resume = c.s - done, c.end - done
        # an end that reaches only just past the node is swallowed by it: the tube ends there
        short = 2.0 * (c.radius + sec.od)
        if local < short:
            rest = cut_at(rest, resume)[1]
            ends[0] = c
        elif rest.length - resume < short:
            rest = cut_at(rest, local)[0]
            ends[1] = c
            break
        else:
            runs.append(cut_at(rest, local)[0])
            starts.append(done)
            rest = cut_at(rest, resume)[1]  # a steepened node's stretch inside the thick tube is left out
            seams.append(c)
        done = c.end
    runs.append(rest)
    starts.append(done)
    pieces, links = [], []
    for k, (run, start) in enumerate(zip(runs, starts)):
        try:
            part = split_centreline(run, stock, name=f"tube-{name}", avoid=[(a - start, b - start) for a, b in avoid])
        except InputError:  # no cut clear of the bars: cut where the stock allows (bar.on_splice reports it)
            part = split_centreline(run, stock, name=f"tube-{name}")
        if pieces:
            links.append(seams[k - 1])
        links.extend(["splice"] * (len(part) - 1))
        pieces.extend(part)
    n = len(pieces)
    ids = (f"tube-{name}",) if n == 1 else tuple(f"tube-{name}-{k}" for k in range(1, n + 1))
    solids = []
    for k, (pid, piece) in enumerate(zip(ids, pieces)):
        solid = sweep_tube(piece, sec, name=pid)
        tools = [x for x in ((ends[0] if k == 0 else links[k - 1]), (ends[1] if k == n - 1 else links[k]))
                 if isinstance(x, NodeCut)]
        if tools:
            samples = piece.sample()
            mid = samples[len(samples) // 2]
            solid = cope(solid, [node_rod(t.rod, t.radius) for t in tools], mid, pid)
        solids.append(solid)
    names = lambda xs: [x.thick if isinstance(x, NodeCut) else x for x in xs]  # noqa: E731
    return cl, pieces, solids, names(links), names(ends)


@dataclass
class EdgeTubes:
    """The edge tubes' parts, their joints and notes, and where each tube's pieces are."""

    tubes: list[Part] = field(default_factory=list)
    caps: list[Part] = field(default_factory=list)
    sleeves: list[Part] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)
    #: tube name -> (piece part ids, piece centrelines)
    pieces: dict[str, tuple[tuple[str, ...], tuple]] = field(default_factory=dict)
    #: tube name -> its whole bent centreline (the pieces laid end to end)
    centrelines: dict[str, object] = field(default_factory=dict)

    def piece_id(self, part_id: str, point) -> str:
        """The id of the piece of ``tube-<name>`` at ``point``; other ids unchanged."""
        from fabkernel.curves import piece_at

        name = part_id.removeprefix("tube-")
        if not part_id.startswith("tube-") or name not in self.pieces:
            return part_id
        ids, cls = self.pieces[name]
        return ids[0] if len(ids) == 1 or point is None else ids[piece_at(cls, point)]

    def rename(self, joints: Iterable[Joint] = (), findings: Iterable[Finding] = ()):
        """Joints and findings that name whole tubes, naming the pieces at their places."""
        js = [dataclasses.replace(j, a=self.piece_id(j.a, j.location), b=self.piece_id(j.b, j.location)) for j in joints]
        fs = [dataclasses.replace(f, parts=tuple(self.piece_id(p, f.location) for p in f.parts)) for f in findings]
        return js, fs

    def at_splices(self, joints: Iterable[Joint], bars: Iterable[Part]) -> tuple[list[Joint], list[Finding]]:
        """The joints of bars that land where a tube is spliced, welded to the piece their steel
        touches rather than the one the landing point is nearer by the centrelines: the bar's
        surface points on the tube (its tessellation within a mm of the tube's outside) are
        taken to the cut plane, and the bar is welded to the piece on each side that holds some
        of them. A bar on both sides lands over the butt weld: a finding says so."""
        bar = {p.id: p for p in bars}
        pieces = {p.id: p for p in self.tubes if p.family == "edge_tube"}
        by_tube: dict[str, dict[int, str]] = {}
        for p in pieces.values():
            by_tube.setdefault(p.fabrication["tube"], {})[p.fabrication["piece"]] = p.id
        out, notes = [], []
        for j in joints:
            piece = pieces.get(j.b)
            if j.a not in bar or piece is None or piece.fabrication["pieces"] == 1:
                out.append(j)
                continue
            cl, k = piece.fabrication["centreline"], piece.fabrication["piece"]
            near = [(end, sign) for end, sign in ((0, -1), (-1, 1))
                    if np.linalg.norm(cl.ips[end] - np.asarray(j.location)) < 3.0 * cl.od]
            other = by_tube[piece.fabrication["tube"]].get(k + near[0][1]) if near else None
            if other is None:
                out.append(j)  # far from the cuts (or at the tube's own end): the centreline names the piece
                continue
            end, sign = near[0]
            cut = cl.ips[end]
            t = cl.ips[1] - cl.ips[0] if end == 0 else cl.ips[-1] - cl.ips[-2]
            t = t / np.linalg.norm(t)
            pts = np.asarray([tuple(v) for v in bar[j.a].shape.tessellate(0.5)[0]], float)
            on = pts[np.abs(np.linalg.norm(np.cross(pts - cut, t), axis=1) - cl.od / 2.0) < 1.0]
            on = on[np.linalg.norm(on - np.asarray(j.location), axis=1) < 3.0 * cl.od]
            side = np.sign((on - cut) @ t) * sign if len(on) else np.zeros(1)
            names = ([j.b] if (side <= 0).any() else []) + ([other] if (side > 0).any() else [])
            out.extend(dataclasses.replace(j, b=n) for n in names)
            if len(names) == 2:
                notes.append(Finding.of("bar.on_splice", parts=(j.a, *names), location=tuple(map(float, cut)),
                                        advice="the bar's saddle weld runs over the butt weld of the splice; "
                                               "weld the butt flush first, or move the cut"))
        return out, notes


def edge_tube_parts(results: Mapping[str, tuple], sections: Mapping[str, tables.CHS]) -> EdgeTubes:
    """Parts of every edge tube from :func:`split_sweep`'s ``results`` (name -> result)."""
    out = EdgeTubes()
    steel = tables.material("steel_chs").name
    for name, (cl, pieces, solids, links, ends) in results.items():
        sec = sections[name]
        ids = (f"tube-{name}",) if len(pieces) == 1 else tuple(f"tube-{name}-{k}" for k in range(1, len(pieces) + 1))
        out.pieces[name] = (ids, tuple(pieces))
        out.centrelines[name] = cl
        for k, (pid, piece, solid) in enumerate(zip(ids, pieces, solids), 1):
            table = piece.bend_table(allowance="steel_chs")  # springback and elongation of the tubes' steel
            start = ends[0] if k == 1 else links[k - 2]
            end = ends[1] if k == len(pieces) else links[k - 1]
            out.tubes.append(Part(
                pid, "edge_tube", steel, solid, sec.name, piece.wire,
                {"cut_length_mm": table.cut_length_mm, "developed_length_mm": piece.length, "bends": piece.n_bends,
                 "clr_mm": piece.clr, "mass_kg": sec.mass_kg_per_m * piece.length / 1000.0,
                 "max_deviation_mm": cl.deviation.max if cl.deviation else float("nan")},
                tables.colour("edge_tube"),
                {"bend_table": table, "tube": name, "piece": k, "pieces": len(pieces), "centreline": piece,
                 "ends": tuple("coped onto tube-" + e if e not in ("cap", "splice") else e for e in (start, end))}))
        runs, run = [], [0]
        for k, link in enumerate(links):
            if link == "splice":
                run.append(k + 1)
            else:
                runs.append(run)
                run = [k + 1]
                out.joints.append(Joint(ids[k], f"tube-{link}", "weld", tuple(pieces[k].ips[-1])))
                out.joints.append(Joint(ids[k + 1], f"tube-{link}", "weld", tuple(pieces[k + 1].ips[0])))
        runs.append(run)
        for run in runs:
            if len(run) > 1:
                for sp in splice_pieces([pieces[i] for i in run], sec, [ids[i] for i in run]):
                    out.sleeves.append(sp.sleeve)
                    out.joints.extend(sp.joints)
        out.findings.extend(Finding.of("bend.min_angle", measured=b.angle_deg, parts=(f"tube-{name}",), location=b.ip,
                                       advice=f"bend {b.index} kept: merging it breaks the {b.why}")
                            for b in cl.small_bends)
        first, last = pieces[0].sample(), pieces[-1].sample()
        for end, kind, (p, q), pid in (("start", ends[0], (first[0], first[1]), ids[0]),
                                       ("end", ends[1], (last[-1], last[-2]), ids[-1])):
            if kind != "cap":
                out.joints.append(Joint(pid, f"tube-{kind}", "weld", tuple(p)))
                continue
            d = p - q
            out.caps.append(make_cap(sec, tuple(p), tuple(d / np.linalg.norm(d)), id=f"cap-{name}-{end}"))
            out.joints.append(Joint(f"cap-{name}-{end}", pid, "weld", tuple(p)))
    out.joints, out.findings = out.rename(out.joints, out.findings)
    return out
