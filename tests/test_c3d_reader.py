"""read_c3d: the two real recordings, synthetic files in the three processor formats, bad files,
and the child-process safety net (a crash or a hang inside the reader becomes a C3DError)."""

from __future__ import annotations

import os
import signal
import struct
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import mocap_dir
from fabkernel.errors import C3DError, FabError
from fabkernel.motion import c3d as c3dmod
from fabkernel.motion.c3d import RawC3D, read_c3d, validate_c3d


MOCAP = mocap_dir()
CMU = MOCAP / "85_02.c3d"
HDM = MOCAP / "HDM_mm_01-02_03_120.c3d"

needs_cmu = pytest.mark.skipif(not CMU.is_file(), reason=f"sample recording {CMU} is absent")
needs_hdm = pytest.mark.skipif(not HDM.is_file(), reason=f"sample recording {HDM} is absent")

# the 41 markers of the Vicon set both recordings use, in the order 85_02.c3d stores them
VICON_41 = (
    "LFWT RFWT LBWT RBWT LTHI LKNE LSHN LANK LHEE LMT5 LTOE RTHI RKNE RSHN RANK RHEE RMT5 RTOE "
    "CLAV STRN C7 T10 RBAC LFHD RFHD LBHD RBHD LSHO LUPA LELB LFRM LWRA LWRB LFIN RSHO RUPA "
    "RELB RFRM RWRA RWRB RFIN"
).split()


# --------------------------------------------------------------------------------------------
# helpers


def _params(b: bytes) -> dict:
    """(GROUP, NAME) -> (record position, data position, type, dims) of an Intel C3D file."""
    poff = (b[0] - 1) * 512
    pos = poff + 4
    groups, found = {}, []
    while True:
        nchar = struct.unpack_from("b", b, pos)[0]
        if nchar == 0:
            break
        gid = struct.unpack_from("b", b, pos + 1)[0]
        n = abs(nchar)
        name = b[pos + 2 : pos + 2 + n].decode()
        at = pos + 2 + n
        nxt = struct.unpack_from("<H", b, at)[0]
        if gid < 0:
            groups[-gid] = name
        else:
            ptype = struct.unpack_from("b", b, at + 2)[0]
            ndim = b[at + 3]
            found.append((gid, name, pos, at + 4 + ndim, ptype, tuple(b[at + 4 : at + 4 + ndim])))
        if nxt == 0:
            break
        pos = at + nxt
    return {(groups[g], name): rest for g, name, *rest in found}


def _copy(src: Path, dst: Path, patch=None) -> Path:
    b = bytearray(src.read_bytes())
    if patch is not None:
        b = patch(b) or b
    dst.write_bytes(bytes(b))
    return dst


def _set_i16(b: bytearray, group: str, name: str, value: int) -> None:
    _, data, ptype, _ = _params(bytes(b))[(group, name)]
    assert ptype == 2
    struct.pack_into("<h", b, data, value)


def _set_header_word(b: bytearray, word: int, value: int) -> None:
    """Set 1-based header word ``word`` (C3D numbering: word 2 = points, 5 = last frame)."""
    struct.pack_into("<H", b, 2 * (word - 1), value)


def _raises(path: Path, *fragments: str, **kw) -> C3DError:
    with pytest.raises(C3DError) as info:
        read_c3d(path, **kw)
    err = info.value
    msg = str(err)
    assert msg.startswith(f"{path}: "), msg
    assert err.path == path
    assert "\n" not in msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    return err


# --------------------------------------------------------------------------------------------
# the real recordings


@needs_cmu
def test_cmu_recording():
    r = read_c3d(CMU)
    assert isinstance(r, RawC3D)
    assert r.path == CMU
    assert r.rate_hz == 120.0
    assert r.units == "mm"
    assert r.positions.shape == (810, 41, 3)
    assert r.residuals.shape == (810, 41)
    assert r.positions.dtype == np.float64 and r.residuals.dtype == np.float64
    assert r.first_frame == 1
    assert r.label_prefixes == ("Male:",)
    assert r.labels == tuple("Male:" + m for m in VICON_41)
    assert len(r.descriptions) == 41 and r.descriptions[0] == "Left front waist"
    # an acrobatic jump: the feet reach 2 m, in millimetres
    z = r.positions[..., 2]
    assert 1500.0 < np.nanmax(z) < 3500.0
    assert np.nanmin(z) > -200.0


