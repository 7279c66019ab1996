"""One pool of worker processes for the whole session, shared by every parallel stage.

The kernel work of one part does not depend on another's and OCC holds the GIL, so processes
are the way to use the cores. Starting one is expensive: a fresh interpreter spends about 4 s
importing build123d and OCP before it can make a single solid, which used to be paid again by
every stage of every build (the tubes' pool, then the bars' pool). The pool here is made once,
on first use, and kept until the interpreter exits; :func:`start_workers` launches it early so
that the workers import the kernel while the caller is still busy with the stages before.

Workers are *spawned*, not forked: build123d runs every boolean on OCC's thread pool, and a
child forked from a process whose pool has run waits forever on threads it does not have
(seen: a rebuild hanging in its first saddle cut). Results come back pickled (build123d shapes
pickle through BRep). A script that builds in parallel needs the usual
``if __name__ == "__main__"``.
"""

from __future__ import annotations

import atexit
import itertools
import os
import pickle
from typing import Any, Callable

#: the session's pool and its number of workers, made by _pool on first use
_POOL: tuple[Any, int] | None = None
#: per worker process: the context of the map under way, by its token (only the latest is kept)
_CONTEXT: dict[int, Any] = {}
_TOKENS = itertools.count(1)
_EXIT_HOOKED = False
#: a map sends its items in up to this many chunks per worker: enough to even out parts of
#: unequal cost, few enough that the context travels only a few times
CHUNKS_PER_WORKER = 8


def worker_count(workers: int | None = None) -> int:
    """``workers``, else the environment variable FABKERNEL_WORKERS, else the machine's cores."""
    if workers is None:
        workers = int(os.environ.get("FABKERNEL_WORKERS", "0")) or os.cpu_count() or 1
    return max(1, int(workers))


def _import_kernel() -> None:
    """Worker initialiser: the modules every task needs, loaded before the first task arrives."""
    import build123d  # noqa: F401

    import fabkernel.parts  # noqa: F401


def _pool(workers: int):
    global _POOL, _EXIT_HOOKED
    if _POOL is not None and _POOL[1] == workers:
        return _POOL[0]
    shutdown()
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_import_kernel)
    if not _EXIT_HOOKED:
        # stopped before the interpreter tears its modules down (else the executor's own
        # clean-up runs too late and complains)
        atexit.register(shutdown)
        _EXIT_HOOKED = True
    _POOL = (pool, workers)
    return pool


def start_workers(workers: int | None = None) -> None:
    """Launch the pool's workers now, so that they import the kernel in the background."""
    n = worker_count(workers)
    if n <= 1:
        return
    pool = _pool(n)
    # while no worker is idle, each submission starts one more process, up to the pool's size
    for _ in range(n):
        pool.submit(int)


def shutdown() -> None:
    """Stop the session's workers (they are also stopped when the interpreter exits)."""
    global _POOL
    if _POOL is not None:
        _POOL[0].shutdown(wait=True, cancel_futures=True)
        _POOL = None


def _apply(fn: Callable, items: list, context: Any) -> list:
    return [fn(x) for x in items] if context is None else [fn(x, context) for x in items]


def _run_chunk(fn: Callable, token: int, blob: bytes | None, chunk: list) -> list:
    if blob is not None and token not in _CONTEXT:
        _CONTEXT.clear()
        _CONTEXT[token] = pickle.loads(blob)
    return _apply(fn, chunk, None if blob is None else _CONTEXT[token])


class Pending:
    """A map under way on the workers (see :func:`parallel_map_async`); :meth:`result` waits."""

    def __init__(self, futures=(), compute: Callable[[], list] | None = None):
        self._futures = list(futures)
        self._compute = compute
        self._results: list | None = None

    def result(self) -> list:
        from concurrent.futures.process import BrokenProcessPool

        if self._results is None:
            if self._compute is not None:
                self._results = self._compute()
            else:
                try:
                    self._results = [r for f in self._futures for r in f.result()]
                except BrokenProcessPool:
                    _drop_broken_pool()
                    raise
        return self._results

    def cancel(self) -> None:
        """Drop the items no worker has started (when the caller failed and will not wait)."""
        for f in self._futures:
            f.cancel()
        self._compute = None
        self._results = []


def parallel_map_async(fn: Callable, items: list, *, context: Any = None, workers: int | None = None) -> Pending:
    """Start :func:`parallel_map` and return at once: the caller goes on with work of its own
    while the workers run, and collects the results with ``.result()``. With one worker the
    map runs in this process, when ``.result()`` is called."""
    items = list(items)
    n = worker_count(workers)
    if n <= 1 or len(items) <= 1:
        return Pending(compute=lambda: _apply(fn, items, context))
    pool = _pool(n)
    blob = None if context is None else pickle.dumps(context, protocol=pickle.HIGHEST_PROTOCOL)
    token = next(_TOKENS)
    count = min(len(items), CHUNKS_PER_WORKER * n)
    bounds = [round(k * len(items) / count) for k in range(count + 1)]
    return Pending([pool.submit(_run_chunk, fn, token, blob, items[a:b]) for a, b in zip(bounds, bounds[1:])])


def parallel_map(fn: Callable, items: list, *, context: Any = None, workers: int | None = None) -> list:
    """``[fn(x) for x in items]``, or ``[fn(x, context) ...]`` when a context is given, on up to
    ``workers`` processes of the session's pool (see :func:`worker_count`; 1 runs here).

    The context is what every item needs (the tubes the bars land on): it is pickled once and
    unpickled once per worker and map, and whatever the worker caches on it (local envelopes)
    serves all the items that worker gets. ``fn`` and the items must be picklable; an exception
    raised by ``fn`` is raised here. A worker that dies (a kernel crash) takes the pool with it:
    the pool is dropped, so the next map starts a fresh one.
    """
    return parallel_map_async(fn, items, context=context, workers=workers).result()


def _drop_broken_pool() -> None:
    global _POOL
    _POOL = None
