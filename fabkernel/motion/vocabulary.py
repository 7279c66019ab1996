"""The marker vocabulary: the 41 markers of the thesis (Appendix A), read once from
``data/markers.csv``.

Each marker knows its side, the body segments it rides on (used to fill gaps from rigid
neighbours), whether it is one of the 14 design markers of thesis section 3.1, and the
aliases other labelling schemes give the same spot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from types import MappingProxyType
from typing import Mapping

from ..datafiles import csv_rows


@dataclass(frozen=True)
class Marker:
    number: int
    label: str
    side: str
    body_part: str
    segments: tuple[str, ...]
    design: bool
    aliases: tuple[str, ...]


@dataclass(frozen=True)
class Vocabulary:
    markers: tuple[Marker, ...]
    by_label: Mapping[str, Marker]
    #: every accepted spelling (label or alias, upper case) -> canonical label
    spellings: Mapping[str, str]

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(m.label for m in self.markers)

    def canonical(self, name: str) -> str | None:
        return self.spellings.get(name.strip().upper())

    def segment_mates(self, label: str) -> tuple[str, ...]:
        """Markers sharing a body segment with ``label`` (itself excluded)."""
        segs = set(self.by_label[label].segments)
        return tuple(m.label for m in self.markers if m.label != label and segs & set(m.segments))


def _parse(text: str) -> Vocabulary:
    markers = []
    for row in csv_rows(text):
        markers.append(
            Marker(
                number=int(row["number"]),
                label=row["label"].strip().upper(),
                side=row["side"].strip(),
                body_part=row["body_part"].strip(),
                segments=tuple(s.strip() for s in row["segments"].split(";") if s.strip()),
                design=row["design"].strip() == "1",
                aliases=tuple(a.strip().upper() for a in row["aliases"].split(";") if a.strip()),
            )
        )
    by_label = {m.label: m for m in markers}
    spellings: dict[str, str] = {}
    for m in markers:
        for spelling in (m.label, *m.aliases):
            if spellings.setdefault(spelling, m.label) != m.label:
                raise RuntimeError(f"markers.csv: spelling {spelling!r} names two markers")
    return Vocabulary(tuple(markers), MappingProxyType(by_label), MappingProxyType(spellings))


@lru_cache(maxsize=1)
def vocabulary() -> Vocabulary:
    text = resources.files("fabkernel.motion").joinpath("data/markers.csv").read_text(encoding="utf-8")
    return _parse(text)


#: The 14 design markers of thesis section 3.1, as left/right pairs in the thesis's order:
#: heels, knees, pelvis (front waist), shoulders, elbows, wrists, forehead.
DESIGN_PAIRS: tuple[tuple[str, str], ...] = (
    ("LHEE", "RHEE"),
    ("LKNE", "RKNE"),
    ("LFWT", "RFWT"),
    ("LSHO", "RSHO"),
    ("LELB", "RELB"),
    ("LWRA", "RWRA"),
    ("LFHD", "RFHD"),
)
DESIGN_MARKERS: tuple[str, ...] = tuple(label for pair in DESIGN_PAIRS for label in pair)
