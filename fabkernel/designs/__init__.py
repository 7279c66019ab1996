"""Layer 5: designs, a registry. Each design composes parts into a Model from a project.

A design is a :class:`Design`: its name, its own parameter sections (frozen dataclasses the
project file fills, see :mod:`fabkernel.designs.spec`), the writers that apply to it, and one
entry point ``build(project, cache, workers) -> Build``. A project file names its design
(``design = "climber"``, the default); :func:`design` finds it by name.

The designs shipped are modules of this package, listed in :data:`BUILTIN` and imported only when
asked for. Another package adds its own through the ``fabkernel.designs`` entry-point group, or
a script with :func:`register`: a new design needs no change outside its own module, its table
rows and its project file.

:func:`run` is how every caller builds: it calls the design, then checks every solid that the
design did not already check (each solid is checked once between making and export).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..errors import InputError
from ..findings import Finding
from ..model import FrozenMappings, Model, check_parts_valid, valid_shapes
from .spec import CleanSpec, CurvesSpec, MotionSpec, PathSpec, Project
from .stages import BuildCache, Progress

__all__ = [
    "BUILTIN",
    "WORKER_PRELOAD",
    "Build",
    "BuildCache",
    "CleanSpec",
    "CurvesSpec",
    "Design",
    "MotionSpec",
    "PathSpec",
    "Progress",
    "Project",
    "design",
    "names",
    "register",
    "run",
]

#: the designs shipped with fabkernel: name -> module defining ``DESIGN``
BUILTIN = {"climber": "fabkernel.designs.climber", "bowl": "fabkernel.designs.bowl"}
_REGISTERED: dict[str, "Design"] = {}
ENTRY_POINT_GROUP = "fabkernel.designs"


#: what a build's worker processes import before their first task (fabkernel.parallel.Workers'
#: ``preload``): the kernel the parts are made with, and the writers that run on the workers
#: (the STEP file, the preview), so that no task waits for an import
WORKER_PRELOAD = ("build123d", "cadquery", "fabkernel.parts", "fabkernel.details", "fabkernel.export")


@dataclass(frozen=True, eq=False)
class Build(FrozenMappings):
    """What a design made: the Model, the findings, the stage timings, and the design's extra
    outputs (``extras``: design curves, bent centrelines, sizes ... by name). Every writer reads
    a Build and nothing else."""

    project: Project
    model: Model
    findings: tuple[Finding, ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    extras: Mapping[str, Any] = field(default_factory=dict)
    #: the writers that apply (names of :data:`fabkernel.export.WRITERS`), as the design declares
    writers: tuple[str, ...] = ()
    #: ids of the parts whose solids the design has checked already (see :func:`run`)
    checked: frozenset[str] = frozenset()

    _frozen = ("timings", "extras")
    _read_through = "extras"  # build.curves for build.extras["curves"]

    def __post_init__(self):
        object.__setattr__(self, "findings", tuple(self.findings))
        self._freeze()

    def findings_of(self, rule: str) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.rule == rule or f.rule.startswith(rule + "."))


@dataclass(frozen=True)
class Design:
    """A design: ``build(project, cache, workers) -> Build`` and what the project file gives it."""

    name: str
    build: Callable[..., Build]
    #: the design's own project-file sections: name -> frozen dataclass of its fields
    sections: Mapping[str, type] = field(default_factory=dict)
    #: the writers that apply to its builds, in the order they run
    writers: tuple[str, ...] = ("step", "bom", "preview")
    #: checks across fields once the sections are parsed: ``validate(project)`` returns the
    #: problems (each one line; the parser raises on the first)
    validate: Callable[[Project], list[str]] | None = None
    #: whether the project file must give recordings ([[motion]]) and a [path]
    uses_motion: bool = True
    #: how many paths ([[path]]) its project may give, each carrying its own movements
    max_paths: int = 1
    #: checks run on every build (``check(build) -> list[Finding]``, see :mod:`fabkernel.checks`)
    checks: tuple[Callable[[Build], list[Finding]], ...] = ()
    summary: str = ""


def register(d: Design, *, replace: bool = False) -> Design:
    """Make ``d`` findable by its name (a script's or a test's own design)."""
    if not isinstance(d, Design):
        raise InputError(f"register() takes a Design, not {type(d).__name__}")
    if not replace and (d.name in _REGISTERED or d.name in BUILTIN):
        raise InputError(f"a design named {d.name!r} exists already; pass replace=True to replace it")
    _REGISTERED[d.name] = d
    return d


def _entry_points() -> dict[str, Any]:
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def names() -> tuple[str, ...]:
    """Every design that :func:`design` can find."""
    return tuple(sorted(set(BUILTIN) | set(_REGISTERED) | set(_entry_points())))


def design(name: str) -> Design:
    """The design called ``name``, or InputError saying which designs exist."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name in BUILTIN:
        found = importlib.import_module(BUILTIN[name]).DESIGN
    else:
        eps = _entry_points()
        if name not in eps:
            raise InputError(f"no design named {name!r}; the designs are: {', '.join(names())}")
        found = eps[name].load()
    if not isinstance(found, Design) or found.name != name:
        raise InputError(f"design {name!r} does not define a Design named {name!r}")
    return found


def run(project: Project, *, cache: BuildCache | None = None, workers=None, progress: Progress | None = None) -> Build:
    """Build ``project`` with its design; every solid of the result has passed the validity
    check once (the design checks what it can while workers run, this the rest), and the
    design's checks have added their findings."""
    d = design(project.design)
    progress = progress or Progress(enabled=False)
    cache = cache if cache is not None else BuildCache()
    build = d.build(project, cache=cache, workers=workers, progress=progress)
    if not isinstance(build, Build):
        raise InputError(f"design {d.name!r} returned {type(build).__name__}, not a Build")
    rest = [p for p in build.model if p.id not in build.checked]
    if rest:
        progress.stage("check: every solid valid", lambda: check_parts_valid(rest, valid_shapes(cache.store)))
    findings = list(build.findings)
    for check in d.checks:
        findings += progress.stage(f"check: {check.__name__.replace('_', ' ')}", lambda: check(build))
    from dataclasses import replace

    return replace(build, findings=tuple(findings), writers=build.writers or d.writers,
                   checked=frozenset(p.id for p in build.model), timings=dict(progress.times) | dict(build.timings))
