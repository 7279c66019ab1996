"""Workers as a context the caller owns: results in order, equal to a one-process map; one set of
processes for every map inside the block (the workers' import of the kernel is paid once); a
context travels once per worker and map; errors come back to the caller; nothing runs after the
block, and a bad FABKERNEL_WORKERS is an error, not a traceback."""

from __future__ import annotations

import os

import pytest

from fabkernel.errors import InputError
from fabkernel.parallel import Workers, worker_count


def _scaled(x, k):
    return (x * k["factor"], os.getpid(), id(k))


def _pid(_x):
    return os.getpid()


def _refuse_odd(x):
    if x % 2:
        raise InputError(f"odd item {x}")
    return x


@pytest.fixture(scope="module")
def two():
    with Workers(2, preload=()) as w:
        yield w


def test_map_with_context_matches_serial_and_shares_the_context(two):
    items = list(range(40))
    par = two.map(_scaled, items, context={"factor": 3})
    ser = Workers(1).map(_scaled, items, context={"factor": 3})
    assert [r[0] for r in par] == [r[0] for r in ser] == [3 * x for x in items]
    pids = {r[1] for r in par}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert {r[1] for r in ser} == {os.getpid()}  # one worker: everything here
    # one unpickled context per worker for the whole map, not one per item or chunk
    for pid in pids:
        assert len({r[2] for r in par if r[1] == pid}) == 1


def test_the_processes_are_kept_between_maps(two):
    first = set(two.map(_pid, range(16)))
    second = set(two.map(_pid, range(16)))
    assert os.getpid() not in first
    # the same two processes serve both maps (a pool per map would bring two new ones)
    assert len(first | second) <= 2 and set(two.pids) >= first | second


def test_errors_reach_the_caller(two):
    with pytest.raises(InputError, match="odd item 1"):
        two.map(_refuse_odd, [0, 1, 2, 3])
    with pytest.raises(InputError, match="odd item 1"):
        Workers(1).map(_refuse_odd, [0, 1, 2, 3])
    # and the workers still work afterwards
    assert two.map(_refuse_odd, [0, 2, 4]) == [0, 2, 4]


def test_async_map_returns_at_once_and_collects_later(two):
    pending = two.map_async(_scaled, list(range(10)), context={"factor": 2})
    assert [r[0] for r in pending.result()] == [2 * x for x in range(10)]
    assert pending.result() is pending.result()
    lazy = Workers(1).map_async(_scaled, list(range(3)), context={"factor": 5})
    assert [r[0] for r in lazy.result()] == [0, 5, 10]
    dropped = Workers(1).map_async(_scaled, list(range(3)), context={"factor": 5})
    dropped.cancel()
    assert dropped.result() == []


def test_a_map_followed_by_a_step_of_its_own(two):
    """then(): the step runs on the map's results once they are asked for; cancelling the
    follower drops the map under it too."""
    seen = []
    follow = two.map_async(_scaled, list(range(6)), context={"factor": 3}).then(lambda rs: seen.append(1) or [r[0] for r in rs])
    assert not seen  # nothing asked yet
    assert follow.result() == [3 * x for x in range(6)] and seen == [1]
    under = Workers(1).map_async(_scaled, list(range(3)), context={"factor": 5})
    over = under.then(lambda rs: rs[:1])
    over.cancel()
    assert over.result() == [] and under.result() == []


def test_leaving_the_block_stops_the_workers():
    import time

    with Workers(2, preload=()) as w:
        pids = set(w.map(_pid, range(8)))
    assert pids and not w.pids
    deadline = time.monotonic() + 10
    alive = pids
    while alive and time.monotonic() < deadline:
        alive = {p for p in pids if os.path.exists(f"/proc/{p}")}
        time.sleep(0.05)
    assert not alive
    with pytest.raises(InputError, match="outside its 'with' block"):
        w.map(_pid, range(4))


@pytest.mark.parametrize("raw", ["abc", "-1", "1.5", "two"])
def test_bad_worker_count_from_the_environment(monkeypatch, raw):
    monkeypatch.setenv("FABKERNEL_WORKERS", raw)
    with pytest.raises(InputError, match="FABKERNEL_WORKERS"):
        worker_count()


def test_worker_count_from_the_environment(monkeypatch):
    monkeypatch.setenv("FABKERNEL_WORKERS", "1")
    assert worker_count() == 1 and Workers().n == 1
    monkeypatch.setenv("FABKERNEL_WORKERS", "0")
    assert worker_count() == (os.cpu_count() or 1)
    assert worker_count(3) == 3