@needs_hdm
def test_hdm_recording():
    r = read_c3d(HDM)
    assert r.rate_hz == 120.0
    assert r.units == "mm"
    assert r.positions.shape == (3990, 44, 3)
    assert r.residuals.shape == (3990, 44)
    assert r.label_prefixes == ("meinard:",)
    assert r.labels[:3] == ("*0", "*1", "*2")
    assert sorted(r.labels[3:]) == sorted("meinard:" + m for m in VICON_41)
    assert r.descriptions == ()
    assert r.first_frame == 1


@pytest.mark.parametrize(
    "src", [pytest.param(CMU, marks=needs_cmu), pytest.param(HDM, marks=needs_hdm)]
)
def test_isolated_read_equals_direct_read_and_ezc3d(src):
    a = read_c3d(src)
    b = read_c3d(src, isolate=False)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.residuals.tobytes() == b.residuals.tobytes()
    assert (a.rate_hz, a.units, a.labels, a.first_frame, a.label_prefixes, a.descriptions) == (
        b.rate_hz, b.units, b.labels, b.first_frame, b.label_prefixes, b.descriptions
    )
    import ezc3d  # the reference the values must match exactly

    c = ezc3d.c3d(str(src))
    pts = c["data"]["points"]
    np.testing.assert_array_equal(a.positions, pts[:3].transpose(2, 1, 0))
    np.testing.assert_array_equal(a.residuals, c["data"]["meta_points"]["residuals"][0].T)
    assert list(a.labels) == c["parameters"]["POINT"]["LABELS"]["value"]


