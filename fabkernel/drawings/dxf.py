"""Cut sheets for the laser cutter: DXF R2010 in millimetres, one file per sheet and one per part.

Layers (each its own colour):

- ``CUT_OUTER`` the parts' outlines, each one closed LWPOLYLINE, counter-clockwise
- ``CUT_INNER`` inner cuts, closed LWPOLYLINEs, clockwise
- ``DRILL``     holes as CIRCLEs
- ``ENGRAVE``   part ids as single-line TEXT, and bend lines (where a panel is thermoformed)
- ``SHEET``     the sheet's border: not cut

Arcs are bulges of the LWPOLYLINEs; no SPLINE or ELLIPSE is written (laser software drops or
re-approximates them). ``$INSUNITS`` = 4 (mm) and ``$MEASUREMENT`` = 1 (metric) are set:
ezdxf's defaults are not millimetres.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..errors import InputError
from .flat import Contour, FlatPart

__all__ = ["LAYERS", "part_document", "sheet_document", "write_dxf"]

#: layer -> AutoCAD colour index
LAYERS = {"CUT_OUTER": 1, "CUT_INNER": 5, "DRILL": 3, "ENGRAVE": 6, "SHEET": 8}


def _document():
    import ezdxf
    from ezdxf import units

    doc = ezdxf.new("R2010", setup=False)
    doc.units = units.MM
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour)
    return doc


def _contour(msp, c: Contour, layer: str) -> None:
    pts = [(float(x), float(y), 0.0, 0.0, float(b)) for (x, y), b in zip(c.points, c.bulges)]
    msp.add_lwpolyline(pts, format="xyseb", close=True, dxfattribs={"layer": layer})


def _part(msp, p: FlatPart) -> None:
    outline = p.outline if p.outline.area > 0 else p.outline.reversed()
    _contour(msp, outline, "CUT_OUTER")
    for c in p.cuts:
        _contour(msp, c if c.area < 0 else c.reversed(), "CUT_INNER")
    for x, y, d in p.holes:
        msp.add_circle((x, y), d / 2.0, dxfattribs={"layer": "DRILL"})
    for a, b in p.bend_lines:
        msp.add_line(a, b, dxfattribs={"layer": "ENGRAVE"})
    if p.text:
        from ezdxf.enums import TextEntityAlignment

        t = msp.add_text(p.text, height=p.text_height, rotation=p.text_angle_deg, dxfattribs={"layer": "ENGRAVE"})
        t.set_placement(p.text_at, align=TextEntityAlignment.MIDDLE_CENTER)


def part_document(p: FlatPart):
    """One flat part in its own frame."""
    doc = _document()
    _part(doc.modelspace(), p)
    return doc


def sheet_document(parts: Sequence[FlatPart], size: tuple[float, float]):
    """One sheet of ``size`` (width along x, length along y) with its placed parts."""
    doc = _document()
    msp = doc.modelspace()
    w, h = size
    msp.add_lwpolyline([(0, 0), (w, 0), (w, h), (0, h)], close=True, dxfattribs={"layer": "SHEET"})
    for p in parts:
        _part(msp, p)
    return doc


def write_dxf(doc, path: Path) -> Path:
    """``doc`` written atomically to ``path``."""
    from ..export.atomic import atomic_path

    path = Path(path)
    if path.suffix.lower() != ".dxf":
        raise InputError(f"{path}: a cut sheet is written as .dxf")
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    return path
