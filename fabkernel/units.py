"""Units. fabkernel works in millimetres (lengths), seconds (time) and degrees (user-facing angles).

Z is up and the frame is right-handed, as in the C3D recordings used by the thesis.
"""

from __future__ import annotations

from types import MappingProxyType

#: millimetres per unit, for the length units a C3D ``POINT:UNITS`` parameter may carry.
LENGTH_UNITS_MM = MappingProxyType(
    {
        "mm": 1.0,
        "millimeter": 1.0,
        "millimetre": 1.0,
        "cm": 10.0,
        "centimeter": 10.0,
        "centimetre": 10.0,
        "m": 1000.0,
        "meter": 1000.0,
        "metre": 1000.0,
    }
)


def length_scale_to_mm(unit: str) -> float | None:
    """Factor that turns a length in ``unit`` into millimetres, or None for an unknown unit."""
    return LENGTH_UNITS_MM.get(unit.strip().lower())
