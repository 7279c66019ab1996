"""What a project asks for, as typed values: the parts every design shares (recordings, path,
cleaning, curves) and the design's own parameter sections.

The project file parser (:mod:`fabkernel.project`) makes a :class:`Project`; a design reads it.
Each design declares its sections as frozen dataclasses (``Design.sections``): the parser
checks every field against its annotated type and ``tables/parameter_ranges.csv``, and the
design reads them as ``project.section("structure")`` or ``project.structure``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError
from ..model import FrozenMappings
from ..samples import sample_path

__all__ = ["CleanSpec", "CurvesSpec", "MotionSpec", "PathSpec", "Project"]


@dataclass(frozen=True)
class MotionSpec:
    file: str
    start_s: float | None = None
    stop_s: float | None = None
    mirror: bool = False
    labels: Mapping[str, str] = field(default_factory=dict)
    #: which of the project's paths carries it (1 = the first [[path]])
    path: int = 1

    def __hash__(self) -> int:
        return hash((self.file, self.start_s, self.stop_s, self.mirror, tuple(sorted(self.labels.items())), self.path))


@dataclass(frozen=True)
class PathSpec:
    points: tuple[tuple[float, float], ...]
    closed: bool = False
    #: translate (keeps the movement's form) or orient (turns each frame onto the path)
    mode: str = "translate"
    #: equal (both paths divided by the frame count, thesis 3.2.1) or arc (the movement's own pace)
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


#: the sections every design shares, by their name in the project file
COMMON_SECTIONS = {"clean": CleanSpec, "curves": CurvesSpec}


@dataclass(frozen=True)
class Project(FrozenMappings):
    """A parsed project: which design, which recordings along which path, and every parameter."""

    path: Path | None
    name: str
    motions: tuple[MotionSpec, ...]
    #: None for a design that takes no movement (Design.uses_motion False)
    path_spec: PathSpec | None
    clean: CleanSpec = CleanSpec()
    curves: CurvesSpec = CurvesSpec()
    design: str = "climber"
    #: the design's own sections, by name (each a frozen dataclass the design declares)
    sections: Mapping[str, Any] = field(default_factory=dict)
    #: every path, in the file's order (path_spec is the first); each motion names its own
    paths: tuple[PathSpec, ...] = ()

    # the design's sections read as attributes: project.structure
    _frozen = ("sections",)
    _read_through = "sections"

    def __post_init__(self):
        if not self.paths and self.path_spec is not None:
            object.__setattr__(self, "paths", (self.path_spec,))
        self._freeze()

    def motions_on(self, k: int) -> tuple[MotionSpec, ...]:
        """The motions path ``k`` (1-based) carries, in the file's order."""
        return tuple(m for m in self.motions if m.path == k)

    def section(self, name: str):
        """The design's section ``name``, or InputError naming the sections there are."""
        if name not in self.sections:
            raise InputError(f"design {self.design!r} has no section [{name}]; its sections: {', '.join(self.sections) or 'none'}")
        return self.sections[name]

    def replace(self, **changes) -> "Project":
        """A copy with fields or design sections replaced: ``project.replace(structure=...)``."""
        sections = dict(self.sections)
        own = {f.name for f in dataclasses.fields(self)}
        for key in [k for k in changes if k not in own]:
            if key not in sections:
                raise InputError(f"project has no field or section {key!r}")
            sections[key] = changes.pop(key)
        if "path_spec" in changes and "paths" not in changes:  # the first path replaced, the others kept
            first = changes["path_spec"]
            changes["paths"] = ((first,) if first is not None else ()) + self.paths[1:]
        elif "paths" in changes and "path_spec" not in changes:
            changes["path_spec"] = changes["paths"][0] if changes["paths"] else None
        return dataclasses.replace(self, sections=sections, **changes)

    def recording(self, spec: MotionSpec) -> Path:
        """Where a motion's recording is: the bundled sample, or relative to the project file."""
        if spec.file == "sample":
            return sample_path()
        p = Path(spec.file)
        if not p.is_absolute() and self.path is not None:
            p = self.path.parent / p
        return p
