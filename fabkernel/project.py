"""The project file (TOML): which recordings, which path, and every design parameter, each
checked against the range its standard allows (``data/parameter_ranges.csv``).

A wrong value raises :class:`ProjectError` naming the file, the field, the value and the
allowed range. Paths of recordings are relative to the project file; ``"sample"`` names the
recording bundled with fabkernel.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from .datafiles import package_csv
from .errors import FileError
from .samples import sample_path


class ProjectError(FileError):
    """A project file is missing, unreadable, or holds a wrong value."""


@dataclass(frozen=True)
class Range:
    field: str
    min: float
    max: float
    unit: str
    source: str


@lru_cache(maxsize=1)
def parameter_ranges() -> Mapping[str, Range]:
    out = {}
    for row in package_csv("fabkernel", "data/parameter_ranges.csv"):
        out[row["field"]] = Range(row["field"], float(row["min"]), float(row["max"]), row["unit"], row["source"])
    return MappingProxyType(out)


@dataclass(frozen=True)
class MotionSpec:
    file: str
    start_s: float | None = None
    stop_s: float | None = None
    mirror: bool = False
    labels: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class PathSpec:
    points: tuple[tuple[float, float], ...]
    closed: bool = False
    mode: str = "translate"
    timing: str = "equal"
    gap_mm: float = 1000.0
    scale: float = 1.0


@dataclass(frozen=True)
class CleanSpec:
    #: one low-pass cut-off for every marker; when absent, each marker gets the lowest cut-off
    #: that moves it no more than half of [curves] tol_mm (the filter spends that share of the
    #: geometric tolerance, the curve fit the rest)
    cutoff_hz: float | None = None
    max_gap_s: float = 0.5
    decimate: int = 4


@dataclass(frozen=True)
class CurvesSpec:
    tol_mm: float = 25.0
    #: minimum radius of curvature of the design curves; independent of the tube size, so a
    #: change of tube reuses the fitted curves (the bent centreline takes the die's CLR)
    r_min_mm: float = 250.0
    bend_tol_mm: float = 40.0


@dataclass(frozen=True)
class StructureSpec:
    edge_radius_mm: float = 40.0
    grip_diameter_mm: float = 32.0
    grid_m: int = 8
    grid_n: int = 3
    support_divisions: int = 4


@dataclass(frozen=True)
class FootingsSpec:
    count: int = 6


@dataclass(frozen=True)
class SurfaceSpec:
    margin_mm: float = 1830.0
    ewf_mm: float = 300.0
    geotextile_mm: float = 2.0
    gravel_mm: float = 100.0


@dataclass(frozen=True)
class Project:
    path: Path | None
    name: str
    motions: tuple[MotionSpec, ...]
    path_spec: PathSpec
    clean: CleanSpec = CleanSpec()
    curves: CurvesSpec = CurvesSpec()
    structure: StructureSpec = StructureSpec()
    footings: FootingsSpec = FootingsSpec()
    surface: SurfaceSpec = SurfaceSpec()

    def recording(self, spec: MotionSpec) -> Path:
        """Where a motion's recording is: the bundled sample, or relative to the project file."""
        if spec.file == "sample":
            return sample_path()
        p = Path(spec.file)
        if not p.is_absolute() and self.path is not None:
            p = self.path.parent / p
        return p


_SECTIONS = {
    "clean": CleanSpec,
    "curves": CurvesSpec,
    "structure": StructureSpec,
    "footings": FootingsSpec,
    "surface": SurfaceSpec,
}


def _number(where: str, name: str, value: Any, kind: type, fail) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        fail(f"{where}{name} = {value!r} must be a number")
    if kind is int and int(value) != value:
        fail(f"{where}{name} = {value!r} must be a whole number")
    return kind(value)


def _section(cls, data: Mapping[str, Any], section: str, fail):
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        fail(f"[{section}] has unknown field(s) {', '.join(unknown)}; known: {', '.join(known)}")
    values = {}
    ranges = parameter_ranges()
    for name, value in data.items():
        kind_text = str(known[name].type)
        if kind_text.startswith(("int", "float")):
            kind = int if kind_text.startswith("int") else float
            value = _number(f"[{section}] ", name, value, kind, fail)
            r = ranges.get(f"{section}.{name}")
            if r is not None and not (r.min <= value <= r.max):
                fail(f"[{section}] {name} = {value:g} is outside {r.min:g}-{r.max:g} {r.unit} ({r.source})")
        values[name] = value
    return values


