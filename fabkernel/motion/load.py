"""C3D file -> Motion: units to mm, missing samples masked, labels normalised, virtual
markers purged, design markers required."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from ..errors import C3DError, LabelError, UnitsError
from ..tolerances import MISSING_ORIGIN_MM
from ..units import LENGTH_UNITS_MM, length_scale_to_mm
from .c3d import read_c3d
from .labels import normalise
from .motion import Motion, Source
from .vocabulary import DESIGN_MARKERS

_MAPPING_HINT = (
    "pass a label mapping, e.g. labels={'RAW_NAME': 'LHEE'} in Python, "
    "--label RAW_NAME=LHEE on the command line"
)


def missing_mask(positions: np.ndarray, residuals: np.ndarray | None = None) -> np.ndarray:
    """frames x markers, True where a sample is missing: NaN/inf, all three coordinates at
    the origin (how Vicon writes a lost marker), or a negative residual."""
    missing = ~np.isfinite(positions).all(axis=-1)
    with np.errstate(invalid="ignore"):
        missing |= (np.abs(positions) <= MISSING_ORIGIN_MM).all(axis=-1)
    if residuals is not None:
        missing |= residuals < 0
    return missing


def load(
    path: str | Path,
    *,
    labels: Mapping[str, str] | None = None,
    require: Iterable[str] = DESIGN_MARKERS,
    isolate: bool = True,
) -> Motion:
    """Read a C3D recording into a Motion (mm, labels of the vocabulary).

    ``labels`` maps raw labels (with or without subject prefix) to vocabulary labels, or to
    ``''`` to drop a point. ``require`` lists the markers that must be present; by default
    the 14 design markers. Raises a :class:`~fabkernel.errors.C3DError` subclass naming the
    file and the problem.
    """
    path = Path(path)
    raw = read_c3d(path, isolate=isolate)
    scale = length_scale_to_mm(raw.units)
    if scale is None:
        raise UnitsError(
            path,
            f"point units {raw.units!r} are not a length unit fabkernel knows "
            f"(accepted: {', '.join(sorted(LENGTH_UNITS_MM))}); fix POINT:UNITS in the file",
        )
    try:
        lmap = normalise(raw.labels, raw.label_prefixes, labels)
    except ValueError as exc:
        raise LabelError(path, str(exc)) from None

    keep = [i for i, k in enumerate(lmap.kept) if k is not None]
    kept_labels = tuple(lmap.kept[i] for i in keep)
    pos = np.asarray(raw.positions, dtype=float)[:, keep, :]
    res = np.asarray(raw.residuals, dtype=float)[:, keep] if raw.residuals is not None else None
    missing = missing_mask(pos, res)
    pos = pos * scale
    pos[missing] = np.nan

    required = tuple(require)
    absent = [m for m in required if m not in kept_labels]
    if absent and len(absent) == len(required):
        raise LabelError(
            path,
            f"none of the design markers {', '.join(required)} is among its labels "
            f"({', '.join(raw.labels[:8])}{', ...' if len(raw.labels) > 8 else ''}); {_MAPPING_HINT}",
        )
    if absent:
        raise LabelError(path, f"design markers {', '.join(absent)} are missing; {_MAPPING_HINT}")
    if missing.all():
        raise C3DError(path, "no marker has a single valid sample (every point is missing or NaN)")
    empty = [kept_labels[j] for j in range(len(kept_labels)) if missing[:, j].all()]
    empty_required = [m for m in required if m in empty]
    if empty_required:
        raise C3DError(
            path, f"design markers {', '.join(empty_required)} have no valid sample in any frame"
        )

    return Motion(
        rate_hz=float(raw.rate_hz),
        labels=kept_labels,
        positions=pos,
        valid=~missing,
        source=Source(
            path=path,
            raw_labels=tuple(raw.labels),
            purged=lmap.purged,
            units=raw.units,
            history=(f"read {path.name}" + (f", {raw.units} -> mm" if scale != 1.0 else ""),),
        ),
        flagged=lmap.flagged,
        start_frame=0,
    )
