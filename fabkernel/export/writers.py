"""The writers: each turns a Build into files, reading the Build and nothing else.

A design declares which writers apply to it (``Design.writers``); :func:`write_outputs` runs
them into one output folder that replaces the old one only when every writer succeeded. The
IFC writer to come is a row of :data:`WRITERS` like these.

A writer that reads nothing of a Build but its parts' ids, families, materials, colours and
shapes (the STEP file, the rendered preview) is marked ``on_worker``: given the caller's
Workers, it runs on one of them while this process writes the rest. What it needs travels as
bare BRep shapes (about 0.2 s each way on the example), and nothing else of the Build does.
Those writers' files are also kept from one write to the next: given the BuildCache, a write
into the folder of the last one links their files from it when every part's shape is the
very object they were written from and the files are as written (a rebuild that changed no
part does not write its STEP file again).
"""

from __future__ import annotations

import os
import shutil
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
    (the BuildCache of the build: a layout of unchanged flat parts is kept, and so are the STEP
    file and the preview of the last write into ``out_dir`` when no part changed), ``size``
    (the preview's pixels)."""
    names = [n for n in (build.writers if writers is None else writers) if n not in set(skip)]
    unknown = [n for n in names if n not in WRITERS]
    if unknown:
        raise InputError(f"no writer {', '.join(map(repr, unknown))}; the writers are: {', '.join(WRITERS)}")
    out = Path(out_dir)
    written: dict[str, Path] = {}
    workers = options.get("workers")
    cache = options.get("cache")
    with atomic_dir(out) as tmp:
        # a writer that reads only the parts' shapes finds its files of the last write into
        # this folder still right when every shape is the one it wrote (a rebuild that moved
        # no part): they are linked into the new folder, not written again
        kept = {n: f for n in names if WRITERS[n].on_worker
                for f in [_kept_files(cache, n, build, options, out, tmp)] if f is not None}
        away = [n for n in names if WRITERS[n].on_worker and n not in kept] \
            if workers is not None and workers.n > 1 else []
        pending = None
        if away:  # sent first: the workers write them while this process writes the rest
            sent = {k: options[k] for k in ("size",) if k in options}
            pending = workers.map_async(_write_on_worker, [(n, str(tmp), sent) for n in away], context=_shapes_only(build))
        try:
            found = dict(kept)
            found.update({n: WRITERS[n].write(build, tmp, options) for n in names if n not in away and n not in kept})
            if pending is not None:
                found.update(zip(away, pending.result()))
            for n in names:
                if WRITERS[n].on_worker and n not in kept:
                    _remember(cache, n, build, options, out, tmp, found[n])
        except BaseException:
            if pending is not None:
                pending.cancel()
            raise
        for name in names:  # in the writers' order, wherever they ran
            for key, path in found[name].items():
                written[key] = out / Path(path).relative_to(tmp)
    return written


def _shapes_key(name: str, build, options) -> tuple[tuple, tuple]:
    """What an ``on_worker`` writer's files depend on (:func:`_shapes_only`), as (values
    compared by equality, the shapes, compared by identity: a rebuild keeps the very shape
    object of every part it did not make again)."""
    parts = [p for p in build.model.parts if p.shape is not None]
    values = (name, build.model.name, frozenset(build.checked),
              tuple((p.id, p.family, p.material, tuple(p.colour)) for p in parts),
              options.get("size") if name == "preview" else None)
    return values, tuple(p.shape for p in parts)


def _stamp(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns


def _remember(cache, name: str, build, options, out: Path, tmp: Path, files: Mapping[str, Path]) -> None:
    """Keep in the BuildCache what writer ``name`` wrote and from what, for :func:`_kept_files`."""
    if cache is None:
        return
    rel = {k: Path(p).relative_to(tmp) for k, p in files.items()}
    if not all((tmp / r).is_file() for r in rel.values()):
        return  # only single files are kept (a folder's contents could change unseen)
    cache.keep(("written", name), (out.resolve(), _shapes_key(name, build, options),
                                   {k: (r, _stamp(tmp / r)) for k, r in rel.items()}))


def _kept_files(cache, name: str, build, options, out: Path, tmp: Path) -> dict[str, Path] | None:
    """Writer ``name``'s files of the last write into ``out``, linked into ``tmp``, if every
    shape it read is the one it reads now and every file is as it was written (size and
    modification time); None otherwise (the writer then writes)."""
    if cache is None:
        return None
    last = cache.find(("written", name))
    if last is None:
        return None
    folder, (values, shapes), files = last
    now_values, now_shapes = _shapes_key(name, build, options)
    if folder != out.resolve() or values != now_values or len(shapes) != len(now_shapes) \
            or any(a is not b for a, b in zip(shapes, now_shapes)):
        return None
    for rel, stamp in files.values():
        old = out / rel
        if not old.is_file() or _stamp(old) != stamp:
            return None
    found = {}
    for key, (rel, _) in files.items():
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(out / rel, tmp / rel)
        except OSError:
            shutil.copy2(out / rel, tmp / rel)
        found[key] = tmp / rel
    progress = options.get("progress")
    if progress is not None:
        progress(f"{name}: kept from the last write (no part changed)")
    return found
