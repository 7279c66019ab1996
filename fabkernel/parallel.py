"""Worker processes as a context the caller owns.

The kernel work of one part does not depend on another's and OCC holds the GIL, so processes
are the way to use the cores. Starting one is expensive (a fresh interpreter spends about 4 s
importing build123d and OCP before it makes a solid), so the caller -- the CLI, a test session,
a benchmark -- opens one :class:`Workers` for as long as it builds and hands it to every build:

    with Workers() as workers:          # FABKERNEL_WORKERS, else the machine's cores
        build = run_design(project, workers=workers)

The processes start when the context is entered, so they import the kernel while the caller is
still busy with the stages before the first map. Leaving the context stops them. A design never
starts processes by itself: without a :class:`Workers` it runs in one process (``Workers(1)``
runs everything in the calling process too).

Workers are *spawned*, not forked: build123d runs every boolean on OCC's thread pool, and a
child forked from a process whose pool has run waits forever on threads it does not have (seen:
a rebuild hanging in its first saddle cut). On Linux each worker asks the kernel to kill it when
its parent dies (``PR_SET_PDEATHSIG``), so a build killed by SIGKILL or ``timeout`` leaves no
workers behind (and with them goes the resource tracker, which lives as long as they do).
Results come back pickled (build123d shapes pickle through BRep).
"""

from __future__ import annotations

import itertools
import os
import pickle
import signal
from typing import Any, Callable, Sequence

from .errors import InputError

__all__ = ["CHUNKS_PER_WORKER", "Pending", "Workers", "worker_count"]

#: per worker process: the context of the map under way, by its token (only the latest is kept)
_CONTEXT: dict[int, Any] = {}
_TOKENS = itertools.count(1)
#: a map sends its items in up to this many chunks per worker: enough to even out parts of
#: unequal cost, few enough that the context travels only a few times
CHUNKS_PER_WORKER = 8
#: what a worker imports before its first task, so that the first part is not slowed by it
DEFAULT_PRELOAD = ("build123d",)


def worker_count(workers: int | None = None) -> int:
    """``workers``, else the environment variable FABKERNEL_WORKERS, else the machine's cores.
    A value that is not a whole number >= 0 is an InputError (0 means the machine's cores)."""
    if workers is None:
        raw = os.environ.get("FABKERNEL_WORKERS", "").strip()
        if raw:
            try:
                workers = int(raw)
            except ValueError:
                raise InputError(f"FABKERNEL_WORKERS = {raw!r} must be a whole number of worker processes "
                                 "(1 builds in one process, 0 or unset uses every core)") from None
            if workers < 0:
                raise InputError(f"FABKERNEL_WORKERS = {raw!r} must be 0 or more")
        workers = workers or os.cpu_count() or 1
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise InputError(f"workers = {workers!r} must be a whole number >= 1")
    return int(workers)


def _die_with_parent(parent: int) -> None:
    """Ask Linux to kill this process when its parent dies; exit now if it already has."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the pool's own shutdown is all there is
        return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _worker_start(parent: int, modules: Sequence[str]) -> None:
    """Worker initialiser: die with the parent, then load what every task needs."""
    _die_with_parent(parent)
    # a Ctrl-C in the terminal reaches the whole process group: the parent decides, not the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import importlib

    for name in modules:
        importlib.import_module(name)


def _apply(fn: Callable, items: list, context: Any) -> list:
    return [fn(x) for x in items] if context is None else [fn(x, context) for x in items]


def _run_chunk(fn: Callable, token: int, blob: bytes | None, chunk: list) -> list:
    if blob is not None and token not in _CONTEXT:
        _CONTEXT.clear()
        _CONTEXT[token] = pickle.loads(blob)
    return _apply(fn, chunk, None if blob is None else _CONTEXT[token])


class Pending:
    """A map under way (see :meth:`Workers.map_async`); :meth:`result` waits for it."""

    def __init__(self, futures=(), compute: Callable[[], list] | None = None, on_broken: Callable[[], None] | None = None):
        self._futures = list(futures)
        self._compute = compute
        self._on_broken = on_broken
        self._results: list | None = None
        self._upstream: Pending | None = None

    def then(self, fn: Callable[[list], list]) -> "Pending":
        """A Pending whose result is ``fn`` of this one's; cancelling it cancels this one."""
        out = Pending(compute=lambda: fn(self.result()))
        out._upstream = self
        return out

    def result(self) -> list:
        from concurrent.futures.process import BrokenProcessPool

        if self._results is None:
            if self._compute is not None:
                self._results = self._compute()
            else:
                try:
                    self._results = [r for f in self._futures for r in f.result()]
                except BrokenProcessPool:
                    if self._on_broken is not None:
                        self._on_broken()
                    raise
        return self._results

    def cancel(self) -> None:
        """Drop the items no worker has started (when the caller failed and will not wait)."""
        for f in self._futures:
            f.cancel()
        if self._upstream is not None:
            self._upstream.cancel()
        self._compute = None
        self._results = []


