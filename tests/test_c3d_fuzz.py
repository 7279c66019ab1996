"""Fuzzing read_c3d with mutated copies of the real recordings.

Plain ezc3d was seen to die with SIGSEGV or hang on a few percent of such copies. The property:
read_c3d returns a RawC3D whose arrays agree with each other, or raises C3DError -- never another
exception, never a crash, never a hang. A second, stricter property: the pure-Python validator
catches every file that would crash or hang ezc3d, so the child-process safety net never has to.

Mutations are weighted toward the header and the parameter section, since data bytes are just
numbers to ezc3d.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import mocap_dir
from fabkernel.errors import C3DError
from fabkernel.motion.c3d import RawC3D, read_c3d


SOURCES = [mocap_dir() / "85_02.c3d", mocap_dir() / "HDM_mm_01-02_03_120.c3d"]
pytestmark = pytest.mark.skipif(
    not all(p.is_file() for p in SOURCES), reason=f"sample recordings absent from {mocap_dir()}"
)

_CACHE: dict[int, tuple[bytes, list[tuple[int, int]]]] = {}


def _source(i: int) -> tuple[bytes, list[tuple[int, int]]]:
    """The bytes of source ``i`` and the (start, end) of each of its parameter records."""
    if i not in _CACHE:
        b = SOURCES[i].read_bytes()
        pos = (b[0] - 1) * 512 + 4
        recs = []
        while b[pos] != 0:
            n = abs(struct.unpack_from("b", b, pos)[0])
            nxt = struct.unpack_from("<H", b, pos + 2 + n)[0]
            end = pos + 2 + n + nxt if nxt else pos + 2 + n + 8
            recs.append((pos, end))
            if nxt == 0:
                break
            pos = end
        _CACHE[i] = (b, recs)
    return _CACHE[i]


# --------------------------------------------------------------------------------------------
# mutations: each is a tuple interpreted by _apply; positions are fractions (0..65535) of a region

_frac = st.integers(0, 0xFFFF)
_region = st.sampled_from(["header", "params", "params", "params", "file"])
_word_value = st.one_of(
    st.sampled_from([0, 1, 2, 0x7FFF, 0x8000, 0xFFFF, 255, 256]), st.integers(0, 0xFFFF)
)
_byte_value = st.one_of(
    st.sampled_from([0, 1, 0x7F, 0x80, 0xFF, 0x50, 84, 85, 86]), st.integers(0, 255)
)

_mutation = st.one_of(
    st.tuples(st.just("flip"), _region, _frac, st.integers(0, 7)),
    st.tuples(st.just("overwrite"), _region, _frac, st.binary(min_size=1, max_size=48)),
    st.tuples(st.just("truncate"), _region, _frac),
    st.tuples(st.just("header_word"), st.integers(0, 11), _word_value),
    st.tuples(st.just("param_header"), st.integers(0, 3), _byte_value),
    # a field of one parameter record: 0 name length, 1 group id, 2/3 next-offset bytes,
    # then the bytes after the name (type, dimension count, dimensions, data ...)
    st.tuples(st.just("record_byte"), _frac, st.integers(0, 12), _byte_value),
    st.tuples(st.just("record_word"), _frac, st.integers(0, 12), _word_value),
)


def _region_span(b: bytes, region: str) -> tuple[int, int]:
    poff = (b[0] - 1) * 512 if len(b) > 0 else 0
    if region == "header":
        return 0, min(512, len(b))
    if region == "params" and len(b) > poff + 4:
        return poff, min(len(b), poff + b[poff + 2] * 512)
    return 0, len(b)


def _at(span: tuple[int, int], frac: int) -> int:
    lo, hi = span
    return lo + (frac * max(0, hi - lo)) // 0x10000


def _apply(b: bytearray, mutation: tuple, recs: list[tuple[int, int]]) -> bytearray:
    kind = mutation[0]
    if not b:
        return b
    if kind == "flip":
        _, region, frac, bit = mutation
        i = _at(_region_span(b, region), frac)
        if i < len(b):
            b[i] ^= 1 << bit
    elif kind == "overwrite":
        _, region, frac, data = mutation
        i = _at(_region_span(b, region), frac)
        b[i : i + len(data)] = data
    elif kind == "truncate":
        _, region, frac = mutation
        del b[_at(_region_span(b, region), frac) :]
    elif kind == "header_word":
        _, word, value = mutation
        if len(b) >= 2 * word + 2:
            struct.pack_into("<H", b, 2 * word, value)
    elif kind == "param_header":
        _, k, value = mutation
        i = (b[0] - 1) * 512 + k
        if i < len(b):
            b[i] = value
    elif kind in ("record_byte", "record_word"):
        _, frac, field, value = mutation
        start, end = recs[(frac * len(recs)) // 0x10000]
        n = abs(struct.unpack_from("b", b, start)[0]) if start < len(b) else 0
        # fields 0-3 are the record's head; 4.. count from the first byte after the name
        i = start + field if field < 2 else start + 2 + n + (field - 2)
        if kind == "record_byte" and i < len(b):
            b[i] = value
        elif i + 2 <= len(b):
            struct.pack_into("<H", b, i, value)
    return b


# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("c3d_fuzz")


def _check(path: Path) -> None:
    try:
        r = read_c3d(path, timeout=20.0)
    except C3DError as exc:
        msg = str(exc)
        assert msg.startswith(f"{path}: ") and "\n" not in msg
        # the validator must have stopped every file that crashes or hangs ezc3d
        assert "crashed" not in msg and "did not finish" not in msg, msg
        return
    # anything else that escapes (IndexError, struct.error, ...) fails the test by itself
    assert isinstance(r, RawC3D)
    f, p = r.positions.shape[:2]
    assert r.positions.shape == (f, p, 3) and f > 0 and p > 0
    assert r.residuals.shape == (f, p)
    assert r.positions.dtype == np.float64 and r.residuals.dtype == np.float64
    assert not r.positions.flags.writeable and not r.residuals.flags.writeable
    assert len(r.labels) == p
    assert r.rate_hz > 0 and np.isfinite(r.rate_hz)


@settings(
    derandomize=True,
    database=None,
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(src=st.integers(0, 1), mutations=st.lists(_mutation, min_size=1, max_size=4))
def test_mutated_recordings_read_or_raise_c3derror(workdir, src, mutations):
    data, recs = _source(src)
    b = bytearray(data)
    for m in mutations:
        b = _apply(b, m, recs)
    path = workdir / f"mutant_{src}.c3d"
    path.write_bytes(bytes(b))
    _check(path)


@settings(
    derandomize=True,
    database=None,
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    src=st.integers(0, 1),
    frac=_frac,
    field=st.integers(0, 12),
    value=_byte_value,
    second=st.tuples(_frac, st.integers(0, 12), _byte_value),
)
def test_corrupt_parameter_records(workdir, src, frac, field, value, second):
    """One or two bytes of the parameter records changed: the most dangerous place."""
    data, recs = _source(src)
    b = _apply(bytearray(data), ("record_byte", frac, field, value), recs)
    b = _apply(b, ("record_byte",) + second, recs)
    path = workdir / f"record_{src}.c3d"
    path.write_bytes(bytes(b))
    _check(path)


def test_unmutated_sources_pass_the_same_check(workdir):
    for i in range(2):
        path = workdir / f"clean_{i}.c3d"
        path.write_bytes(_source(i)[0])
        _check(path)
        assert read_c3d(path).positions.shape[0] in (810, 3990)
