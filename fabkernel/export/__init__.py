"""Outputs derived from a Model: STEP, bill of materials (CSV, JSON) and a PNG preview.

Every writer is atomic (temp file beside the target, renamed into place on success), and
:func:`write_all` writes a whole output folder the same way: into a temp folder beside it that
replaces it only when every file succeeded.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..model import Model
from .atomic import atomic_dir, atomic_open, atomic_path, write_bytes_atomic, write_text_atomic
from .bom import (
    bom_columns,
    bom_json,
    bom_rows,
    bom_totals,
    format_quantity,
    write_bom_csv,
    write_bom_json,
    write_bom_totals_csv,
)
from .preview import render_preview, vtk_available
from .step import count_solids, read_step, step_length_units, to_assembly, write_step

from .bender import write_bender_tables  # noqa: E402

__all__ = [
    "write_bender_tables",
    "atomic_dir",
    "atomic_open",
    "atomic_path",
    "write_bytes_atomic",
    "write_text_atomic",
    "bom_columns",
    "bom_json",
    "bom_rows",
    "bom_totals",
    "format_quantity",
    "write_bom_csv",
    "write_bom_json",
    "write_bom_totals_csv",
    "render_preview",
    "vtk_available",
    "count_solids",
    "read_step",
    "step_length_units",
    "to_assembly",
    "write_step",
    "write_all",
]


def write_all(
    model: Model,
    out_dir: str | os.PathLike,
    *,
    preview: bool = True,
    size=(1600, 1000),
    bender: bool = True,
) -> dict[str, Path]:
    """Write ``model.step``, ``bom.csv``, ``bom_totals.csv``, ``bom.json`` (and ``preview.png``)
    into ``out_dir``, replacing the folder as a whole only if every file was written.

    Returns the final path of each file, keyed ``step``, ``bom_csv``, ``bom_totals_csv``,
    ``bom_json``, ``preview`` and, when the model has bent tubes, ``bender`` (a folder of
    one LRA table per tube plus ``bender_summary.csv``).
    """
    out = Path(out_dir)
    names = {
        "step": "model.step",
        "bom_csv": "bom.csv",
        "bom_totals_csv": "bom_totals.csv",
        "bom_json": "bom.json",
    }
    if preview:
        names["preview"] = "preview.png"
    with atomic_dir(out) as tmp:
        write_step(model, tmp / names["step"])
        write_bom_csv(model, tmp / names["bom_csv"])
        write_bom_totals_csv(model, tmp / names["bom_totals_csv"])
        write_bom_json(model, tmp / names["bom_json"])
        if bender and any("bend_table" in p.fabrication for p in model):
            write_bender_tables(model, tmp / "bender")
            names["bender"] = "bender"
        if preview:
            render_preview(model, tmp / names["preview"], size=size)
    return {key: out / name for key, name in names.items()}
