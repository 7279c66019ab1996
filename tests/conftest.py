"""Shared fixtures: the real recordings in ../shared/data/mocap (FABKERNEL_MOCAP_DIR overrides)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def mocap_dir() -> Path:
    env = os.environ.get("FABKERNEL_MOCAP_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def _recording(name: str) -> Path:
    path = mocap_dir() / name
    if not path.is_file():
        pytest.skip(f"recording {path} is absent (set FABKERNEL_MOCAP_DIR)")
    return path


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
