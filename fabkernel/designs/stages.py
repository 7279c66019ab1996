"""Build stages shared by the designs, each a function of its inputs only, memoised by a
BuildCache so that a rebuild after a change downstream (a tube size) reuses the motion and
curve stages upstream of it."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable


from ..choreography import Choreography, GroundPath, choreograph, mirror, scale
from ..curves.fit import DesignCurve, fit
from ..errors import FabError, InputError
from ..motion import CleanParams, DESIGN_MARKERS, clean, load, trajectories
from .spec import Project


class Progress:
    """Prints one line per stage with its time, to stderr (or nowhere)."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.times: dict[str, float] = {}

    def stage(self, name: str, fn: Callable[[], Any], *, cached: bool = False):
        t = time.perf_counter()
        if self.enabled:
            print(f"  {name} ...", end="", file=self.stream, flush=True)
        out = fn()
        dt = time.perf_counter() - t
        self.times[name] = dt
        if self.enabled:
            print(f" {'reused' if cached else 'done'} ({dt:.1f} s)", file=self.stream, flush=True)
        return out


@dataclass
class BuildCache:
    """Results of the upstream stages, keyed by exactly the inputs they depend on."""

    store: dict[Hashable, Any] = field(default_factory=dict)

    def get(self, key: Hashable, make: Callable[[], Any]) -> tuple[Any, bool]:
        if key in self.store:
            return self.store[key], True
        value = make()
        self.store[key] = value
        return value, False

    def find(self, key: Hashable) -> Any | None:
        """What was kept under ``key``, or None: for a stage that makes its value elsewhere
        (on the workers, while the caller goes on) and keeps it with :meth:`keep`."""
        return self.store.get(key)

    def keep(self, key: Hashable, value: Any) -> Any:
        self.store[key] = value
        return value


@dataclass(frozen=True, eq=False)
class MotionStage:
    #: the first path's movements (the one path of a single-path design)
    choreography: Choreography
    #: per design marker, the largest distance the low-pass filter moved it (mm), over all movements
    filter_mm: dict[str, float]
    recordings: tuple[str, ...]
    #: every path's, in the project's order (the first is ``choreography``)
    choreographies: tuple[Choreography, ...] = ()

    def __post_init__(self):
        if not self.choreographies:
            object.__setattr__(self, "choreographies", (self.choreography,))


def motion_key(project: Project) -> Hashable:
    return ("motion", tuple((m.file, m.start_s, m.stop_s, m.mirror, tuple(sorted(m.labels.items())), m.path)
                            for m in project.motions),
            project.clean, project.paths, project.curves.tol_mm, str(project.path))


def motion_stage(project: Project) -> MotionStage:
    """Load, select, clean, mirror, scale every movement; place each path's movements along it."""
    filter_mm: dict[str, float] = {}
    tol = project.curves.tol_mm
    spec = project.clean
    params = CleanParams(
        max_gap_s=spec.max_gap_s,
        cutoff_hz=spec.cutoff_hz,
        filter_tol_mm=None if spec.cutoff_hz is not None else 0.5 * tol,
        decimate=spec.decimate,
    )
    names = []
    placed_on: list[list] = [[] for _ in project.paths]
    for m in project.motions:
        path = project.recording(m)
        if not path.is_file():
            raise InputError(f"[[motion]] file {m.file!r}: recording {path} not found; fix the path (relative to the project file)")
        motion = load(path, labels=m.labels)
        if m.start_s is not None or m.stop_s is not None:
            motion = motion.select(m.start_s, m.stop_s)
        cleaned = clean(motion, params)
        for r in cleaned.report.filter.markers if cleaned.report.filter else ():
            filter_mm[r.label] = max(filter_mm.get(r.label, 0.0), r.max_mm)
        placed = cleaned.motion
        if m.mirror:
            placed = mirror(placed)
        placed = scale(placed, project.paths[m.path - 1].scale)
        placed_on[m.path - 1].append(placed)
        names.append(path.name)
    chs = []
    for p, motions in zip(project.paths, placed_on):
        ground = GroundPath.through(p.points, closed=p.closed)
        chs.append(choreograph(motions, ground, gap=p.gap_mm, mode=p.mode, timing=p.timing))  # type: ignore[arg-type]
    return MotionStage(chs[0], filter_mm, tuple(names), tuple(chs))


def curve_key(project: Project) -> Hashable:
    return ("curves", motion_key(project), project.curves.tol_mm, project.curves.r_min_mm)


def fit_job(job):
    """``(name, points, tol, r_min)`` -> the DesignCurve; runs on a worker process."""
    name, points, tol, r_min = job
    try:
        return fit(points, tol=tol, r_min=r_min, name=name)
    except FabError as exc:
        raise type(exc)(f"design curve {name}: {exc}") from None


def curve_stage(project: Project, motion: MotionStage, workers=None) -> dict[str, DesignCurve]:
    """One design curve per design marker and continuous piece of its path: within the curve
    tolerance of the movement (what the filter already spent is deducted), never tighter than
    r_min. The fits are independent: with ``workers`` they run in parallel, longest first."""
    tol = project.curves.tol_mm
    combined = motion.choreography.combined
    pieces = trajectories(combined, DESIGN_MARKERS)
    jobs = []
    for label in DESIGN_MARKERS:
        spent = motion.filter_mm.get(label, 0.0)
        budget = tol - spent
        if budget < 0.1 * tol:
            raise InputError(
                f"marker {label}: the low-pass filter moved it {spent:.1f} mm, which leaves too little of "
                f"[curves] tol_mm = {tol:g} for the curve; raise tol_mm, raise [clean] cutoff_hz, "
                "or leave cutoff_hz out to let fabkernel choose it per marker"
            )
        runs = pieces[label]
        for k, run in enumerate(runs, 1):
            name = label if len(runs) == 1 else f"{label}-{k}"
            jobs.append((name, run.points, budget, project.curves.r_min_mm))
    order = sorted(range(len(jobs)), key=lambda i: -len(jobs[i][1]))
    fitted = workers.map(fit_job, [jobs[i] for i in order]) if workers is not None else [fit_job(jobs[i]) for i in order]
    by_name = {jobs[i][0]: dc for i, dc in zip(order, fitted)}
    return {job[0]: by_name[job[0]] for job in jobs}
