"""Clearance between tubes: where two tubes' surfaces overlap (axes closer than the sum of the
radii), or one tube comes back onto itself. Each place is one Finding of rule ``tube.overlap``
with both tubes, the axes' distance against the sum of the radii, and the point."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from fabkernel.curves import find_clashes_by_pair
from fabkernel.findings import Finding

__all__ = ["tube_overlaps"]


def tube_overlaps(samples: Mapping[str, np.ndarray], radii: Mapping[str, float], *, prefix: str = "tube-",
                  nodes: Sequence[tuple[str, str, Sequence[float], float]] = ()) -> list[Finding]:
    """``samples``: tube name -> axis samples (mm); ``radii``: name -> outside radius. Closest
    places first (as :func:`fabkernel.curves.find_clashes` orders them). ``nodes``: (thin,
    thick, point, reach) of every welded node, where the thin tube's axis runs into the thick
    tube on purpose (its pieces are coped there): an overlap of that pair within ``reach`` of
    the point is the node, not a finding."""
    names = list(samples)
    r = np.array([radii[n] for n in names])
    out = []
    for c in find_clashes_by_pair([samples[n] for n in names], r[:, None] + r[None, :]):
        a, b = names[c.a], names[c.b]
        need = radii[a] + radii[b]
        if any({a, b} == {thin, thick} and min(np.linalg.norm(np.subtract(c.point_a, at)),
                                                np.linalg.norm(np.subtract(c.point_b, at))) < reach
               for thin, thick, at, reach in nodes):
            continue
        where = f"at s={c.s_a:.0f} and s={c.s_b:.0f} mm along it" if a == b else f"at s={c.s_a:.0f} mm on {a}, {c.s_b:.0f} mm on {b}"
        out.append(Finding.of("tube.overlap", measured=c.distance, limit=need,
                              parts=(prefix + a,) if a == b else (prefix + a, prefix + b), location=tuple(c.point_a),
                              advice=f"the tubes run through each other {where}; reroute one or weld them as a node"))
    return out
