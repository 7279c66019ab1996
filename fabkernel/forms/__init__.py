"""Layer 3: forms -- the positive space of a placed movement (thesis 3.1.2, 4.2.2).

Rails (marker curves as polylines measured by arc length), ruled surfaces between symmetric
markers, ladder grids between the rails of one body side, and loosely spaced supports.
"""

from .rails import Rail
from .ruled import ruled_surface
from .grids import Bar, Grid, Rope, grid_stations, ladder_grid, support_stations, supports

__all__ = ["Bar", "Grid", "Rail", "Rope", "grid_stations", "ladder_grid", "ruled_surface", "support_stations", "supports"]
