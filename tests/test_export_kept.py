"""A write into the folder of the last write keeps the STEP file and the preview when no part
changed (the same shape objects), and writes them again whenever anything they show changed,
or the file on disk is not the one written. What is kept is read back with OCC's reader."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest

from fabkernel.designs import BuildCache
from fabkernel.export import read_step, write_outputs
from fabkernel.model import Model, Part


@dataclass
class _Build:
    """What write_outputs reads of a Build for the STEP writer."""

    model: Model
    checked: frozenset = field(default_factory=frozenset)
    writers: tuple = ("step",)


def _build(height: float = 20.0) -> _Build:
    from build123d import Box, Cylinder, Pos

    parts = (Part("block-1", "frame", "S235", (Pos(-200, 0, 0) * Box(100, 50, height)).solid(), colour=(0.9, 0.1, 0.1)),
             Part("post-1", "node", "S355", Cylinder(30, 80).solid(), colour=(0.1, 0.2, 0.9)))
    return _Build(Model("kept", parts), frozenset(p.id for p in parts))


def _write(build, out: Path, cache, lines=None):
    return write_outputs(build, out, cache=cache, progress=(lines.append if lines is not None else None))


def _volumes(step: Path) -> dict[str, float]:
    return {name: s.Volume() for name, s in read_step(step)}


def test_an_unchanged_model_keeps_its_step_file(tmp_path):
    cache, out = BuildCache(), tmp_path / "out"
    build = _build()
    first = _write(build, out, cache)["step"]
    inode = first.stat().st_ino
    lines: list[str] = []
    again = _write(replace(build), out, cache, lines)["step"]  # a new Build of the same parts
    assert again.stat().st_ino == inode  # linked from the last write, not written
    assert any(line.startswith("step: kept") for line in lines), lines
    vols = _volumes(again)
    assert vols.keys() == {"block-1", "post-1"}
    assert vols["block-1"] == pytest.approx(100 * 50 * 20, rel=1e-9)


def test_a_changed_part_writes_the_step_file_again(tmp_path):
    cache, out = BuildCache(), tmp_path / "out"
    build = _build()
    _write(build, out, cache)
    taller = _build(height=30.0)
    # the same ids, families and colours; one shape is another object (and another block)
    changed = replace(build, model=Model("kept", (taller.model.parts[0], build.model.parts[1])))
    lines: list[str] = []
    step = _write(changed, out, cache, lines)["step"]
    assert not any(line.startswith("step: kept") for line in lines)
    assert _volumes(step)["block-1"] == pytest.approx(100 * 50 * 30, rel=1e-9)


def test_a_new_colour_writes_the_step_file_again(tmp_path):
    cache, out = BuildCache(), tmp_path / "out"
    build = _build()
    first = _write(build, out, cache)["step"]
    inode = first.stat().st_ino
    recoloured = replace(build, model=Model("kept", (replace(build.model.parts[0], colour=(0.0, 1.0, 0.0)),
                                                     build.model.parts[1])))
    assert _write(recoloured, out, cache)["step"].stat().st_ino != inode


def test_a_file_changed_on_disk_is_written_again(tmp_path):
    cache, out = BuildCache(), tmp_path / "out"
    build = _build()
    step = _write(build, out, cache)["step"]
    with open(step, "ab") as fh:  # someone appended to it
        fh.write(b"\n")
    lines: list[str] = []
    step = _write(build, out, cache, lines)["step"]
    assert not any(line.startswith("step: kept") for line in lines)
    assert _volumes(step)["post-1"] > 0
    os.remove(step.parent / "model.step")
    assert _write(build, out, cache)["step"].is_file()  # and when it is gone


def test_another_folder_is_written(tmp_path):
    cache = BuildCache()
    build = _build()
    first = _write(build, tmp_path / "a", cache)["step"]
    second = _write(build, tmp_path / "b", cache)["step"]
    assert second.stat().st_ino != first.stat().st_ino and first.is_file()
