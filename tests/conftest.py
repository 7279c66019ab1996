"""Shared fixtures: the real recordings in ../shared/data/mocap (FABKERNEL_MOCAP_DIR overrides),
and the benchmark scripts as modules."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest


def mocap_dir() -> Path:
    env = os.environ.get("FABKERNEL_MOCAP_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_benchmark(name: str):
    """A benchmark script as a module (tests reuse its pipelines and baselines); its folder goes
    on sys.path first, as when it runs as a script, so its ``from _common import`` works."""
    if name in sys.modules:
        return sys.modules[name]
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _recording(name: str) -> Path:
    path = mocap_dir() / name
    if not path.is_file():
        pytest.skip(f"recording {path} is absent (set FABKERNEL_MOCAP_DIR)")
    return path


#: Fixtures whose tests read the example's one build: they run in one test process, so that
#: the example is built once per test run however many processes run the tests (xdist).
EXAMPLE_FIXTURES = frozenset({"example_cache", "example_built"})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if EXAMPLE_FIXTURES & set(item.fixturenames):
            item.add_marker(pytest.mark.xdist_group("example"))


@pytest.fixture(scope="session")
def workers():
    """The test session's worker processes (FABKERNEL_WORKERS, else every core), started once
    and handed to every build that asks for them."""
    from fabkernel.designs import WORKER_PRELOAD
    from fabkernel.parallel import Workers

    with Workers(preload=WORKER_PRELOAD) as w:
        yield w


@pytest.fixture(scope="session")
def cmu_path() -> Path:
    return _recording("85_02.c3d")


@pytest.fixture(scope="session")
def hdm_path() -> Path:
    return _recording("HDM_mm_01-02_03_120.c3d")


@pytest.fixture(scope="session")
def cmu(cmu_path):
    from fabkernel.motion import load

    return load(cmu_path)


@pytest.fixture(scope="session")
def hdm(hdm_path):
    from fabkernel.motion import load

    return load(hdm_path)


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "climber.toml"


@pytest.fixture(scope="session")
def example_cache():
    """The stage cache of the example's build, shared by the modules that rebuild from it."""
    from fabkernel.designs import BuildCache

    return BuildCache()


@pytest.fixture(scope="session")
def example_built(tmp_path_factory, example_cache, workers):
    """The example built once for the session, with every output written: (build, out, files)."""
    from fabkernel.designs import run
    from fabkernel.export import write_outputs
    from fabkernel.project import load_project

    out = tmp_path_factory.mktemp("climber") / "out"
    build = run(load_project(EXAMPLE), cache=example_cache, workers=workers)
    return build, out, write_outputs(build, out, workers=workers, cache=example_cache)


@pytest.fixture(scope="session")
def example_step(example_built):
    """The example's STEP file read back once for the session: [(name, shape)] as read_step
    gives them (the tests only measure them)."""
    from fabkernel.export import read_step

    _, out, _ = example_built
    return read_step(out / "model.step")


@pytest.fixture(scope="session")
def example_solids(example_step):
    """name -> Boxed (tests/_solids.py) of every solid of the example's STEP file."""
    from build123d import Solid

    from _solids import Boxed

    return {name: Boxed(Solid(s.wrapped)) for name, s in example_step if type(s).__name__ == "Solid"}


@pytest.fixture(scope="session")
def example_shared(example_solids, workers):
    """(name, name) -> the volume (mm^3) two solids of the example's STEP file share, by OCC's
    boolean, for every pair that can share any (tests/_solids.py)."""
    from _solids import shared_volumes

    return shared_volumes(example_solids, workers)