class Workers:
    """A pool of ``n`` spawned worker processes, open while the ``with`` block runs.

    ``n`` defaults to :func:`worker_count`; with ``n == 1`` nothing is started and every map
    runs in this process. ``preload`` names the modules a worker imports before its first task.
    A worker that dies (a kernel crash) breaks the pool: the map raises, and the next map
    starts a fresh pool.
    """

    def __init__(self, n: int | None = None, *, preload: Sequence[str] = DEFAULT_PRELOAD):
        self.n = worker_count(n)
        self.preload = tuple(preload)
        self._pool = None
        self._open = False

    # -- lifetime ---------------------------------------------------------------------------

    def __enter__(self) -> "Workers":
        self._open = True
        if self.n > 1:
            pool = self._start()
            # while no worker is idle, each submission starts one more process, up to n
            for _ in range(self.n):
                pool.submit(int)
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.close(wait=kind is None)

    def close(self, wait: bool = True) -> None:
        """Stop the workers (the items not started are dropped; with ``wait`` False the running
        ones are not waited for either)."""
        self._open = False
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if not wait:
            for proc in list(getattr(pool, "_processes", {}).values()):
                try:
                    proc.kill()
                except (OSError, AttributeError):
                    pass
        pool.shutdown(wait=True, cancel_futures=True)

    @property
    def pids(self) -> tuple[int, ...]:
        """Process ids of the running workers (empty in one-process mode)."""
        if self._pool is None:
            return ()
        return tuple(p.pid for p in getattr(self._pool, "_processes", {}).values() if p.pid)

    def _start(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.n, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_worker_start, initargs=(os.getpid(), self.preload))
        return self._pool

    def _dropped(self) -> None:
        self._pool = None

    # -- maps -------------------------------------------------------------------------------

    def map_async(self, fn: Callable, items: Sequence, *, context: Any = None) -> Pending:
        """Start ``[fn(x) for x in items]`` (``fn(x, context)`` with a context) and return at
        once: the caller goes on with work of its own and collects with ``.result()``. In
        one-process mode (or for a single item) the map runs here, when ``.result()`` is called.

        The context is what every item needs (the tubes the bars land on): it is pickled once
        and unpickled once per worker and map, and whatever the worker caches on it serves all
        the items that worker gets. ``fn`` and the items must be picklable; an exception raised
        by ``fn`` is raised by ``.result()``.
        """
        items = list(items)
        if self.n <= 1 or len(items) <= 1 or not self._open:
            if not self._open and self.n > 1:
                raise InputError("Workers used outside its 'with' block; open it with 'with Workers() as workers:'")
            return Pending(compute=lambda: _apply(fn, items, context))
        pool = self._start()
        blob = None if context is None else pickle.dumps(context, protocol=pickle.HIGHEST_PROTOCOL)
        token = next(_TOKENS)
        count = min(len(items), CHUNKS_PER_WORKER * self.n)
        bounds = [round(k * len(items) / count) for k in range(count + 1)]
        futures = [pool.submit(_run_chunk, fn, token, blob, items[a:b]) for a, b in zip(bounds, bounds[1:])]
        return Pending(futures, on_broken=self._dropped)

    def map(self, fn: Callable, items: Sequence, *, context: Any = None) -> list:
        """:meth:`map_async`, waited for."""
        return self.map_async(fn, items, context=context).result()

    def __repr__(self) -> str:
        return f"Workers({self.n}{', open' if self._open else ''})"
