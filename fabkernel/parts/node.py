"""Welded nodes: where a thinner edge tube crosses a thicker one, it is cut there and both its
ends are saddle-cut (coped) onto the thicker tube's outside, as a shop makes a crossing of two
members. :func:`fabkernel.curves.crossings.resolve_crossings` chooses the nodes and seats the
thin tube so that its section lands wholly on the thick one; this module makes the cut.

The cope is the thin piece minus a solid round bar of the thick tube's outside radius along the
stretch of its centreline near the node (:func:`node_rod`): what is left of the thin tube ends
exactly on the thick tube's surface, so the two share no steel and touch along the weld.
"""

from __future__ import annotations

import numpy as np

from fabkernel.errors import GeometryError

from . import checked_solid, piece_containing

__all__ = ["cope", "node_rod", "touch_window_mm"]


def touch_window_mm(thick, s_thick: float, thin, s_thin: float, reach: float) -> float:
    """How far (mm of arc, either way from ``s_thick``) the thick centreline comes within
    ``reach`` of the thin one's stretch around the node: the part of the thick tube the thin
    pieces' ends can touch. Measured on 2 mm samples of both centrelines."""
    from scipy.spatial import cKDTree

    K, T = thick.sample(), thin.sample()
    sk = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(K, axis=0), axis=1))]
    st = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(T, axis=0), axis=1))]
    near = np.abs(st - s_thin) < 20.0 * reach + 1000.0  # the thin tube's stretch around this node
    d = cKDTree(T[near]).query(K)[0] if near.any() else np.full(len(K), np.inf)
    # every place of the thick tube near the node that the thin stretch comes within reach of,
    # also past a stretch where it draws away for a while (a flat crossing)
    close = (d < reach + 1.0) & (np.abs(sk - s_thick) < 20.0 * reach + 1000.0)
    if not close.any():
        return reach
    return float(max(np.abs(sk[close] - s_thick).max(), reach))


def node_rod(centreline, radius: float):
    """A solid round bar of ``radius`` swept along ``centreline`` (a line-arc Centreline): the
    thick tube's outside, the tool a cope is cut with."""
    from build123d import Face, Plane, Shape, Wire
    from OCP.BRepOffsetAPI import BRepOffsetAPI_MakePipe
    from OCP.GeomFill import GeomFill_IsCorrectedFrenet

    wire = centreline.wire
    plane = Plane(origin=wire.position_at(0.0), z_dir=wire.tangent_at(0.0))
    face = Face(Wire.make_circle(radius, plane))
    mp = BRepOffsetAPI_MakePipe(wire.wrapped, face.wrapped, GeomFill_IsCorrectedFrenet, False)
    mp.Build()
    if not mp.IsDone():
        raise GeometryError(f"node: the {2 * radius:g} mm bar along the thick tube could not be swept")
    return checked_solid(Shape.cast(mp.Shape()), "node", "thick tube's outside")


def cope(solid, rods, probe, who: str):
    """``solid`` (a thin tube piece) with the ``rods`` (:func:`node_rod`) cut away; the piece
    that holds ``probe`` (a point on its axis away from the nodes) is kept. A GeometryError names
    ``who`` when nothing valid is left."""
    out = solid
    for r in rods:
        out = out.cut(r)
    piece = checked_solid(piece_containing(out, tuple(np.asarray(probe, float)), who, "coped tube"), who, "coped tube")
    # a fresh Solid of the same shape: a boolean's result keeps its history, which does not
    # pickle back from a worker
    return type(piece)(piece.wrapped)
