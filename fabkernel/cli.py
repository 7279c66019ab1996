"""The ``fabkernel`` command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from . import __version__
from .errors import FabError, InputError

from .samples import SAMPLE, sample_path


def _label_mapping(pairs: Sequence[str]) -> dict[str, str]:
    mapping = {}
    for pair in pairs:
        if "=" not in pair:
            raise InputError(f"--label {pair!r}: write it as RAW=LABEL, e.g. --label Subj:LHeel=LHEE")
        raw, label = pair.split("=", 1)
        mapping[raw.strip()] = label.strip()
    return mapping


def _fmt_table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = lambda r: "  ".join(str(x).rjust(w) if i else str(x).ljust(w) for i, (x, w) in enumerate(zip(r, widths)))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def _inspect(args: argparse.Namespace) -> int:
    import math

    from .drawings.motion_plot import plot_design_markers
    from .errors import FileError
    from .motion import CleanParams, clean, load
    from .motion.summary import summarise_recording

    if args.sample and args.file:
        raise InputError("give either a FILE or --sample, not both")
    if not args.sample and not args.file:
        raise InputError("fabkernel inspect needs a FILE.c3d (or --sample for the bundled recording)")
    path = sample_path() if args.sample else Path(args.file)
    # the numbers and the plot's place are checked before the recording is read
    for option, value, unit, zero_ok in (("--max-gap", args.max_gap, "s", True), ("--cutoff", args.cutoff, "Hz", False),
                                         ("--filter-tol", args.filter_tol, "mm", False)):
        if value is not None and not (math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
            raise InputError(f"{option} {value!r}: give a finite number {'>=' if zero_ok else '>'} 0 {unit}")
    png = Path(args.png) if args.png else Path(args.output) / f"{path.stem}_markers.png"
    option = "--png" if args.png else "-o/--output"
    if png.is_dir():
        raise FileError(png, f"is a folder; give {option} a file name for the plot, e.g. {png / 'markers.png'}")
    blocker = next((f for f in png.parents if f.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise FileError(png, f"cannot be written: {blocker} is a file, not a folder; fix {option}")
    motion = load(path, labels=_label_mapping(args.label))
    params = CleanParams(
        max_gap_s=args.max_gap,
        cutoff_hz=None if args.filter_tol is not None else args.cutoff,
        filter_tol_mm=args.filter_tol,
    )
    cleaned = clean(motion, params)
    summary = summarise_recording(motion, cleaned)
    plot_design_markers(cleaned.motion, png, clusters=[c for m in summary.markers for c in m.clusters])
    if args.json:
        data = summary.as_dict()
        data["plot"] = str(png)
        print(json.dumps(data, indent=2))
        return 0
    s = summary
    print(f"{s.path}")
    print(f"  rate {s.rate_hz:g} Hz, {s.frames} frames, {s.duration_s:.3f} s, units {s.units} (fabkernel works in mm)")
    print(f"  markers kept: {len(s.markers)}; virtual markers purged: {len(s.purged)}"
          + (f" ({', '.join(s.purged)})" if s.purged else ""))
    if s.flagged:
        print(f"  outside the 41-marker vocabulary (kept, flagged): {', '.join(s.flagged)}")
    print(f"  cleaning: {'; '.join(s.history[1:]) or 'nothing to do'}")
    rows = []
    for m in s.markers:
        still = sum(c.duration_s for c in m.clusters)
        rows.append([
            ("*" if m.design else " ") + m.label,
            m.raw_label,
            m.gaps,
            m.longest_gap,
            f"{m.missing_pct:.1f}",
            f"{m.filled}/{m.open}",
            "-" if m.cutoff_hz is None else f"{m.cutoff_hz:g}",
            f"{m.filter_max_mm:.1f}",
            f"{m.filter_p95_mm:.1f}",
            len(m.clusters),
            f"{still:.2f}",
        ])
    print()
    print(_fmt_table(rows, ["marker", "raw label", "gaps", "longest", "% miss", "fill/open",
                            "fc Hz", "filt max mm", "filt p95 mm", "still", "still s"]))
    print("\n  * design marker (thesis 3.1). longest gap in frames; fill/open: gaps filled / left open;"
          "\n  filt: how far the low-pass filter moved the marker; still: stillness clusters and their total time.")
    print(f"\nplot: {png}")
    return 0


#: findings printed per rule (all of them are in bom.json)
FINDINGS_SHOWN = 5


def _print_findings(findings, every: bool) -> None:
    from .findings import by_rule
    from .tables import rules

    if not findings:
        print("  findings: none")
        return
    groups = by_rule(findings)
    counts = {s: sum(1 for f in findings if f.severity.value == s) for s in ("fail", "warning", "info")}
    print(f"  findings: {', '.join(f'{n} {s}' for s, n in counts.items() if n)} (all in bom.json), by rule:")
    table = rules()
    for rule, group in groups.items():
        worst = max(group, key=lambda f: f.severity.rank).severity.value
        title = table[rule].title if rule in table else ""
        print(f"  [{worst}] {rule} x{len(group)}: {title}")
        shown = group if every else group[:FINDINGS_SHOWN]
        for f in shown:
            print(f"    - {f.line()}")
        if len(shown) < len(group):
            print(f"    ... and {len(group) - len(shown)} more (--all-findings lists them)")


def _build(args: argparse.Namespace) -> int:
    # -- output folder, checked and locked before the work (export.atomic.output_folder) ----
    # A file, a folder the user keeps other things in, a place that cannot be written or a
    # folder another build is writing are refused now, not after the minute of work; the lock
    # is held until main() returns, and write_outputs' atomic_dir reuses it for the swap.
    from .export.atomic import output_folder

    args.resources.enter_context(output_folder(args.output))
    # -- end of the output check ------------------------------------------------------------
    import time

    from .designs import WORKER_PRELOAD, Progress, run
    from .export import write_outputs
    from .findings import failing
    from .parallel import Workers
    from .project import load_project

    t0 = time.perf_counter()
    project = load_project(args.project)
    progress = Progress(enabled=not args.quiet)
    if not args.quiet:
        print(f"fabkernel build {args.project} ({project.design}) -> {args.output}", file=sys.stderr)
    # the workers start now and import the kernel while the motion and curves are made here
    # and stay for the export, where the nester's seeds run on them
    with Workers(preload=WORKER_PRELOAD) as workers:
        build = run(project, workers=workers, progress=progress)
        skip = ("preview",) if args.no_preview else ()
        files = progress.stage("export: " + ", ".join(w for w in build.writers if w not in skip),
                               lambda: write_outputs(build, args.output, skip=skip, workers=workers))
    model = build.model
    print(f"{project.name}: {len(model)} parts, {len(model.solids)} solids "
          f"({', '.join(f'{len(model.family(f))} {f}' for f in model.families)})")
    _print_findings(build.findings, args.all_findings)
    for key, path in files.items():
        print(f"  {key}: {path}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    if args.strict and failing(build.findings):
        print(f"fabkernel: {len(failing(build.findings))} failing findings (--strict)", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fabkernel", description="From motion-capture recordings of dance to fabrication data.")
    p.add_argument("--version", action="version", version=f"fabkernel {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    i = sub.add_parser("inspect", help="what a C3D recording holds, how cleaning changes it, and a plot")
    i.add_argument("file", nargs="?", help="a .c3d recording")
    i.add_argument("--sample", action="store_true", help=f"use the bundled recording {SAMPLE}")
    i.add_argument("-o", "--output", default="out", help="folder for the plot (default: out)")
    i.add_argument("--png", help="path of the plot (default: OUTPUT/<recording>_markers.png)")
    i.add_argument("--label", action="append", default=[], metavar="RAW=LABEL",
                   help="map a raw point label onto the vocabulary (repeatable; LABEL '' drops the point)")
    i.add_argument("--cutoff", type=float, default=6.0, help="low-pass cut-off in Hz (default 6)")
    i.add_argument("--filter-tol", type=float, metavar="MM",
                   help="choose the cut-off per marker as the lowest moving no sample more than MM")
    i.add_argument("--max-gap", type=float, default=0.5, help="fill gaps up to this many seconds (default 0.5)")
    i.add_argument("--json", action="store_true", help="print the report as JSON")
    i.set_defaults(run=_inspect)
    b = sub.add_parser("build", help="a project file -> STEP assembly, BOM, bender tables and a preview")
    b.add_argument("project", help="the project file (TOML), e.g. examples/climber.toml; "
                                   "its design = \"...\" chooses the design (default climber)")
    b.add_argument("-o", "--output", default="out", help="output folder, replaced as a whole on success (default: out)")
    b.add_argument("--no-preview", action="store_true", help="skip the rendered preview.png")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    b.add_argument("--all-findings", action="store_true", help=f"print every finding (default: {FINDINGS_SHOWN} per rule)")
    b.add_argument("--strict", action="store_true", help="exit 1 when a finding fails its rule (the files are written)")
    b.set_defaults(run=_build)
    return p


class _Terminated(BaseException):
    """SIGTERM (``timeout``, a service manager) turned into an exception, so that the build's
    clean-up runs: temporary folders removed, workers stopped."""


#: set once SIGTERM arrived: whatever exception the build then stops with (an extension module
#: whose import the signal interrupted raises ImportError, not the signal's exception) is the stop
_STOPPED: list[int] = []


def _on_sigterm(signum, frame):
    _STOPPED.append(signum)
    raise _Terminated(signum)


def main(argv: Sequence[str] | None = None) -> int:
    import contextlib
    import signal
    import threading

    args = build_parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    else:  # pragma: no cover - signals can only be handled on the main thread
        previous = None
    _STOPPED.clear()
    try:
        # what a command holds for its whole run (the output folder's lock) is let go here
        with contextlib.ExitStack() as args.resources:
            return args.run(args)
    except BaseException as exc:
        if _STOPPED or isinstance(exc, _Terminated):
            print("fabkernel: stopped by SIGTERM; nothing was left half-written", file=sys.stderr)
            return 128 + signal.SIGTERM
        if isinstance(exc, FabError):
            print(f"fabkernel: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, KeyboardInterrupt):
            print("fabkernel: interrupted; nothing was left half-written", file=sys.stderr)
            return 130
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
