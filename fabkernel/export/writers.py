"""The writers: each turns a Build into files, reading the Build and nothing else.

A design declares which writers apply to it (``Design.writers``); :func:`write_outputs` runs
them into one output folder that replaces the old one only when every writer succeeded. The
IFC writer to come is a row of :data:`WRITERS` like these.

A writer that reads nothing of a Build but its parts' ids, families, materials, colours and
shapes (the STEP file, the rendered preview) is marked ``on_worker``: given the caller's
Workers, it runs on one of them while this process writes the rest. What it needs travels as
bare BRep shapes (about 0.2 s each way on the example), and nothing else of the Build does.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping

from ..errors import InputError
from ..model import Model, Part
from .atomic import atomic_dir
from .bender import write_bender_tables
from .bom import write_bom_csv, write_bom_json, write_bom_totals_csv, write_sheets_csv
from .preview import render_preview
from .step import part_topods, write_step

__all__ = ["WRITERS", "Writer", "write_outputs"]


@dataclass(frozen=True)
class Writer:
    """``write(build, folder, options) -> {key: path}``: the files it wrote, keyed for callers."""

    name: str
    what: str
    write: Callable[..., Mapping[str, Path]]
    #: it reads only what :func:`_shapes_only` carries, so it may run on a worker
    on_worker: bool = False


def _shapes_only(build) -> tuple:
    """What an ``on_worker`` writer reads of a Build, as it travels to a worker: the model's
    name, the ids of the solids checked, and per part with a shape its id, family, material,
    colour and shape (a build123d wrapper of the bare OCC shape, which pickles as BRep)."""
    rows = tuple((p.id, p.family, p.material, tuple(p.colour),
                  type(p.shape)(part_topods(p)) if hasattr(p.shape, "wrapped") else p.shape)
                 for p in build.model.parts if p.shape is not None)
    return build.model.name, frozenset(build.checked), rows


class _ShapesBuild:
    """A Build as an ``on_worker`` writer sees it: ``model`` (the parts' ids, families,
    materials, colours and shapes) and ``checked``."""

    def __init__(self, name: str, checked: frozenset, rows: tuple):
        self.model = Model(name, tuple(Part(i, f, m, shape, colour=c) for i, f, m, c, shape in rows))
        self.checked = checked


def _write_on_worker(job: tuple, context: tuple) -> dict[str, str]:
    name, folder, options = job
    return {k: str(v) for k, v in WRITERS[name].write(_ShapesBuild(*context), Path(folder), options).items()}


def _step(build, folder: Path, options) -> dict[str, Path]:
    unchecked = [p.id for p in build.model.solids if p.id not in build.checked]
    if unchecked:
        raise InputError(f"build of {build.model.name!r}: solids {', '.join(unchecked[:5])} were never checked; "
                         "make builds with fabkernel.designs.run")
    return {"step": write_step(build.model, folder / "model.step", check=False)}


def _bom(build, folder: Path, options) -> dict[str, Path]:
    from ..drawings.sheets import sheet_layout, sheet_summary

    layouts = sheet_layout(build, options.get("progress"), options.get("workers"), options.get("cache"))
    sheets = sheet_summary(layouts) if layouts else None
    out = {
        "bom_csv": write_bom_csv(build.model, folder / "bom.csv"),
        "bom_totals_csv": write_bom_totals_csv(build.model, folder / "bom_totals.csv"),
        "bom_json": write_bom_json(build.model, folder / "bom.json", build.findings, sheets),
    }
    if sheets:
        out["sheets_csv"] = write_sheets_csv(sheets, folder / "sheets.csv")
    return out


def _dxf(build, folder: Path, options) -> dict[str, Path]:
    from ..drawings.sheets import write_cut_sheets

    return write_cut_sheets(build, folder / "dxf", options.get("progress"), options.get("workers"), options.get("cache"))


def _bender(build, folder: Path, options) -> dict[str, Path]:
    if not any("bend_table" in p.fabrication for p in build.model):
        return {}
    write_bender_tables(build.model, folder / "bender")
    return {"bender": folder / "bender"}


def _coping(build, folder: Path, options) -> dict[str, Path]:
    from .roll import write_roll_tables

    if not any("roll_table" in p.fabrication for p in build.model):
        return {}
    write_roll_tables(build.model, folder / "coping")
    return {"coping": folder / "coping"}


def _bowl_plans(build, folder: Path, options) -> dict[str, Path]:
    from ..drawings.bowl_plan import draw_bowl_plan, draw_bowl_section

    return {"plan": draw_bowl_plan(build, folder / "plan.png"), "section": draw_bowl_section(build, folder / "section.png")}


def _plans(build, folder: Path, options) -> dict[str, Path]:
    from ..drawings.plan import draw_elevation, draw_plan

    return {"plan": draw_plan(build, folder / "plan.png"), "elevation": draw_elevation(build, folder / "elevation.png")}


#: part families that are ground, not structure: the preview is framed on the rest
GROUND_FAMILIES = frozenset({"protective_surface"})


def _preview(build, folder: Path, options) -> dict[str, Path]:
    frame = [p.id for p in build.model.parts if p.family not in GROUND_FAMILIES and p.shape is not None]
    return {"preview": render_preview(build.model, folder / "preview.png", size=options.get("size", (1600, 1000)),
                                      frame=frame or None)}


WRITERS: dict[str, Writer] = {w.name: w for w in (
    Writer("step", "model.step: one named, coloured solid per part", _step, on_worker=True),
    Writer("bom", "bom.csv, bom_totals.csv, bom.json (with the findings)", _bom),
    Writer("bender", "bender/: one LRA bend table per bent tube and a summary", _bender),
    Writer("preview", "preview.png: a rendered view of the model", _preview, on_worker=True),
    Writer("plan", "plan.png and elevation.png: path, steel, footings and the findings marked", _plans),
    Writer("coping", "coping/: one roll-bending table per coping piece and a summary", _coping),
    Writer("bowl_plan", "plan.png (the lip, the dent and thesis Fig. 150's distances) and section.png (frames dimensioned)",
           _bowl_plans),
    Writer("dxf", "dxf/: nested cut sheets (sheet-NN.dxf, .png) and one flat pattern per part (parts/<id>.dxf)", _dxf),
)}


def write_outputs(build, out_dir: str | os.PathLike, *, writers: Iterable[str] | None = None,
                  skip: Iterable[str] = (), **options) -> dict[str, Path]:
    """Run the build's writers (or ``writers``), less ``skip``, into ``out_dir``, replacing the
    folder as a whole only when every one succeeded. Returns the final path of every file,
    keyed as the writers key them. Options the writers read: ``progress`` (a callable taking a
    line), ``workers`` (fabkernel.parallel.Workers: the nester's seeds run on them), ``cache``
    (the BuildCache of the build: a layout of unchanged flat parts is kept), ``size`` (the
    preview's pixels)."""
    names = [n for n in (build.writers if writers is None else writers) if n not in set(skip)]
    unknown = [n for n in names if n not in WRITERS]
    if unknown:
        raise InputError(f"no writer {', '.join(map(repr, unknown))}; the writers are: {', '.join(WRITERS)}")
    out = Path(out_dir)
    written: dict[str, Path] = {}
    workers = options.get("workers")
    away = [n for n in names if WRITERS[n].on_worker] if workers is not None and workers.n > 1 else []
    with atomic_dir(out) as tmp:
        pending = None
        if away:  # sent first: the workers write them while this process writes the rest
            sent = {k: options[k] for k in ("size",) if k in options}
            pending = workers.map_async(_write_on_worker, [(n, str(tmp), sent) for n in away], context=_shapes_only(build))
        try:
            found = {n: WRITERS[n].write(build, tmp, options) for n in names if n not in away}
            if pending is not None:
                found.update(zip(away, pending.result()))
        except BaseException:
            if pending is not None:
                pending.cancel()
            raise
        for name in names:  # in the writers' order, wherever they ran
            for key, path in found[name].items():
                written[key] = out / Path(path).relative_to(tmp)
    return written
