"""The session's worker pool: results in order, equal to a serial map; one pool for every map
(the workers' import of the kernel is paid once); a context travels once per worker and map;
errors come back to the caller."""

from __future__ import annotations

import os

import pytest

from fabkernel.errors import InputError
from fabkernel.parallel import parallel_map, parallel_map_async


def _scaled(x, k):
    return (x * k["factor"], os.getpid(), id(k))


def _pid(_x):
    return os.getpid()


def _refuse_odd(x):
    if x % 2:
        raise InputError(f"odd item {x}")
    return x


def test_map_with_context_matches_serial_and_shares_the_context():
    items = list(range(40))
    par = parallel_map(_scaled, items, context={"factor": 3}, workers=2)
    ser = parallel_map(_scaled, items, context={"factor": 3}, workers=1)
    assert [r[0] for r in par] == [r[0] for r in ser] == [3 * x for x in items]
    pids = {r[1] for r in par}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    # one unpickled context per worker for the whole map, not one per item or chunk
    for pid in pids:
        assert len({r[2] for r in par if r[1] == pid}) == 1


def test_the_pool_is_kept_between_maps():
    first = set(parallel_map(_pid, range(16), workers=2))
    second = set(parallel_map(_pid, range(16), workers=2))
    assert os.getpid() not in first
    # the same two processes serve both maps (a pool per map would bring two new ones)
    assert len(first | second) <= 2


def test_errors_reach_the_caller():
    with pytest.raises(InputError, match="odd item 1"):
        parallel_map(_refuse_odd, [0, 1, 2, 3], workers=2)
    with pytest.raises(InputError, match="odd item 1"):
        parallel_map(_refuse_odd, [0, 1, 2, 3], workers=1)
    # and the pool still works afterwards
    assert parallel_map(_refuse_odd, [0, 2, 4], workers=2) == [0, 2, 4]


def test_async_map_returns_at_once_and_collects_later():
    pending = parallel_map_async(_scaled, list(range(10)), context={"factor": 2}, workers=2)
    assert [r[0] for r in pending.result()] == [2 * x for x in range(10)]
    assert pending.result() is pending.result()
    lazy = parallel_map_async(_scaled, list(range(3)), context={"factor": 5}, workers=1)
    assert [r[0] for r in lazy.result()] == [0, 5, 10]
    dropped = parallel_map_async(_scaled, list(range(3)), context={"factor": 5}, workers=1)
    dropped.cancel()
    assert dropped.result() == []
