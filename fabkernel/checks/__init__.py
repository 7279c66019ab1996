"""Layer 5: checks -- rules the built parts are held to, each giving Findings.

``clearance``: edge tubes that come closer than the sum of their radii (steel through steel).
``structure``: the load path of every part to the ground, stock lengths, ground clearance.
``bowl``: the skate bowl's EN 14974 checks (flat, free fall, coping, deck edge, transition radius).
The rules' limits and sources are rows of ``tables/rules.csv``.
"""

from .clearance import tube_overlaps
from .structure import ground_clearance, load_path, stock_lengths

__all__ = ["ground_clearance", "load_path", "stock_lengths", "tube_overlaps"]
