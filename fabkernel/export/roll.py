"""Roll-bending tables for the pipe roller: one table per coping piece (its arcs in order), and
a summary of every piece with its cut length.

Read from the Model (``Part.fabrication["roll_table"]`` and ``["chain"]``), so the tables list
exactly the pieces that are in the STEP file and the BOM. Each file says before its CSV header,
on ``#`` lines of the form ``# key: value``, what its numbers mean and where the piece lies in
the model: its start point and direction; from those and the rows alone the roller rebuilds the
piece (:func:`fabkernel.parts.coping.rebuild_axis` does).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

from ..model import Model
from .atomic import atomic_open

_COLUMNS = ("arc", "start_mm", "radius_mm", "angle_deg", "arc_length_mm", "turn")


#: decimals per column: angles to 1e-4 degrees, so that a piece replayed from its table stays
#: within a tenth of a millimetre of its axis over a stock length (1e-2 degrees drift 1 mm in 12 m)
_DECIMALS = {"angle_deg": 4}


def _fmt(v, key: str = "") -> str:
    if isinstance(v, float):
        return "straight" if v == float("inf") else f"{v:.{_DECIMALS.get(key, 2)}f}"
    return str(v)


def _vec(v) -> str:
    return ", ".join(f"{float(c):.6f}" for c in v)


def write_roll_tables(model: Model, folder: str | os.PathLike) -> list[Path]:
    """Write ``<part id>.csv`` per rolled piece and ``roll_summary.csv`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written, summary = [], []
    for part in model:
        rows = part.fabrication.get("roll_table")
        if rows is None:
            continue
        chain = part.fabrication["chain"]
        first = chain.arcs[0]
        path = folder / f"{part.id}.csv"
        with atomic_open(path, "w", newline="") as fh:
            for line in (
                f"{part.id}: {part.section or ''} {part.material}; {len(rows)} arcs rolled in a horizontal plane, "
                "one row per arc from the start end",
                "units: lengths mm, angles degrees; coordinates mm in the model's frame (Z up), as in model.step",
                f"start_mm: {_vec(first.start)}",
                f"direction: {_vec(first.tangent)}",
                "turn: left or right as seen from above, travelling from the start; start_mm in a row is its arc's "
                "start along the piece; radius_mm is the pipe's centreline radius",
                f"cut_length_mm: {chain.length:.2f} (the centreline; add the roller's own lead and tail and trim)",
            ):
                fh.write(f"# {line}\n")
            w = csv.DictWriter(fh, fieldnames=_COLUMNS, extrasaction="ignore")
            w.writeheader()
            for row in rows:
                w.writerow({k: _fmt(row[k], k) for k in _COLUMNS})
        written.append(path)
        summary.append({"id": part.id, "section": part.section or "", "arcs": len(rows),
                        "cut_length_mm": _fmt(chain.length), "min_radius_mm": _fmt(chain.min_radius),
                        "mass_kg": _fmt(float(part.quantities.get("mass_kg", 0.0)))})
    if summary:
        path = folder / "roll_summary.csv"
        with atomic_open(path, "w", newline="") as fh:
            fh.write("# one row per rolled piece; lengths mm; each piece's start and direction are in its table's header\n")
            w = csv.DictWriter(fh, fieldnames=list(summary[0]))
            w.writeheader()
            w.writerows(summary)
        written.append(path)
    return written
