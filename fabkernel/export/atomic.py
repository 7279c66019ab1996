"""Write-to-temp-then-rename, for single files and for whole output folders.

Nothing half-written is ever left under the final name: a writer works on a temporary name
beside the target (same folder, so the rename stays on one file system and is atomic), and the
temporary is renamed onto the target only when the writer returned without raising. On error the
temporary is removed and the target is left as it was.

* :func:`atomic_path` yields a temporary *path* for writers that want a file name (OCC's STEP
  writer, VTK's PNG writer).
* :func:`atomic_open` yields an open file object.
* :func:`atomic_dir` yields a temporary *folder*; a build writes every output into it, and the
  folder replaces ``out/`` only when the whole build succeeded.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import uuid
from pathlib import Path
from typing import IO, Iterator

from ..errors import FileError

__all__ = ["atomic_path", "atomic_open", "atomic_dir", "write_text_atomic", "write_bytes_atomic"]


def _sibling(target: Path, tag: str) -> Path:
    # keep the suffix so that writers that pick a format by extension still see it
    return target.with_name(f".{target.stem}.{tag}-{os.getpid()}-{uuid.uuid4().hex[:8]}{target.suffix}")


def _fsync_file(path: Path) -> None:
    """Flush a file (or, on POSIX, a folder's entries) to disk; best effort."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    if os.name == "posix":  # folders cannot be opened for fsync elsewhere
        _fsync_file(folder)


def _prepare_parent(target: Path) -> None:
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileError(target, f"cannot create its folder {parent} ({exc.strerror or exc}); choose a writable place") from exc
    if target.is_dir():
        raise FileError(target, "is a folder; give a file name to write")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    The block must create the file at the yielded path; if it does not, :class:`FileError`.
    """
    target = Path(path)
    _prepare_parent(target)
    tmp = _sibling(target, "tmp")
    try:
        yield tmp
        if not tmp.is_file():
            raise FileError(target, "the writer produced no file; nothing was written")
        _fsync_file(tmp)
        os.replace(tmp, target)
        _fsync_dir(target.parent)
    finally:
        if tmp.exists():
            with contextlib.suppress(OSError):
                tmp.unlink()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """``open()`` a temporary beside ``path`` for writing; it replaces ``path`` on success."""
    if not any(m in mode for m in "wx"):
        raise ValueError(f"atomic_open needs a write mode, not {mode!r}")
    mode = mode.replace("x", "w")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()


def write_text_atomic(path: str | os.PathLike, text: str, *, newline: str | None = None) -> Path:
    with atomic_open(path, "w", newline=newline) as fh:
        fh.write(text)
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``path``; it becomes ``path`` if the block succeeds.

    An existing ``path`` is replaced as a whole (its old files do not linger among the new
    ones). The swap is two renames: the old folder is moved aside, the new one moved in, then
    the old one deleted; if the second rename fails the old folder is put back. On error in the
    block the temporary folder is deleted and ``path`` is untouched.
    """
    target = Path(path)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileError(target, f"cannot create its parent folder ({exc.strerror or exc}); choose a writable place") from exc
    if target.exists() and not target.is_dir():
        raise FileError(target, "exists and is not a folder; remove it or choose another output folder")
    tmp = parent / f".{target.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        yield tmp
        old = None
        if target.exists():
            old = parent / f".{target.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
            os.rename(target, old)
        try:
            os.rename(tmp, target)
        except OSError as exc:
            if old is not None:
                os.rename(old, target)
            raise FileError(target, f"could not move the new output into place ({exc.strerror or exc}); the old folder is kept") from exc
        _fsync_dir(parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
