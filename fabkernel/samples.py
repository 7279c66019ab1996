"""The recording bundled with the package: CMU trial 85_02 (credit in data/samples/CREDIT.txt)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SAMPLE = "85_02.c3d"


def sample_path() -> Path:
    return Path(str(resources.files("fabkernel").joinpath("data/samples", SAMPLE)))
