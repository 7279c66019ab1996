"""No two solids share steel: the STEP file read back, every pair of solids whose boxes touch
intersected with OCC (BRepAlgoAPI_Common), on the example and on a build from a second
recording of the shared data (an everyday movement, not the bundled jump). Pairs whose faces'
boxes never meet are not intersected (tests/_solids.py: they cannot share volume)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fabkernel.export import read_step

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
HDM = ROOT.parent / "shared" / "data" / "mocap" / "HDM_mm_01-02_03_120.c3d"
#: the most two solids may share (mm^3): booleans of touching faces leave slivers of this order
SHARED_MAX_MM3 = 1.0


def _shared(volumes: dict) -> list[tuple[str, str, float]]:
    """The pairs that share more than SHARED_MAX_MM3, of ``volumes`` ((name, name) -> mm^3)."""
    return [(a, b, round(v, 1)) for (a, b), v in volumes.items() if v > SHARED_MAX_MM3]


def _shared_in(step: Path, workers) -> list[tuple[str, str, float]]:
    from build123d import Solid

    from _solids import Boxed, shared_volumes

    solids = {name: Boxed(Solid(s.wrapped)) for name, s in read_step(step) if type(s).__name__ == "Solid"}
    return _shared(shared_volumes(solids, workers))


def _build(project, out: Path, workers):
    from fabkernel.designs import run
    from fabkernel.export import write_outputs

    build = run(project, workers=workers)
    write_outputs(build, out, writers=("step",))
    return build


@pytest.fixture(scope="module")
def example(example_built, example_shared):
    return example_built[0], _shared(example_shared)


def _tube(build, part_id: str) -> str:
    return build.model.part(part_id).fabrication.get("tube", part_id) if part_id.startswith("tube-") else part_id


def test_what_shares_steel_is_a_crossing_the_build_reports(example):
    """Nothing shares steel silently: every pair that does is two edge tubes at a crossing that
    a failing finding of rule crossing.unresolved names."""
    build, shared = example
    unresolved = [{p.removeprefix("tube-") for p in f.parts} for f in build.findings_of("crossing.unresolved")]
    assert all(f.severity.value == "fail" for f in build.findings_of("crossing.unresolved"))
    for a, b, _ in shared:
        assert {_tube(build, a), _tube(build, b)} in unresolved, (a, b)


def test_the_example_shares_no_steel(example):
    build, shared = example
    assert not build.findings_of("crossing.unresolved")
    assert shared == []


@pytest.mark.skipif(not HDM.is_file(), reason="the shared recordings are not beside the checkout")
def test_a_second_recording_shares_no_steel(tmp_path, workers):
    from fabkernel.project import load_project

    text = (ROOT / "examples" / "climber.toml").read_text()
    text = text.replace('file = "sample"', f'file = "{HDM}"')
    import re

    text = re.sub(r"start_s = [0-9.]+", "start_s = 10.0", text)
    text = re.sub(r"stop_s = [0-9.]+", "stop_s = 14.0", text)
    # this test measures steel, not the nesting: a short search nests the sheets well enough
    text = re.sub(r"search_iterations = [0-9]+", "search_iterations = 3", text)
    (tmp_path / "hdm.toml").write_text(text)
    build = _build(load_project(tmp_path / "hdm.toml"), tmp_path / "out", workers)
    assert not build.findings_of("crossing.unresolved")
    assert _shared_in(tmp_path / "out" / "model.step", workers) == []
