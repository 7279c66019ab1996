"""Layer-0 data tables: EN 10219 circular hollow sections, the bending dies a shop has, and the
project's sourced rules, materials, colours and parameter ranges.

The section table lives in ``en10219_chs.csv`` next to this file. It is read once, on first
use, into immutable :class:`CHS` records. Look a section up by name (``chs("42.4x3.2")``) or by
size (``chs(42.4, 3.2)``); :func:`snap` gives the nearest real section to a wanted diameter.

Bending defaults are derived from the outside diameter:

* centreline radius (CLR) of the default die: :data:`DEFAULT_CLR_FACTOR` x OD;
* shortest straight between two bends (the clamp die must hold it): :data:`CLAMP_FACTOR` x OD;
* the dies a shop has: :data:`ALLOWED_CLR_FACTORS` x OD. **Assumption**: a rotary-draw shop
  stocks dies of 2, 2.5, 3, 4 and 5 x OD for every tube it bends; a CLR outside that list is
  rejected by :func:`check_clr`.

The other tables, each a CSV beside this file with its source: ``rules.csv`` (the rules the
designs are held to, by the id a :class:`~fabkernel.findings.Finding` names, see :func:`rule`),
``materials.csv`` (:func:`material`), ``bending_allowances.csv`` (springback and elongation of
rotary-draw bending per material, :func:`bending_allowance`), ``colours.csv`` (:func:`colour`),
``fabrication.csv`` (fixed figures of the details, :func:`figure`) and ``parameter_ranges.csv``
(the range each project-file field may take, :func:`parameter_ranges`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from types import MappingProxyType
from typing import Mapping

from fabkernel.datafiles import package_csv
from fabkernel.errors import InputError

#: Steel density used for the mass column (kg/m3), as stated in the CSV's source line.
STEEL_DENSITY_KG_M3 = 7850.0

#: Default die: CLR = 3 x OD, the usual compromise between wall thinning and a tight bend.
DEFAULT_CLR_FACTOR = 3.0

#: Shortest straight between bends = 2 x OD: room for the clamp die to grip the tube.
CLAMP_FACTOR = 2.0

#: CLRs (as multiples of OD) of the dies assumed to be in the shop (see module docstring).
ALLOWED_CLR_FACTORS = (2.0, 2.5, 3.0, 4.0, 5.0)

#: A requested CLR matches a die when within this (mm): dies are made to 0.1 mm or coarser.
CLR_MATCH_MM = 0.05

_CSV_NAME = "en10219_chs.csv"


@dataclass(frozen=True)
class CHS:
    """One circular hollow section. Lengths in mm, mass in kg/m."""

    od: float
    wall: float
    mass_kg_per_m: float

    @property
    def name(self) -> str:
        """Designation as written in the table, e.g. ``"42.4x3.2"``."""
        return f"{self.od:g}x{self.wall:.1f}"

    @property
    def radius(self) -> float:
        """Outside radius (mm)."""
        return self.od / 2.0

    @property
    def inner_radius(self) -> float:
        """Inside radius (mm)."""
        return self.od / 2.0 - self.wall

    @property
    def area_mm2(self) -> float:
        """Steel cross-section area (mm2)."""
        return math.pi * (self.radius**2 - self.inner_radius**2)

    @property
    def clr_default(self) -> float:
        """Centreline radius of the default die (mm)."""
        return DEFAULT_CLR_FACTOR * self.od

    @property
    def clamp_default(self) -> float:
        """Shortest straight between two bends (mm)."""
        return CLAMP_FACTOR * self.od

    @property
    def allowed_clrs(self) -> tuple[float, ...]:
        """CLRs of the dies available for this OD (mm)."""
        return allowed_clrs(self.od)

    def __str__(self) -> str:
        return f"CHS {self.name}"


@cache
def _load() -> tuple[tuple[CHS, ...], Mapping[str, CHS]]:
    rows = package_csv(__package__, _CSV_NAME)
    sections = []
    for row in rows:
        s = CHS(float(row["od_mm"]), float(row["wall_mm"]), float(row["mass_kg_per_m"]))
        if s.name != row["designation"]:
            raise InputError(f"{_CSV_NAME}: designation {row['designation']!r} does not match {s.name}")
        sections.append(s)
    sections.sort(key=lambda s: (s.od, s.wall))
    by_name = MappingProxyType({s.name: s for s in sections})
    return tuple(sections), by_name


def sections() -> tuple[CHS, ...]:
    """All sections of the table, sorted by OD then wall."""
    return _load()[0]


def names() -> tuple[str, ...]:
    """All designations, e.g. ``("21.3x2.0", ...)``."""
    return tuple(s.name for s in sections())


def ods() -> tuple[float, ...]:
    """The distinct outside diameters of the table (mm)."""
    return tuple(sorted({s.od for s in sections()}))


def _parse_name(name: str) -> tuple[float, float]:
    parts = name.lower().replace("×", "x").replace(" ", "").split("x")
    if len(parts) != 2:
        raise InputError(f"tube size {name!r} is not 'ODxWALL'; valid sizes: {', '.join(names())}")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"tube size {name!r} is not 'ODxWALL'; valid sizes: {', '.join(names())}") from None


def chs(size: str | float | CHS, wall: float | None = None) -> CHS:
    """The section named ``size`` (``"42.4x3.2"``), or of OD ``size`` and ``wall`` (mm).

    Raises :class:`InputError` listing the valid sizes when the table has no such section.
    """
    if isinstance(size, CHS):
        return size
    if isinstance(size, str):
        if wall is not None:
            raise InputError(f"give either a size name ({size!r}) or od and wall, not both")
        od, wall = _parse_name(size)
    else:
        if wall is None:
            raise InputError(f"tube od {size!r} given without a wall; give both, or a name such as '42.4x3.2'")
        od = float(size)
    for s in sections():
        if abs(s.od - od) < 1e-9 and abs(s.wall - float(wall)) < 1e-9:
            return s
    raise InputError(f"tube {od:g}x{float(wall):.1f} is not in EN 10219 table; valid sizes: {', '.join(names())}")


def snap(od_wanted: float, wall: float | None = None) -> CHS:
    """The real section whose OD is nearest ``od_wanted``.

    With ``wall`` the nearest wall of that OD is taken, otherwise the middle (typical) wall of
    those listed for that OD. Ties go to the larger OD (the stiffer tube).
    """
    od_wanted = float(od_wanted)
    if not math.isfinite(od_wanted) or od_wanted <= 0:
        raise InputError(f"wanted tube od {od_wanted!r} must be a positive number of mm")
    od = min(ods(), key=lambda d: (abs(d - od_wanted), -d))
    cands = [s for s in sections() if s.od == od]
    if wall is None:
        return cands[(len(cands) - 1) // 2]
    return min(cands, key=lambda s: (abs(s.wall - float(wall)), -s.wall))


def allowed_clrs(od: float) -> tuple[float, ...]:
    """CLRs (mm) of the dies assumed available for tubes of outside diameter ``od``."""
    od = float(od)
    if od not in ods():
        raise InputError(f"tube od {od:g} mm is not in EN 10219 table; valid ods: {', '.join(f'{d:g}' for d in ods())}")
    return tuple(f * od for f in ALLOWED_CLR_FACTORS)


def check_clr(od: float, clr: float) -> float:
    """``clr`` snapped onto the die it names, or :class:`InputError` listing the available dies."""
    clrs = allowed_clrs(od)
    clr = float(clr)
    for c in clrs:
        if abs(c - clr) <= CLR_MATCH_MM:
            return c
    listing = ", ".join(f"{c:g}" for c in clrs)
    raise InputError(f"CLR {clr:g} mm has no die for od {od:g} mm; use one of {listing} mm")


@dataclass(frozen=True)
class Rule:
    """One row of ``rules.csv``: a rule's id, default severity, limit (None where it depends on
    the parts), unit, title and source."""

    id: str
    severity: str
    limit: float | None
    unit: str
    title: str
    source: str


@dataclass(frozen=True)
class Material:
    id: str
    name: str
    density_kg_m3: float | None
    source: str


@dataclass(frozen=True)
class BendingAllowance:
    """One row of ``bending_allowances.csv``: how a material springs back and stretches on a
    rotary-draw bender (the law is the table's first line).

    ``springback_factor`` is the proportional springback on a die of CLR = ``clr_od`` x OD; it
    grows in proportion to CLR / OD. ``springback_deg`` is the fixed springback of every bend.
    ``elongation_pct_of_arc``: each bend stretches the tube by this percentage of its arc length.
    """

    material: str
    springback_factor: float
    clr_od: float
    springback_deg: float
    elongation_pct_of_arc: float
    source: str

    def springback_at(self, clr: float, od: float | None) -> float:
        """The proportional springback on a die of ``clr`` for a tube of ``od`` (mm); without an
        OD, the row's factor as it stands (its die, ``clr_od`` x OD)."""
        if od is None or od <= 0:
            return self.springback_factor
        return self.springback_factor * (float(clr) / float(od)) / self.clr_od


@dataclass(frozen=True)
class Range:
    """The range a project-file field may take, with its unit and source."""

    field: str
    min: float
    max: float
    unit: str
    source: str


def _keyed(name: str, key: str) -> list[dict[str, str]]:
    rows = package_csv(__package__, name)
    seen = set()
    for row in rows:
        if row[key] in seen:
            raise InputError(f"{name}: {key} {row[key]!r} appears twice")
        seen.add(row[key])
    return rows


def _number(text: str) -> float | None:
    return float(text) if text else None


@cache
def _table(name: str) -> Mapping[str, object]:
    """One keyed table of this folder, its rows made into values (read once)."""
    if name == "rules.csv":
        rows = {r["id"]: Rule(r["id"], r["severity"], _number(r["limit"]), r["unit"], r["title"], r["source"])
                for r in _keyed(name, "id")}
    elif name == "materials.csv":
        rows = {r["id"]: Material(r["id"], r["name"], _number(r["density_kg_m3"]), r["source"]) for r in _keyed(name, "id")}
    elif name == "bending_allowances.csv":
        rows = {r["material"]: BendingAllowance(r["material"], float(r["springback_factor"]), float(r["clr_od"]),
                                                float(r["springback_deg"]), float(r["elongation_pct_of_arc"]), r["source"])
                for r in _keyed(name, "material")}
        for a in rows.values():
            material(a.material)  # every row names a material of materials.csv
            if not (a.springback_factor >= 0 and a.clr_od > 0 and a.springback_deg >= 0 and 0 <= a.elongation_pct_of_arc < 10):
                raise InputError(f"{name}: row {a.material!r} has an allowance out of range")
    elif name == "colours.csv":
        rows = {r["family"]: (float(r["r"]), float(r["g"]), float(r["b"])) for r in _keyed(name, "family")}
    else:  # fabrication.csv
        rows = {r["id"]: float(r["value"]) for r in _keyed(name, "id")}
    return MappingProxyType(rows)


def _row(name: str, key: str, what: str):
    table = _table(name)
    if key not in table:
        raise InputError(f"no {what} {key!r} in {name}; known: {', '.join(table)}")
    return table[key]


def rules() -> Mapping[str, Rule]:
    """Every rule of ``rules.csv`` by id."""
    return _table("rules.csv")  # type: ignore[return-value]


def rule(rule_id: str) -> Rule:
    """The rule of ``rules.csv`` with this id, or InputError listing the ids."""
    return _row("rules.csv", rule_id, "rule")


def rule_limit(rule_id: str) -> float:
    """The fixed limit of a rule (InputError if the rule's limit depends on the parts)."""
    r = rule(rule_id)
    if r.limit is None:
        raise InputError(f"rule {rule_id!r} has no fixed limit in rules.csv")
    return r.limit


def material(material_id: str) -> Material:
    """The material of ``materials.csv`` with this id."""
    return _row("materials.csv", material_id, "material")


def bending_allowance(material_id: str) -> BendingAllowance:
    """The springback and elongation allowances of ``bending_allowances.csv`` for a material id
    of ``materials.csv``."""
    return _row("bending_allowances.csv", material_id, "bending allowance for material")


def colour(family: str) -> tuple[float, float, float]:
    """The display colour of a part family (``default`` for families the table does not list)."""
    c = _table("colours.csv")
    return c.get(family, c["default"])  # type: ignore[return-value]


def figure(figure_id: str) -> float:
    """A fixed fabrication figure of ``fabrication.csv``, in the unit its id ends in."""
    return _row("fabrication.csv", figure_id, "figure")


@cache
def stock_lengths(product: str = "chs") -> tuple[float, ...]:
    """The lengths (mm) ``product`` is stocked in, shortest first (``stock_lengths.csv``)."""
    found = sorted(float(r["length_mm"]) for r in package_csv(__package__, "stock_lengths.csv") if r["product"] == product)
    if not found:
        raise InputError(f"stock_lengths.csv lists no lengths for {product!r}")
    return tuple(found)


@cache
def sheet_materials() -> Mapping[str, Mapping[str, str]]:
    """The sheet materials of ``sheet_materials.csv`` by id: name, thickness, density and the
    tightest cold bend as a multiple of the thickness, each row with its source."""
    rows = {}
    for r in _keyed("sheet_materials.csv", "id"):
        for k in ("thickness_mm", "density_kg_m3", "min_cold_bend_x_t"):
            if not float(r[k]) > 0:
                raise InputError(f"sheet_materials.csv: row {r['id']!r} needs a positive {k}")
        if not r["source"].strip():
            raise InputError(f"sheet_materials.csv: row {r['id']!r} has no source")
        rows[r["id"]] = MappingProxyType(dict(r))
    return MappingProxyType(rows)


@cache
def parameter_ranges() -> Mapping[str, Range]:
    """Every project-file field with a range, keyed ``section.field``."""
    return MappingProxyType({r["field"]: Range(r["field"], float(r["min"]), float(r["max"]), r["unit"], r["source"])
                             for r in _keyed("parameter_ranges.csv", "field")})


__all__ = [
    "ALLOWED_CLR_FACTORS",
    "BendingAllowance",
    "CHS",
    "Material",
    "Range",
    "Rule",
    "bending_allowance",
    "colour",
    "figure",
    "material",
    "parameter_ranges",
    "rule",
    "rule_limit",
    "rules",
    "stock_lengths",
    "CLAMP_FACTOR",
    "DEFAULT_CLR_FACTOR",
    "allowed_clrs",
    "check_clr",
    "chs",
    "names",
    "ods",
    "sections",
    "snap",
]
