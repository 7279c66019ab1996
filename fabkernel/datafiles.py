"""The project's tables as data: CSV files shipped in the package, each with a ``# source:``
comment line. Blank lines and lines starting with ``#`` are not rows."""

from __future__ import annotations

import csv
from importlib import resources


def csv_rows(text: str) -> list[dict[str, str]]:
    """The rows of CSV ``text`` (header first), comment and blank lines left out."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return list(csv.DictReader(lines))


def package_csv(package: str, path: str) -> list[dict[str, str]]:
    """The rows of the CSV file ``path`` (relative, '/'-separated) inside ``package``."""
    return csv_rows(resources.files(package).joinpath(path).read_text(encoding="utf-8"))