def load_project(path: str | Path) -> Project:
    path = Path(path)

    def fail(problem: str):
        raise ProjectError(path, problem)

    if not path.is_file():
        fail("project file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        fail(f"not valid TOML ({exc})")
    return project_from_dict(data, path)


def project_from_dict(data: Mapping[str, Any], path: Path | None = None) -> Project:
    where = path if path is not None else Path("<project>")

    def fail(problem: str):
        raise ProjectError(where, problem)

    allowed = {"name", "motion", "path", *_SECTIONS}
    unknown = sorted(set(data) - allowed)
    if unknown:
        fail(f"unknown section(s) {', '.join(unknown)}; known: {', '.join(sorted(allowed))}")
    motions_raw = data.get("motion")
    if not isinstance(motions_raw, list) or not motions_raw:
        fail("needs at least one [[motion]] with a file")
    motions = []
    for i, m in enumerate(motions_raw, 1):
        if not isinstance(m, dict) or "file" not in m:
            fail(f"[[motion]] #{i} needs file = \"recording.c3d\" (or \"sample\")")
        extra = sorted(set(m) - {"file", "start_s", "stop_s", "mirror", "labels"})
        if extra:
            fail(f"[[motion]] #{i} has unknown field(s) {', '.join(extra)}")
        start = m.get("start_s")
        stop = m.get("stop_s")
        for name, v in (("start_s", start), ("stop_s", stop)):
            if v is not None:
                _number(f"[[motion]] #{i} ", name, v, float, fail)
        if start is not None and stop is not None and not stop > start:
            fail(f"[[motion]] #{i} stop_s = {stop:g} must be after start_s = {start:g}")
        labels = m.get("labels", {})
        if not isinstance(labels, dict) or not all(isinstance(v, str) for v in labels.values()):
            fail(f"[[motion]] #{i} labels must be a table of RAW = \"LABEL\"")
        motions.append(MotionSpec(str(m["file"]), start, stop, bool(m.get("mirror", False)), dict(labels)))
    p = data.get("path")
    if not isinstance(p, dict) or "points" not in p:
        fail("needs a [path] with points = [[x, y], ...] in mm")
    pts = p["points"]
    if not isinstance(pts, list) or len(pts) < 2:
        fail(f"[path] points needs at least 2 points [x, y] in mm, got {len(pts) if isinstance(pts, list) else pts!r}")
    clean_pts = []
    for j, q in enumerate(pts):
        if not (isinstance(q, list) and len(q) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in q)):
            fail(f"[path] point #{j + 1} = {q!r} must be [x, y] in mm")
        clean_pts.append((float(q[0]), float(q[1])))
    rest = {k: v for k, v in p.items() if k != "points"}
    for key, choices in (("mode", ("translate", "orient")), ("timing", ("arc", "equal"))):
        if key in rest and rest[key] not in choices:
            fail(f"[path] {key} = {rest[key]!r} must be one of {', '.join(choices)}")
    known_path = {f.name for f in fields(PathSpec)} - {"points"}
    extra = sorted(set(rest) - known_path)
    if extra:
        fail(f"[path] has unknown field(s) {', '.join(extra)}; known: points, {', '.join(sorted(known_path))}")
    numeric = {k: v for k, v in rest.items() if k in ("gap_mm", "scale")}
    checked = _section(PathSpec, numeric, "path", fail)
    path_spec = PathSpec(tuple(clean_pts), bool(rest.get("closed", False)), rest.get("mode", "translate"),
                         rest.get("timing", "arc"), **checked)
    sections = {}
    for name, cls in _SECTIONS.items():
        raw = data.get(name, {})
        if not isinstance(raw, dict):
            fail(f"[{name}] must be a table")
        sections[name] = cls(**_section(cls, raw, name, fail))
    s = sections["structure"]
    if s.grid_m % 2:
        fail(f"[structure] grid_m = {s.grid_m} must be even (the panels take every second subdivision)")
    return Project(path, str(data.get("name", path.stem if path else "project")), tuple(motions), path_spec, **sections)
