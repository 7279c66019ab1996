"""The edge tubes as the parts and details that land on them need them: a spatial index.

Bars, footings and (later) panels and battens all ask the same two questions of the tubes
they meet: where is a tube's axis near this point, and what is the solid of the tube there.
:class:`TubeIndex` answers both from the bent centrelines: dense axis samples (with a search
tree made on demand) and short pieces of the tubes' solid envelopes around a point. A boolean
with a few edges of rod is a hundred times faster than with the whole bent tube, and the cut
surface is the same (a bar only touches its tube where it runs inside it, a ring only inside
its sphere). An index pickles, so it can be sent to worker processes as a map's context; the
pieces it makes there are kept per worker.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from fabkernel import tables

__all__ = ["TubeIndex"]


class TubeIndex:
    """``centrelines``: name -> bent Centreline; ``sections``: name -> its CHS."""

    def __init__(self, centrelines: Mapping[str, object], sections: Mapping[str, tables.CHS]):
        self.sections = dict(sections)
        self.axes = {name: cl.sample() for name, cl in centrelines.items()}
        self.edges = {name: cl.edges() for name, cl in centrelines.items()}
        self.samples = {
            name: [np.array([tuple(e.position_at(t)) for t in np.linspace(0.0, 1.0, 9)]) for e in edges]
            for name, edges in self.edges.items()
        }
        # what a piece's solid depends on: the centreline's bend points and die, and the OD
        self.geometry = {name: (cl.digest, self.sections[name].od) for name, cl in centrelines.items()}
        self.cache: dict[tuple[str, int, int], object] = {}
        self.trees: dict[str, cKDTree] = {}

    @property
    def radii(self) -> dict[str, float]:
        return {name: sec.radius for name, sec in self.sections.items()}

    def axis_tree(self, name: str) -> cKDTree:
        """A search tree of tube ``name``'s axis samples (made once)."""
        if name not in self.trees:
            self.trees[name] = cKDTree(self.axes[name])
        return self.trees[name]

    def tangent(self, name: str, p) -> np.ndarray:
        """The unit direction of tube ``name``'s axis at its sample nearest ``p``."""
        rail = self.axes[name]
        _, i = self.axis_tree(name).query(np.asarray(p, float))
        a, b = rail[max(i - 1, 0)], rail[min(i + 1, len(rail) - 1)]
        return (b - a) / np.linalg.norm(b - a)

    def near(self, p, reach: float) -> list[str]:
        """The tubes whose axis comes within ``reach`` of ``p``."""
        p = np.asarray(p, float)
        return [n for n, pts in self.axes.items() if np.linalg.norm(pts - p, axis=1).min() <= reach]

    def piece(self, name: str, p, reach: float = 0.0, neighbours: int = 1) -> tuple[str, int, int]:
        """(tube, first edge, last edge + 1) of the piece around point ``p``: the nearest edge of
        its centreline and ``neighbours`` on each side, and more until both ends lie at least
        ``reach`` from ``p``."""
        p = np.asarray(p, float)
        smp = self.samples[name]
        d = [float(np.linalg.norm(x - p, axis=1).min()) for x in smp]
        k = int(np.argmin(d))
        lo, hi = max(k - neighbours, 0), min(k + 1 + neighbours, len(smp))
        while lo > 0 and np.linalg.norm(smp[lo][0] - p) < reach:
            lo -= 1
        while hi < len(smp) and np.linalg.norm(smp[hi - 1][-1] - p) < reach:
            hi += 1
        return name, lo, hi

    def key(self, piece: tuple[str, int, int]) -> tuple:
        """A key that changes whenever the piece's solid would."""
        return piece + self.geometry[piece[0]]

    def envelope(self, piece: tuple[str, int, int]) -> object:
        """The solid envelope of a :meth:`piece` (made once per piece)."""
        from build123d import Wire

        from .tube import sweep_envelope

        if piece not in self.cache:
            name, lo, hi = piece
            self.cache[piece] = sweep_envelope(Wire(self.edges[name][lo:hi]), self.sections[name].od, name=f"tube-{name}")
        return self.cache[piece]

    def near_envelope(self, name: str, p, reach: float = 0.0, neighbours: int = 1) -> object:
        """The solid envelope of the piece of tube ``name`` around ``p`` (see :meth:`piece`)."""
        return self.envelope(self.piece(name, p, reach, neighbours))