@needs_cmu
def test_arrays_are_read_only_and_record_frozen():
    r = read_c3d(CMU)
    with pytest.raises(ValueError):
        r.positions[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        r.residuals[0, 0] = 1.0
    with pytest.raises(AttributeError):
        r.rate_hz = 60.0  # type: ignore[misc]


@needs_cmu
def test_validate_reports_layout():
    lay = validate_c3d(CMU)
    assert (lay.n_frames, lay.n_points, lay.processor) == (810, 41, "intel")
    assert lay.is_float and lay.data_start == 19
    assert lay.data_bytes == 810 * 41 * 16
    assert lay.get("POINT", "LABELS").dims == (32, 41)


# --------------------------------------------------------------------------------------------
# synthetic files: Intel, DEC and MIPS, and more than 255 points (POINT:LABELS2)


def _dec_float(v: float) -> bytes:
    i = struct.pack("<f", v * 4.0)
    return bytes((i[2], i[3], i[0], i[1]))


def make_c3d(
    path: Path, n_points: int, n_frames: int, processor: str = "intel", rate=100.0, empty_rate=False
):
    end = ">" if processor == "mips" else "<"

    def i16(v):
        return struct.pack(end + "h", v)

    def f32(v):
        return _dec_float(v) if processor == "dec" else struct.pack(end + "f", v)

    def group(gid, name):
        return bytes([len(name), (-gid) & 0xFF]) + name.encode() + i16(3) + b"\x00"

    def param(gid, name, ptype, dims, data):
        body = bytes([ptype & 0xFF, len(dims)]) + bytes(dims) + data + b"\x00"
        return bytes([len(name), gid]) + name.encode() + i16(2 + len(body)) + body

    def chars(strings, width):
        return b"".join(s.encode().ljust(width) for s in strings)

    labels = [f"P{i}" for i in range(n_points)]
    recs = [group(1, "POINT"), group(2, "ANALOG")]

    def params(data_start):
        out = [
            param(1, "USED", 2, (), i16(n_points)),
            param(1, "FRAMES", 2, (), i16(n_frames)),
            param(1, "DATA_START", 2, (), i16(data_start)),
            param(1, "SCALE", 4, (), f32(-1.0)),
            param(1, "RATE", 4, (0,), b"") if empty_rate else param(1, "RATE", 4, (), f32(rate)),
            param(1, "UNITS", -1, (2,), b"mm"),
        ]
        for k in range(0, n_points, 255):
            chunk = labels[k : k + 255]
            name = "LABELS" if k == 0 else f"LABELS{k // 255 + 1}"
            out.append(param(1, name, -1, (8, len(chunk)), chars(chunk, 8)))
        out += [param(2, "USED", 2, (), i16(0)), param(2, "RATE", 4, (), f32(0.0))]
        return b"".join(recs + out) + b"\x00\x00"

    body = params(0)
    n_blocks = -(-(4 + len(body)) // 512)
    data_start = 2 + n_blocks
    body = params(data_start)
    proc = {"intel": 84, "dec": 85, "mips": 86}[processor]
    psec = (bytes([1, 0x50, n_blocks, proc]) + body).ljust(n_blocks * 512, b"\x00")

    head = bytearray(512)
    head[0], head[1] = 2, 0x50
    words = ((2, n_points), (3, 0), (4, 1), (5, n_frames), (6, 0), (9, data_start), (10, 0))
    for word, value in words:
        head[2 * (word - 1) : 2 * word] = struct.pack(end + "H", value)
    head[12:16] = f32(-1.0)
    head[20:24] = f32(rate)

    xyz = np.empty((n_frames, n_points, 3))
    xyz[..., 0] = np.arange(n_frames)[:, None] * 1.5
    xyz[..., 1] = 0.5 - 2.25 * np.arange(n_points)[None, :]  # never -0.0, which DEC lacks
    xyz[..., 2] = 1000.0 + np.arange(n_frames)[:, None] + 0.125 * np.arange(n_points)[None, :]
    data = bytearray()
    for f in range(n_frames):
        for p in range(n_points):
            data += b"".join(f32(v) for v in xyz[f, p]) + b"\x00\x00\x00\x00"
    path.write_bytes(bytes(head) + psec + bytes(data))
    return xyz, labels


def test_synthetic_intel_with_more_than_255_points(tmp_path):
    xyz, labels = make_c3d(tmp_path / "wide.c3d", n_points=300, n_frames=3)
    r = read_c3d(tmp_path / "wide.c3d")
    assert r.positions.shape == (3, 300, 3)
    assert r.labels == tuple(labels)  # POINT:LABELS (255) then POINT:LABELS2 (45)
    assert r.labels[255] == "P255"
    np.testing.assert_array_equal(r.positions, xyz)
    assert r.rate_hz == 100.0 and r.units == "mm"
    assert not r.residuals.any()


def test_synthetic_dec_file_is_decoded(tmp_path):
    xyz, labels = make_c3d(tmp_path / "dec.c3d", n_points=4, n_frames=5, processor="dec", rate=60.0)
    lay = validate_c3d(tmp_path / "dec.c3d")
    assert lay.processor == "dec" and lay.rate_hz == 60.0 and lay.scale == -1.0
    r = read_c3d(tmp_path / "dec.c3d")
    assert r.rate_hz == 60.0
    assert r.labels == tuple(labels)
    np.testing.assert_array_equal(r.positions, xyz)


def test_synthetic_mips_file_is_parsed_then_refused(tmp_path):
    make_c3d(tmp_path / "mips.c3d", n_points=4, n_frames=5, processor="mips", rate=50.0)
    lay = validate_c3d(tmp_path / "mips.c3d")  # the validator understands big-endian files
    assert (lay.processor, lay.n_points, lay.n_frames, lay.rate_hz) == ("mips", 4, 5, 50.0)
    _raises(tmp_path / "mips.c3d", "MIPS (big-endian)", "convert it to Intel")


# --------------------------------------------------------------------------------------------
# bad files


def test_missing_file(tmp_path):
    err = _raises(tmp_path / "nowhere.c3d", "file not found")
    assert isinstance(err, FabError) and isinstance(err, ValueError)


def test_folder_is_not_a_file(tmp_path):
    d = tmp_path / "take.c3d"
    d.mkdir()
    _raises(d, "is a folder")


def test_text_file_renamed(tmp_path):
    p = tmp_path / "notes.c3d"
    p.write_text("Motion capture session notes\nsubject: Male\n" * 20)
    _raises(p, "not a C3D file", "0x6F", "0x50")


def test_empty_file(tmp_path):
    p = tmp_path / "empty.c3d"
    p.write_bytes(b"")
    _raises(p, "empty", "0 bytes")


@needs_cmu
def test_truncated_in_header(tmp_path):
    p = tmp_path / "cut.c3d"
    p.write_bytes(CMU.read_bytes()[:300])
    _raises(p, "truncated", "300 bytes", "header")


@needs_cmu
def test_truncated_in_parameters(tmp_path):
    p = tmp_path / "cut.c3d"
    p.write_bytes(CMU.read_bytes()[:3000])
    _raises(p, "truncated", "parameter section", "blocks 2-18", "3,000 bytes")


@needs_cmu
def test_truncated_in_data(tmp_path):
    b = CMU.read_bytes()
    p = tmp_path / "cut.c3d"
    p.write_bytes(b[:-1000])
    # 810 frames x 41 points x 4 floats = 531,360 bytes; the data section starts at byte 9,216
    _raises(
        p, "truncated: the data section needs 531,360 bytes for 810 frames of 41 points "
        "but the file ends after 530,360"
    )


@needs_hdm
def test_truncated_by_one_byte(tmp_path):
    p = tmp_path / "cut.c3d"
    p.write_bytes(HDM.read_bytes()[:-1])
    _raises(p, "truncated", "3,990 frames of 44 points")


@needs_cmu
def test_header_claiming_zero_frames(tmp_path):
    p = _copy(CMU, tmp_path / "zero.c3d", lambda b: _set_header_word(b, 5, 0))
    _raises(p, "zero frames", "1..0")


@needs_cmu
def test_parameters_claiming_zero_frames(tmp_path):
    def patch(b):
        _set_header_word(b, 5, 0)
        _set_header_word(b, 4, 0)
        _set_i16(b, "POINT", "FRAMES", 0)

    p = _copy(CMU, tmp_path / "zero.c3d", patch)
    _raises(p, "zero frames", "POINT:FRAMES is 0")


@needs_cmu
def test_zero_points(tmp_path):
    def patch(b):
        _set_header_word(b, 2, 0)
        _set_i16(b, "POINT", "USED", 0)

    p = _copy(CMU, tmp_path / "nopoints.c3d", patch)
    _raises(p, "no point data", "0 points")


@needs_cmu
def test_header_and_parameters_disagree_on_points(tmp_path):
    p = _copy(CMU, tmp_path / "disagree.c3d", lambda b: _set_header_word(b, 2, 40))
    _raises(p, "header says 40 points but POINT:USED says 41")


@needs_hdm
def test_garbage_parameter_section(tmp_path):
    def patch(b):
        rng = np.random.default_rng(7)
        b[516 : 512 + 8 * 512] = rng.integers(0, 256, 8 * 512 - 4, dtype=np.uint8).tobytes()

    p = _copy(HDM, tmp_path / "garbage.c3d", patch)
    _raises(p, "malformed parameter")


@needs_hdm
def test_parameter_section_of_0xff(tmp_path):
    def patch(b):
        b[516 : 512 + 8 * 512] = b"\xff" * (8 * 512 - 4)

    p = _copy(HDM, tmp_path / "ff.c3d", patch)
    _raises(p, "malformed parameter section", "byte 516", "unreadable name")


@needs_cmu
def test_unknown_processor_type(tmp_path):
    def patch(b):
        b[512 + 3] = 99

    p = _copy(CMU, tmp_path / "proc.c3d", patch)
    _raises(p, "processor type 99 is unknown")


@needs_cmu
def test_character_parameter_without_dimensions(tmp_path):
    # ezc3d indexes an empty dimension list for this one (it crashes); the validator refuses it
    def patch(b):
        pos, data, ptype, dims = _params(bytes(b))[("POINT", "UNITS")]
        b[data - 1 - len(dims)] = 0

    p = _copy(CMU, tmp_path / "units.c3d", patch)
    _raises(p, "character parameter UNITS has no dimensions")


@needs_cmu
def test_parameter_dimensions_larger_than_the_section(tmp_path):
    # 255 x 255 labels of 255 characters: ezc3d would try to read 16 MB of phantom strings
    def patch(b):
        pos, data, ptype, dims = _params(bytes(b))[("POINT", "LABELS")]
        b[data - 2] = 255
        b[data - 1] = 255

    p = _copy(CMU, tmp_path / "dims.c3d", patch)
    _raises(p, "parameter LABELS declares", "more than fits")


def test_empty_scalar_parameter(tmp_path):
    # POINT:RATE with zero values: ezc3d reads element [0] of an empty vector
    make_c3d(tmp_path / "rate.c3d", n_points=4, n_frames=5, empty_rate=True)
    _raises(tmp_path / "rate.c3d", "POINT:RATE", "holds 0 value(s), at least 1 needed")


@needs_cmu
def test_data_start_inside_parameters(tmp_path):
    p = _copy(CMU, tmp_path / "start.c3d", lambda b: _set_header_word(b, 9, 5))
    _raises(p, "data section is said to start at block 5")


# --------------------------------------------------------------------------------------------
# the safety net


def _segfault(path, conn):
    os.kill(os.getpid(), signal.SIGSEGV)


def _sleep(path, conn):
    time.sleep(60)


def _exit_quietly(path, conn):
    os._exit(3)


@needs_cmu
def test_child_crash_becomes_c3derror(monkeypatch):
    monkeypatch.setattr(c3dmod, "_child_main", _segfault)
    t = time.perf_counter()
    _raises(CMU, "the C3D reader crashed", "SIGSEGV", "signal 11", "malformed")
    assert time.perf_counter() - t < 10.0


@needs_cmu
def test_child_hang_becomes_timeout(monkeypatch):
    monkeypatch.setattr(c3dmod, "_child_main", _sleep)
    t = time.perf_counter()
    _raises(CMU, "did not finish within 0.5 s", timeout=0.5)
    assert time.perf_counter() - t < 10.0


@needs_cmu
def test_child_exit_without_answer(monkeypatch):
    monkeypatch.setattr(c3dmod, "_child_main", _exit_quietly)
    _raises(CMU, "stopped (exit code 3)")


def _ezc3d_refuses(path):
    raise RuntimeError("Bad c3d formatting")


@needs_cmu
@pytest.mark.parametrize("isolate", [True, False])
def test_reader_exception_becomes_c3derror(monkeypatch, isolate):
    monkeypatch.setattr(c3dmod, "_ezc3d_arrays", _ezc3d_refuses)
    _raises(CMU, "rejected this file", "Bad c3d formatting", isolate=isolate)


def _ezc3d_short(path):
    return {"rate": 120.0}, np.zeros((800, 41, 3)), np.zeros((800, 41))


@needs_cmu
def test_reader_returning_fewer_frames_is_refused(monkeypatch):
    monkeypatch.setattr(c3dmod, "_ezc3d_arrays", _ezc3d_short)
    _raises(CMU, "found 800 frames of 41 points", "say 810 frames", isolate=False)


@needs_cmu
def test_spawn_fallback_when_fork_is_missing(monkeypatch):
    expected = read_c3d(CMU, isolate=False)
    monkeypatch.delattr(os, "fork")
    r = read_c3d(CMU)
    assert r.positions.tobytes() == expected.positions.tobytes()
    assert r.labels == expected.labels


def _shape_in_worker(path):
    return read_c3d(path).positions.shape


@needs_cmu
def test_isolated_read_works_inside_a_pool_worker():
    # pool workers are daemonic processes, which multiprocessing.Process refuses to start from
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply(_shape_in_worker, (CMU,)) == (810, 41, 3)
