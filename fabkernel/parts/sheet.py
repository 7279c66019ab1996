"""The stock sheet flat parts are cut from, and how they may be laid on it: one value, read as
the project's ``[sheets]`` section and handed as it is to the nester (:mod:`fabkernel.drawings.nest`)
and to the panels, which are split to fit it.

A sheet lies with its length along x and its width along y, from the origin. Lengths mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["SheetRules"]


@dataclass(frozen=True)
class SheetRules:
    #: the laser cutter's sheet (thesis 4.2.4: 1.5 m x 3 m)
    width_mm: float = 1500.0
    length_mm: float = 3000.0
    #: kept clear along the sheet's edges
    margin_mm: float = 10.0
    #: clear between two parts on a sheet
    spacing_mm: float = 5.0
    #: parts may turn on the sheet in steps of this
    rotation_step_deg: float = 90.0
    #: the nester's search for each sheet: how many orders of the remaining parts it lays there
    #: and compares; a count, not a time, so the same parts give the same sheets on any machine
    search_iterations: int = 30
    #: a cap on the whole nesting; a search stopped by it keeps its best layout so far, which can
    #: then differ between machines (the layout says so)
    time_limit_s: float = 120.0
    #: the search's first random seed (the whole search is made from it and the seeds after it)
    seed: int = 1

    def problems(self) -> list[str]:
        """What makes these rules unusable, one sentence each (empty when they are fine)."""
        out = []
        for name in ("width_mm", "length_mm", "spacing_mm", "rotation_step_deg", "time_limit_s", "search_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                out.append(f"{name} = {v!r} must be a positive number")
        if not (isinstance(self.margin_mm, (int, float)) and math.isfinite(self.margin_mm) and self.margin_mm >= 0):
            out.append(f"margin_mm = {self.margin_mm!r} must be zero or more")
        elif not out and 2 * self.margin_mm >= min(self.width_mm, self.length_mm):
            out.append(f"margin_mm = {self.margin_mm:g} leaves nothing of a {self.length_mm:g} x {self.width_mm:g} mm sheet")
        if not out:
            steps = 360.0 / self.rotation_step_deg
            if abs(steps - round(steps)) > 1e-9:
                out.append(f"rotation_step_deg = {self.rotation_step_deg:g} must divide 360")
        return out

    def check(self) -> "SheetRules":
        """These rules, or InputError naming the first problem."""
        p = self.problems()
        if p:
            raise InputError(f"sheets: {p[0]}")
        return self

    @property
    def usable(self) -> tuple[float, float]:
        """(length, width) inside the margin."""
        return self.length_mm - 2 * self.margin_mm, self.width_mm - 2 * self.margin_mm

    @property
    def angles(self) -> list[float]:
        n = int(round(360.0 / self.rotation_step_deg))
        return [k * 360.0 / n for k in range(n)]
