"""Bender tables for the tube shop: one LRA table (length, rotation, angle) per bent tube, with
its intersection points, and a summary of every tube with its cut length.

Read from the Model (``Part.fabrication["bend_table"]``), so the tables list exactly the tubes
that are in the STEP file and the BOM.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

from ..model import Model
from .atomic import atomic_open

_COLUMNS = ("bend", "length_mm", "rotation_deg", "angle_deg", "clr_mm", "arc_length_mm", "ip_x_mm", "ip_y_mm", "ip_z_mm")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def write_bender_tables(model: Model, folder: str | os.PathLike) -> list[Path]:
    """Write ``<part id>.csv`` per bent tube and ``bender_summary.csv`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    summary = []
    for part in model:
        table = part.fabrication.get("bend_table")
        if table is None:
            continue
        path = folder / f"{part.id}.csv"
        with atomic_open(path, "w", newline="") as fh:
            fh.write(f"# {part.id}: {part.section} {part.material}; CLR {table.clr_mm:g} mm; start at grip end; "
                     f"grip {table.grip_mm:g} mm, tail {table.tail_mm:g} mm allowances\n")
            w = csv.DictWriter(fh, fieldnames=_COLUMNS, extrasaction="ignore")
            w.writeheader()
            for row in table.as_rows():
                w.writerow({k: _fmt(row.get(k, "")) for k in _COLUMNS})
        written.append(path)
        summary.append({"id": part.id, "section": part.section or "", **{k: _fmt(v) for k, v in table.summary().items()}})
    if summary:
        path = folder / "bender_summary.csv"
        with atomic_open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(summary[0]))
            w.writeheader()
            w.writerows(summary)
        written.append(path)
    return written
