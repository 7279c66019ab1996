"""Reading C3D motion-capture recordings: the only module of fabkernel that touches ezc3d.

:func:`read_c3d` returns a :class:`RawC3D`: the marker positions and residuals exactly as ezc3d
decodes them, in the file's own length unit, plus the labels, rate and unit as written. Nothing is
masked, converted or renamed here; that is the caller's job.

ezc3d is a C++ library and trusts the file: a malformed parameter section can make it read past a
vector (the process dies with SIGSEGV) or loop over billions of phantom values (it hangs). So a
file goes through two guards before its numbers reach the caller:

1. :func:`validate_c3d`, a pure-Python structural check of the header, the parameter section and
   the size of the data section. It decodes every record the way ezc3d will and refuses anything
   ezc3d could not read safely, with a message that says what is wrong.
2. The ezc3d read itself runs in a child process with a timeout (``isolate=True``, the default):
   a crash or a hang that slips past the validator becomes a :class:`~fabkernel.errors.C3DError`
   instead of taking the caller's process down.

Every failure raises a :class:`~fabkernel.errors.C3DError` whose message starts with the path.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fabkernel.errors import C3DError

from .c3d_format import C3DLayout, C3DParameter, validate_c3d

__all__ = [
    "DEFAULT_TIMEOUT_S",
    "C3DLayout",
    "C3DParameter",
    "RawC3D",
    "read_c3d",
    "validate_c3d",
]

#: Seconds the isolated ezc3d read may take before it is killed (plus :data:`_TIMEOUT_S_PER_MB`).
DEFAULT_TIMEOUT_S = 30.0
_TIMEOUT_S_PER_MB = 0.5  # ezc3d reads ~30 MB/s on a slow machine; this is a generous margin


@dataclass(frozen=True)
class RawC3D:
    """A C3D recording as read, before any cleaning.

    ``positions`` is frames x points x 3 and ``residuals`` frames x points, both float64 and
    read-only, in the file's unit (``units``). ezc3d sets a point to NaN where its residual is
    negative; nothing else is masked. ``first_frame`` is the header's first frame number as
    written (1-based in files that follow the standard). ``labels`` has one entry per point
    (POINT:LABELS, then LABELS2, LABELS3 ...); ``label_prefixes`` is SUBJECTS:LABEL_PREFIXES and
    ``descriptions`` POINT:DESCRIPTIONS, both as written (stripped) or () when absent.
    """

    path: Path
    rate_hz: float
    units: str
    labels: tuple[str, ...]
    positions: np.ndarray
    residuals: np.ndarray
    first_frame: int
    label_prefixes: tuple[str, ...] = ()
    descriptions: tuple[str, ...] = ()

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.positions.shape[1])


# --------------------------------------------------------------------------------------------
# the ezc3d read (in a child process or not)


def _ezc3d_arrays(path: str) -> tuple[dict, np.ndarray, np.ndarray]:
    """Read the file with ezc3d; positions (frames, points, 3) and residuals (frames, points)."""
    import ezc3d

    c = ezc3d.ezc3d.c3d(path)
    header = c.header()
    meta = {
        "points": int(header.nb3dPoints()),
        "frames": int(header.nbFrames()),
        "rate": float(header.frameRate()),
    }
    pts = np.asarray(c.get_points())  # 4 x points x frames
    res = np.asarray(c.get_point_residuals())  # 1 x points x frames
    positions = np.ascontiguousarray(pts[:3].transpose(2, 1, 0), dtype=np.float64)
    residuals = np.ascontiguousarray(res[0].T, dtype=np.float64)
    return meta, positions, residuals


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _child_main(path: str, conn) -> None:
    """Child process: read with ezc3d and send (meta, positions, residuals) through ``conn``."""
    try:
        meta, positions, residuals = _ezc3d_arrays(path)
    except BaseException as exc:  # report every failure to the parent, in words
        conn.send(("error", _one_line(f"{type(exc).__name__}: {exc}")))
        conn.close()
        return
    conn.send(("ok", meta, positions.shape, residuals.shape))
    conn.send_bytes(memoryview(positions).cast("B"))
    conn.send_bytes(memoryview(residuals).cast("B"))
    conn.close()


def _child_entry(path: str, conn) -> None:
    """Target of the child process: quiet the crash handler, then run :func:`_child_main`."""
    try:
        import faulthandler

        faulthandler.disable()  # a crash is reported by the parent, in one line
    except Exception:  # pragma: no cover - faulthandler is always there on CPython
        pass
    _child_main(path, conn)


class _ForkedChild:
    """The reader in a child made by ``os.fork`` (works inside daemonic pool workers too)."""

    def __init__(self, path: str):
        from multiprocessing.connection import Pipe

        self.conn, child_conn = Pipe(duplex=False)
        self.status: int | None = None
        self.pid = os.fork()
        if self.pid == 0:  # the child: never return into the caller's code
            code = 0
            try:
                self.conn.close()
                _child_entry(path, child_conn)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        child_conn.close()

    def wait(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while self.status is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.status = status
                return
            if time.monotonic() >= end:
                return
            time.sleep(0.002)

    def outcome(self) -> tuple[int | None, int | None]:
        """(signal number, exit code) once the child is gone, else (None, None)."""
        if self.status is None:
            return None, None
        if os.WIFSIGNALED(self.status):
            return os.WTERMSIG(self.status), None
        return None, os.waitstatus_to_exitcode(self.status)

    def kill(self) -> None:
        if self.status is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.wait(5.0)


class _SpawnedChild:
    """The reader in a fresh interpreter, where ``os.fork`` does not exist."""

    def __init__(self, path: str):
        ctx = multiprocessing.get_context("spawn")
        self.conn, child_conn = ctx.Pipe(duplex=False)
        self.proc = ctx.Process(target=_child_entry, args=(path, child_conn))
        self.proc.start()
        child_conn.close()

    def wait(self, seconds: float) -> None:
        self.proc.join(seconds)

    def outcome(self) -> tuple[int | None, int | None]:
        code = self.proc.exitcode
        if code is None:
            return None, None
        return (-code, None) if code < 0 else (None, code)

    def kill(self) -> None:
        if self.proc.exitcode is None:
            self.proc.kill()
        self.proc.join(5.0)


def _read_isolated(path: Path, timeout: float):
    child = (_ForkedChild if hasattr(os, "fork") else _SpawnedChild)(str(path))
    deadline = time.monotonic() + timeout
    try:
        msg = None
        try:
            if not child.conn.poll(max(0.0, deadline - time.monotonic())):
                raise C3DError(
                    path,
                    f"the C3D reader did not finish within {timeout:g} s on this file: "
                    "it is probably malformed",
                )
            msg = child.conn.recv()
            if msg[0] == "ok":
                _, meta, pshape, rshape = msg
                positions = np.frombuffer(child.conn.recv_bytes(), dtype=np.float64)
                residuals = np.frombuffer(child.conn.recv_bytes(), dtype=np.float64)
                return meta, positions.reshape(pshape), residuals.reshape(rshape)
        except (EOFError, OSError):
            msg = None  # the child went away before it answered
        if msg is not None:
            raise C3DError(path, f"the C3D reader rejected this file: {msg[1]}")
        child.wait(max(0.0, min(5.0, deadline - time.monotonic())))
        sig, code = child.outcome()
        if sig is not None:
            try:
                name = signal.Signals(sig).name
            except ValueError:
                name = "signal"
            raise C3DError(
                path,
                f"the C3D reader crashed ({name}, signal {sig}) on this file: it is malformed",
            )
        raise C3DError(path, f"the C3D reader stopped (exit code {code}) without reading this file")
    finally:
        child.conn.close()
        child.kill()


def _read_direct(path: Path):
    try:
        return _ezc3d_arrays(str(path))
    except Exception as exc:  # ezc3d raises OSError/RuntimeError/ValueError... for bad files
        problem = _one_line(f"{type(exc).__name__}: {exc}")
        raise C3DError(path, f"the C3D reader rejected this file: {problem}") from None


def _labels(layout: C3DLayout) -> tuple[str, ...]:
    """POINT:LABELS then LABELS2, LABELS3 ...; one per point, or a C3DError."""
    labels = list(layout.strings("POINT", "LABELS"))
    extra = sorted(
        (int(n[6:]), n)
        for (g, n) in layout.parameters
        if g == "POINT" and n.startswith("LABELS") and n[6:].isdigit()
    )
    for _, name in extra:
        labels.extend(layout.strings("POINT", name))
    if len(labels) < layout.n_points:
        raise C3DError(
            layout.path,
            f"POINT:LABELS names {len(labels)} points but the file holds {layout.n_points}",
        )
    return tuple(labels[: layout.n_points])


def read_c3d(path: str | Path, isolate: bool = True, timeout: float | None = None) -> RawC3D:
    """Read a C3D recording; raise :class:`C3DError` for any problem with the file.

    The file is first checked by :func:`validate_c3d`. With ``isolate`` (the default) ezc3d then
    reads it in a child process that is killed after ``timeout`` seconds (default
    :data:`DEFAULT_TIMEOUT_S` plus half a second per MB), so a crash or a hang inside ezc3d is
    reported as a :class:`C3DError`. ``isolate=False`` reads in this process (still validated).
    """
    path = Path(path)
    layout = validate_c3d(path)
    if layout.processor == "mips":
        raise C3DError(
            path,
            "written for a MIPS (big-endian) processor: the C3D reader cannot read such files; "
            "convert it to Intel format first",
        )
    labels = _labels(layout)
    if timeout is None:
        timeout = DEFAULT_TIMEOUT_S + _TIMEOUT_S_PER_MB * layout.file_size / 1e6
    if isolate:
        meta, positions, residuals = _read_isolated(path, float(timeout))
    else:
        meta, positions, residuals = _read_direct(path)

    want = (layout.n_frames, layout.n_points)
    if positions.shape != want + (3,) or residuals.shape != want:
        raise C3DError(
            path,
            f"the C3D reader found {positions.shape[0]:,} frames of {positions.shape[1]:,} points "
            f"where the header and parameters say {want[0]:,} frames of {want[1]:,} points",
        )
    units = layout.strings("POINT", "UNITS")
    positions.flags.writeable = False
    residuals.flags.writeable = False
    return RawC3D(
        path=path,
        rate_hz=float(meta["rate"]) if meta.get("rate") else layout.rate_hz,
        units=units[0] if units else "",
        labels=labels,
        positions=positions,
        residuals=residuals,
        first_frame=layout.first_frame,
        label_prefixes=layout.strings("SUBJECTS", "LABEL_PREFIXES"),
        descriptions=layout.strings("POINT", "DESCRIPTIONS"),
    )
