"""Layer 2: curves -- exact B-spline design curves (tolerance + minimum bend radius), rotary-draw
line-arc centrelines with bend tables, roll-bent biarc chains, clearance between curves.

The names other layers use are re-exported here and loaded on first use (the modules import
scipy and OCC, which a caller of the motion layer alone should not pay for).
"""

from __future__ import annotations

_LAZY = {
    "DesignCurve": "fit",
    "FitReport": "fit",
    "ForcedStretch": "fit",
    "Bend": "bending",
    "Centreline": "bending",
    "Deviation": "bending",
    "SmallBend": "bending",
    "centreline_from_ips": "bending",
    "line_arc_centreline": "bending",
    "measure_deviation": "bending",
    "merge_small_bends": "bending",
    "BendRow": "bend_table",
    "BendTable": "bend_table",
    "Arc": "biarc",
    "ArcChain": "biarc",
    "biarc_chain": "biarc",
    "Clash": "clearance",
    "find_clashes": "clearance",
    "find_clashes_by_pair": "clearance",
    "segment_distance": "clearance",
    "piece_at": "splitting",
    "rail_stations": "crossings",
    "splice_straight_mm": "splitting",
    "split_centreline": "splitting",
    "dist_to_polyline": "_linearc_geom",
    "design_points": "_linearc_geom",
}

__all__ = sorted(_LAZY)


def __getattr__(name):  # PEP 562: lazy re-exports
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"{__name__}.{mod}"), name)
