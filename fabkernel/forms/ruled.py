"""Ruled surfaces between two curves: the surfaces of the symmetric limbs (thesis 3.1.2,
4.2.3) that later become the climbing panels."""

from __future__ import annotations

from ..errors import GeometryError


def ruled_surface(curve_a, curve_b, *, name: str = "surface"):
    """The ruled face joining two build123d Edges (or two Wires of as many edges), point by
    point along their normalised parameters. Raises GeometryError if OCC cannot make it."""
    from build123d import Face

    from ..model import shape_is_valid

    try:
        face = Face.make_surface_from_curves(curve_a, curve_b)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise GeometryError(f"ruled surface {name}: OpenCascade could not join the curves ({exc})") from None
    if not shape_is_valid(face):
        raise GeometryError(f"ruled surface {name}: the surface is not valid; simplify the curves (larger tol)")
    return face
