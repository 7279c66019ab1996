"""Layer 3: forms -- the positive and negative space of a placed movement (thesis 3.1.2,
3.1.3, 4.2.2, 4.3.2).

Rails (marker curves as polylines measured by arc length), ruled surfaces between symmetric
markers, ladder grids between the rails of one body side, and loosely spaced supports; the
surface by repulsion under the movement and the lip it is sliced at.
"""

from .rails import Rail
from .ruled import ruled_surface
from .grids import Bar, Grid, Rope, grid_stations, ladder_grid, support_stations, supports
from .repulsion import Loop, Repulsion, RepulsionGrid, lip_curve, lip_loops, repulsion_grid, surface_face

__all__ = ["Bar", "Grid", "Loop", "Rail", "Repulsion", "RepulsionGrid", "Rope", "grid_stations", "ladder_grid",
           "lip_curve", "lip_loops", "repulsion_grid", "ruled_surface", "support_stations", "supports", "surface_face"]
