"""Bend tables of rotary-draw centrelines: LRA (length, rotation, angle) and cut length.

Made by :meth:`fabkernel.curves.bending.Centreline.bend_table`; :meth:`BendTable.to_ips` turns
the LRA values back into IP coordinates (XYZ -> LRA -> XYZ round-trips to 1e-6 mm).
:meth:`BendTable.as_rows` is the CSV-friendly form the export layer writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BendRow:
    """One row of a bend table: straight before bend ``bend`` (LRA) and its IP."""

    bend: int
    length_mm: float
    rotation_deg: float
    angle_deg: float
    radius_mm: float
    arc_length_mm: float
    ip_x: float
    ip_y: float
    ip_z: float

    def as_dict(self) -> dict:
        return {
            "bend": self.bend,
            "length_mm": self.length_mm,
            "rotation_deg": self.rotation_deg,
            "angle_deg": self.angle_deg,
            "clr_mm": self.radius_mm,
            "arc_length_mm": self.arc_length_mm,
            "ip_x_mm": self.ip_x,
            "ip_y_mm": self.ip_y,
            "ip_z_mm": self.ip_z,
        }


@dataclass(frozen=True)
class BendTable:
    """LRA bend table of a centreline with a shop's allowances.

    ``rows`` has one :class:`BendRow` per bend; ``tail_length_mm`` is the straight after the
    last bend. ``cut_length_mm`` = grip + all straights + all arc lengths + tail allowance.
    ``start``, ``direction`` and ``first_normal`` place the part in space (for :meth:`to_ips`).

    Conventions: ``length_mm`` is the straight between the previous bend's end (or the start)
    and this bend's start; ``angle_deg`` the bend angle (0-180, how far the direction turns);
    ``rotation_deg`` the signed turn of the bend plane about the incoming straight, right-hand
    about the feed direction, from the previous bend's plane (bend plane normal =
    incoming x outgoing direction). The first bend's rotation is 0 by definition; its plane is
    ``first_normal``. Springback and elongation allowances are not applied.
    """

    rows: tuple[BendRow, ...]
    tail_length_mm: float
    clr_mm: float
    grip_mm: float
    tail_mm: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    direction: tuple[float, float, float]
    first_normal: tuple[float, float, float]

    @property
    def developed_length_mm(self) -> float:
        """Centreline length: straights plus arcs."""
        return sum(r.length_mm + r.arc_length_mm for r in self.rows) + self.tail_length_mm

    @property
    def cut_length_mm(self) -> float:
        """Length of tube to cut from stock: developed length plus grip and tail allowances."""
        return self.grip_mm + self.developed_length_mm + self.tail_mm

    def as_rows(self) -> list[dict]:
        """CSV-friendly rows: one per bend, then a final row for the last straight and totals."""
        out = [r.as_dict() for r in self.rows]
        out.append(
            {
                "bend": "end",
                "length_mm": self.tail_length_mm,
                "rotation_deg": "",
                "angle_deg": "",
                "clr_mm": self.clr_mm,
                "arc_length_mm": "",
                "ip_x_mm": self.end[0],
                "ip_y_mm": self.end[1],
                "ip_z_mm": self.end[2],
            }
        )
        return out

    def summary(self) -> dict:
        return {
            "bends": len(self.rows),
            "clr_mm": self.clr_mm,
            "developed_length_mm": self.developed_length_mm,
            "grip_mm": self.grip_mm,
            "tail_mm": self.tail_mm,
            "cut_length_mm": self.cut_length_mm,
        }

    def to_ips(self) -> np.ndarray:
        """Rebuild the polyline [start, IP1, ..., IPn, end] from the LRA values."""
        p = np.asarray(self.start, float)
        d = np.asarray(self.direction, float)
        n = np.asarray(self.first_normal, float)
        r = self.clr_mm
        pts = [p.copy()]
        t_prev = 0.0
        for row in self.rows:
            n = _rotate(n, d, math.radians(row.rotation_deg))
            th = math.radians(row.angle_deg)
            t = r * math.tan(th / 2.0)
            p = p + (t_prev + row.length_mm + t) * d
            pts.append(p.copy())
            d = _rotate(d, n, th)
            t_prev = t
        p = p + (t_prev + self.tail_length_mm) * d
        pts.append(p)
        return np.asarray(pts)


def _rotate(v: np.ndarray, axis: np.ndarray, ang: float) -> np.ndarray:
    """Rodrigues rotation of v about unit axis by ang (right hand)."""
    k = axis / np.linalg.norm(axis)
    return v * math.cos(ang) + np.cross(k, v) * math.sin(ang) + k * np.dot(k, v) * (1 - math.cos(ang))


__all__ = ["BendRow", "BendTable"]
