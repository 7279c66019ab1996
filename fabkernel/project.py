"""The project file (TOML): which design, which recordings, which path, and every parameter.

``design = "climber"`` (the default where it is missing) chooses the design; the design's own
sections (for the climber ``[structure]``, ``[footings]``, ``[surface]``) are read with the
shared ones (``[[motion]]``, ``[path]``, ``[clean]``, ``[curves]``). Every field is checked
against the type its dataclass declares -- a boolean must be ``true`` or ``false``, not
``"no"`` -- and numbers against the range ``tables/parameter_ranges.csv`` allows them.

A wrong value raises :class:`ProjectError` naming the file, the field, the value and what is
allowed. Paths of recordings are relative to the project file; ``"sample"`` names the
recording bundled with fabkernel.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, Mapping

from . import designs
from .designs.spec import COMMON_SECTIONS, CleanSpec, CurvesSpec, MotionSpec, PathSpec, Project
from .errors import FabError, FileError
from .tables import Range, parameter_ranges

__all__ = [
    "CleanSpec", "CurvesSpec", "MotionSpec", "PathSpec", "Project", "ProjectError", "Range",
    "load_project", "parameter_ranges", "project_from_dict",
]


class ProjectError(FileError):
    """A project file is missing, unreadable, or holds a wrong value."""


#: fields that take one of a few words
CHOICES = {"path.mode": ("translate", "orient"), "path.timing": ("arc", "equal"),
           "crossings.rule": ("auto", "separate", "join"), "repulsion.law": ("step", "cosine", "gaussian")}


def _value(where: str, key: str, value: Any, type_text: str, fail) -> Any:
    """``value`` checked against the annotated type of its field (``float``, ``int``, ``bool``,
    ``str``, ``float | None``) and its range and choices."""
    kind = type_text.replace(" ", "").removesuffix("|None")
    shown = f"{where}{key.split('.')[-1]} = {value!r}"
    if kind == "bool":
        if not isinstance(value, bool):
            fail(f"{shown} must be true or false")
        return value
    if kind == "str":
        if not isinstance(value, str):
            fail(f"{shown} must be a string")
        if key in CHOICES and value not in CHOICES[key]:
            fail(f"{shown} must be one of {', '.join(CHOICES[key])}")
        return value
    if kind in ("int", "float"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"{shown} must be a number")
        if not math.isfinite(value):
            fail(f"{shown} must be a finite number")
        if kind == "int" and int(value) != value:
            fail(f"{shown} must be a whole number")
        value = int(value) if kind == "int" else float(value)
        r = parameter_ranges().get(key)
        if r is not None and not (r.min <= value <= r.max):
            fail(f"{shown} is outside {r.min:g}-{r.max:g} {r.unit} ({r.source})")
        return value
    raise TypeError(f"project field {key}: no parser for the type {type_text!r}")  # a design's own mistake


def _section(cls, data: Any, section: str, fail, *, skip=()) -> dict[str, Any]:
    """The fields of ``[section]`` for dataclass ``cls``, each checked (see :func:`_value`)."""
    if not isinstance(data, dict):
        fail(f"[{section}] must be a table")
    known = {f.name: f for f in fields(cls) if f.name not in skip}
    unknown = sorted(set(data) - set(known) - set(skip))
    if unknown:
        fail(f"[{section}] has unknown field(s) {', '.join(unknown)}; known: {', '.join(known)}")
    return {k: _value(f"[{section}] ", f"{section}.{k}", v, str(known[k].type), fail)
            for k, v in data.items() if k in known}


def _motion(i: int, m: Any, fail) -> MotionSpec:
    where = f"[[motion]] #{i} "
    if not isinstance(m, dict) or "file" not in m:
        fail(f"{where}needs file = \"recording.c3d\" (or \"sample\")")
    known = {f.name: f for f in fields(MotionSpec)}
    extra = sorted(set(m) - set(known))
    if extra:
        fail(f"{where}has unknown field(s) {', '.join(extra)}; known: {', '.join(known)}")
    values = {k: _value(where, f"motion.{k}", v, str(known[k].type), fail) for k, v in m.items() if k != "labels"}
    for k in ("start_s", "stop_s"):
        if values.get(k) is not None and values[k] < 0:
            fail(f"{where}{k} = {values[k]:g} must be 0 or more (seconds from the recording's start)")
    start, stop = values.get("start_s"), values.get("stop_s")
    if start is not None and stop is not None and not stop > start:
        fail(f"{where}stop_s = {stop:g} must be after start_s = {start:g}")
    labels = m.get("labels", {})
    if not isinstance(labels, dict) or not all(isinstance(v, str) for v in labels.values()):
        fail(f"{where}labels must be a table of RAW = \"LABEL\"")
    return MotionSpec(**values, labels=dict(labels))


def _path(p: Any, fail, where: str = "[path] ") -> PathSpec:
    if where != "[path] ":  # one of several: each problem names which
        outer = fail

        def fail(problem: str):
            outer(problem.replace("[path] ", where, 1))
    if not isinstance(p, dict) or "points" not in p:
        fail(f"needs a {where.strip()} with points = [[x, y], ...] in mm")
    pts = p["points"]
    if not isinstance(pts, list) or len(pts) < 2:
        fail(f"[path] points needs at least 2 points [x, y] in mm, got {len(pts) if isinstance(pts, list) else pts!r}")
    coord = parameter_ranges()["path.coordinate_mm"]
    out = []
    for j, q in enumerate(pts, 1):
        if not (isinstance(q, list) and len(q) == 2
                and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in q)):
            fail(f"[path] point #{j} = {q!r} must be [x, y], two finite numbers of mm")
        if not all(coord.min <= c <= coord.max for c in q):
            fail(f"[path] point #{j} = {q!r} is outside {coord.min:g}..{coord.max:g} {coord.unit} ({coord.source})")
        out.append((float(q[0]), float(q[1])))
    return PathSpec(tuple(out), **_section(PathSpec, p, "path", fail, skip=("points",)))


def load_project(path: str | Path) -> Project:
    path = Path(path)

    def fail(problem: str):
        raise ProjectError(path, problem)

    if not path.is_file():
        fail("project file not found" if not path.exists() else "is not a file; give the project's .toml file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        fail(f"not valid TOML ({exc})")
    except OSError as exc:
        fail(f"cannot be read ({exc.strerror or exc})")
    return project_from_dict(data, path)


def project_from_dict(data: Mapping[str, Any], path: Path | None = None) -> Project:
    where = path if path is not None else Path("<project>")

    def fail(problem: str):
        raise ProjectError(where, problem)

    name = data.get("design", "climber")
    if not isinstance(name, str):
        fail(f"design = {name!r} must be the name of a design, e.g. \"climber\"")
    try:
        d = designs.design(name)
    except FabError as exc:
        fail(str(exc))
    own = dict(d.sections)
    allowed = {"name", "design", "motion", "path", *COMMON_SECTIONS, *own}
    unknown = sorted(set(data) - allowed)
    if unknown:
        fail(f"unknown section(s) {', '.join(unknown)} for design {name!r}; known: {', '.join(sorted(allowed))}")
    title = data.get("name", path.stem if path else "project")
    if not isinstance(title, str) or not title.strip():
        fail(f"name = {title!r} must be a non-empty string")
    motions_raw = data.get("motion", [] if not d.uses_motion else None)
    if not isinstance(motions_raw, list) or (d.uses_motion and not motions_raw):
        fail("needs at least one [[motion]] with a file")
    motions = tuple(_motion(i, m, fail) for i, m in enumerate(motions_raw, 1))
    raw_paths = data.get("path")
    if isinstance(raw_paths, list):  # [[path]]: several paths, each motion names its own
        if not raw_paths:
            fail("[[path]] is empty; give at least one path with points = [[x, y], ...] in mm")
        paths = tuple(_path(p, fail, f"[[path]] #{k} ") for k, p in enumerate(raw_paths, 1))
    else:
        paths = (_path(raw_paths, fail),) if "path" in data or d.uses_motion else ()
    for i, m in enumerate(motions, 1):
        if not 1 <= m.path <= max(len(paths), 1):
            fail(f"[[motion]] #{i} path = {m.path} names no path: the project has {len(paths)} "
                 f"(number them from 1 in the file's order)")
    for k in range(2, len(paths) + 1):
        if not any(m.path == k for m in motions):
            fail(f"[[path]] #{k} carries no movement: give a [[motion]] path = {k}, or remove the path")
    if len(paths) > d.max_paths:
        fail(f"design {name!r} takes {d.max_paths} path{'s' if d.max_paths > 1 else ''}, the project gives "
             f"{len(paths)}")
    path_spec = paths[0] if paths else None
    common = {k: cls(**_section(cls, data.get(k, {}), k, fail)) for k, cls in COMMON_SECTIONS.items()}
    sections = {}
    for key, cls in own.items():
        values = _section(cls, data.get(key, {}), key, fail)
        missing = [f.name for f in fields(cls) if f.name not in values and f.default is MISSING
                   and f.default_factory is MISSING]
        if missing:
            fail(f"[{key}] needs {', '.join(missing)}")
        sections[key] = cls(**values)
    project = Project(path, title, motions, path_spec, design=name, sections=sections, paths=paths, **common)
    for problem in (d.validate(project) if d.validate else ()):
        fail(problem)
    return project
