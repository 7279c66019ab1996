"""Bill of materials of a Model, as rows, CSV and JSON.

One row per Part, parts with no shape (rope) included. Columns: ``id, family, material,
section`` then the union of every part's quantity keys, sorted by name; a part without a key
has an empty cell (CSV) or no entry (JSON). Rows are sorted by family, then id (numbers in ids
compare as numbers: ``tube2`` before ``tube10``).

Precision follows the unit a key ends in: ``_mm`` 0.1, ``_deg`` 0.1, ``_kg`` 0.01, ``_m``,
``_m2``, ``_m3`` 0.001; other floats keep 6 significant digits, integers and text are kept.

Per-family totals (count, solids, total ``cut_length_mm``, total ``mass_kg``) are in the JSON
under ``"families"`` and ``"totals"``, and in a second CSV written by
:func:`write_bom_totals_csv` (one row per family and a last ``ALL`` row) so that the parts CSV
stays one table with one kind of row. A total is empty/None when no part of the family has
that quantity. The JSON's ``"solids"`` counts Parts whose shape is a Solid: the number of
solids :func:`fabkernel.export.step.write_step` writes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from pathlib import Path

from typing import Iterable

from ..errors import InputError
from ..findings import Finding, Severity, by_rule
from ..model import Model, Part
from .atomic import write_text_atomic

__all__ = [
    "BASE_COLUMNS",
    "TOTAL_COLUMNS",
    "bom_columns",
    "bom_rows",
    "bom_totals",
    "bom_json",
    "format_quantity",
    "write_bom_csv",
    "write_bom_json",
    "write_bom_totals_csv",
]

BASE_COLUMNS = ("id", "family", "material", "section")
TOTAL_COLUMNS = ("family", "count", "solids", "cut_length_mm", "mass_kg")

# unit suffix -> decimals
_DECIMALS = (("_mm", 1), ("_deg", 1), ("_kg", 2), ("_m2", 3), ("_m3", 3), ("_m", 3))


def _decimals(key: str) -> int | None:
    for suffix, places in _DECIMALS:
        if key.endswith(suffix):
            return places
    return None


def _natural(text: str):
    return tuple((0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", text) if t)


def _sort_key(part: Part):
    return (_natural(part.family), part.family, _natural(part.id), part.id)


def _round(key: str, value):
    """The value as the BOM lists it: a rounded float, an int or a string."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"BOM quantity {key!r} is {value}; give a finite number")
        places = _decimals(key)
        if places is not None:
            r = round(value, places)
        elif value == 0:
            r = 0.0
        else:
            r = float(f"{value:.6g}")
        return r + 0.0  # no -0.0
    try:  # numpy scalars and friends
        return _round(key, value.item())
    except AttributeError:
        return str(value)


def format_quantity(key: str, value) -> str:
    """A quantity as text for the CSV (fixed decimals for keys with a known unit)."""
    value = _round(key, value)
    if value is None:
        return ""
    if isinstance(value, float):
        places = _decimals(key)
        if places is not None:
            return f"{value:.{places}f}"
        return f"{value:.6g}"
    return str(value)


def _part_row(part: Part) -> dict:
    row = {"id": part.id, "family": part.family, "material": part.material, "section": part.section}
    for key, value in part.quantities.items():
        if key in BASE_COLUMNS:
            raise InputError(f"part {part.id}: quantity key {key!r} clashes with a BOM column; rename the quantity")
        row[key] = _round(key, value)
    return row


def bom_rows(model: Model) -> list[dict]:
    """One dict per Part (sorted by family then id), numbers rounded as the BOM lists them."""
    return [_part_row(p) for p in sorted(model.parts, key=_sort_key)]


def bom_columns(rows: list[dict]) -> list[str]:
    keys = {k for row in rows for k in row} - set(BASE_COLUMNS)
    return list(BASE_COLUMNS) + sorted(keys)


def _number(part: Part, key: str) -> float | None:
    value = part.quantities.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or isinstance(value, str):
        raise InputError(f"part {part.id}: quantity {key!r} is {value!r}; it must be a number for the BOM totals")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"part {part.id}: quantity {key!r} is {value}; give a finite number")
    return value


def _totals(parts, family: str) -> dict:
    lengths = [v for v in (_number(p, "cut_length_mm") for p in parts) if v is not None]
    masses = [v for v in (_number(p, "mass_kg") for p in parts) if v is not None]
    return {
        "family": family,
        "count": len(parts),
        "solids": sum(1 for p in parts if p.is_solid),
        "cut_length_mm": _round("cut_length_mm", math.fsum(lengths)) if lengths else None,
        "mass_kg": _round("mass_kg", math.fsum(masses)) if masses else None,
    }


def bom_totals(model: Model) -> tuple[list[dict], dict]:
    """Per-family totals (in BOM row order) and the grand total (``family`` = ``"ALL"``)."""
    parts = sorted(model.parts, key=_sort_key)
    families = list(dict.fromkeys(p.family for p in parts))
    per_family = [_totals([p for p in parts if p.family == f], f) for f in families]
    return per_family, _totals(parts, "ALL")


def bom_json(model: Model, findings: Iterable[Finding] = (), sheets: dict | None = None) -> dict:
    """The BOM as one JSON-ready dict; ``findings`` are listed as objects, grouped by rule;
    ``sheets`` (:func:`fabkernel.drawings.sheets.sheet_summary`) the cut sheets, if any."""
    rows = bom_rows(model)
    families, total = bom_totals(model)
    listed = [f.as_dict() for group in by_rule(findings).values() for f in group]
    return {
        "model": model.name,
        "meta": {str(k): _round(str(k), v) for k, v in model.meta.items()},
        "parts": len(rows),
        "solids": len(model.solids),
        "columns": bom_columns(rows),
        "rows": [{k: v for k, v in row.items() if v is not None} for row in rows],
        "families": families,
        "totals": total,
        "findings": listed,
        "finding_counts": {s.value: sum(1 for f in listed if f["severity"] == s.value) for s in Severity},
        **({"sheets": sheets} if sheets else {}),
    }


def write_bom_json(model: Model, path: str | os.PathLike, findings: Iterable[Finding] = (), sheets: dict | None = None) -> Path:
    text = json.dumps(bom_json(model, findings, sheets), indent=2, ensure_ascii=False, allow_nan=False)
    return write_text_atomic(path, text + "\n")


def _csv_text(columns, rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(format_quantity(c, row.get(c)) for c in columns)
    return buf.getvalue()


def write_bom_csv(model: Model, path: str | os.PathLike) -> Path:
    """The parts table: a header and one line per Part. Totals: :func:`write_bom_totals_csv`."""
    rows = bom_rows(model)
    return write_text_atomic(path, _csv_text(bom_columns(rows), rows), newline="")


def write_bom_totals_csv(model: Model, path: str | os.PathLike) -> Path:
    """Per-family totals, one line per family and a last ``ALL`` line."""
    families, total = bom_totals(model)
    return write_text_atomic(path, _csv_text(TOTAL_COLUMNS, families + [total]), newline="")


SHEET_COLUMNS = ("sheet", "material", "parts", "parts_area_m2", "utilisation", "cut_length_mm", "pierces")


def write_sheets_csv(sheets: dict, path: str | os.PathLike) -> Path:
    """One line per cut sheet: what a laser shop quotes by."""
    rows = [{**r, "parts": " ".join(r["parts"])} for r in sheets["sheets"]]
    return write_text_atomic(path, _csv_text(SHEET_COLUMNS, rows), newline="")
