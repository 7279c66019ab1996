"""The cut sheets of a Build: its flat parts nested per sheet material, the DXF files, their
pictures and what a laser shop quotes by (sheets, utilisation, cut length, pierces).

The layout is made once per Build (:func:`sheet_layout`, remembered for the Build's life) and
read by every writer that needs it: the DXF writer and the BOM. Given the caller's BuildCache,
a layout is also kept for as long as the cache lives, under the content of its flat parts and
sheet rules: a rebuild whose flat parts came out the same is not nested again.
"""

from __future__ import annotations

import weakref
from pathlib import Path

from .flat import FlatPart, flat_parts
from .nest import Layout, SheetRules, nest

__all__ = ["sheet_layout", "sheet_rules", "sheet_summary", "write_cut_sheets", "draw_sheet"]

_LAYOUTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def sheet_rules(project) -> SheetRules:
    return project.section("sheets")


def sheet_layout(build, progress=None, workers=None, cache=None) -> list[tuple[str, Layout]]:
    """[(material, layout)] of the Build's flat parts, one layout per sheet material; empty
    when the Build has no flat parts. The nester's seeds run on ``workers`` when given; with
    ``cache`` (a BuildCache) a layout of the same flat parts and rules made before is reused."""
    if build in _LAYOUTS:
        return _LAYOUTS[build]
    parts = flat_parts(build.model)
    by_material: dict[str, list[FlatPart]] = {}
    for p in parts:
        by_material.setdefault(f"{p.material}", []).append(p)
    rules = sheet_rules(build.project) if parts else None

    def layout(ps: list[FlatPart]) -> Layout:
        make = lambda: nest(ps, rules, progress, workers)  # noqa: E731
        if cache is None:
            return make()
        found, hit = cache.get(layout_key(ps, rules), make)
        if hit and progress:
            progress(f"{len(ps)} flat parts as before: their layout kept ({found.sheet_count} sheets)")
        return found

    out = [(m, layout(ps)) for m, ps in by_material.items()]
    _LAYOUTS[build] = out
    return out


def layout_key(parts: list[FlatPart], rules: SheetRules) -> tuple:
    """What a layout depends on: the sheet rules and every flat part as it would be cut (its
    id, outline, cuts, holes, engraving and frame), as a digest."""
    import hashlib
    import pickle

    digest = hashlib.sha256()
    for p in parts:
        digest.update(pickle.dumps(p, protocol=pickle.HIGHEST_PROTOCOL))
    return ("sheet-layout", rules, digest.hexdigest())


def sheet_summary(layouts: list[tuple[str, Layout]]) -> dict:
    """What a laser shop quotes by, JSON-ready: per material the sheets, their area, the parts'
    area and the utilisation; per sheet its parts, cut length and pierces."""
    sheets, materials, n = [], [], 0
    for material, layout in layouts:
        r = layout.rules
        sheet_area = r.width_mm * r.length_mm
        for placed in layout.sheets():
            n += 1
            area = sum(p.outline.area for p in placed)
            sheets.append({"sheet": n, "material": material, "parts": sorted(p.id for p in placed),
                           "parts_area_m2": round(area / 1e6, 4), "utilisation": round(area / sheet_area, 4),
                           "cut_length_mm": round(sum(p.cut_length for p in placed), 1),
                           "pierces": sum(p.pierces for p in placed)})
        materials.append({"material": material, "sheets": layout.sheet_count,
                          "sheet_size_mm": [r.length_mm, r.width_mm],
                          "sheet_area_m2": round(layout.sheet_count * sheet_area / 1e6, 4),
                          "parts_area_m2": round(layout.parts_area_mm2 / 1e6, 4),
                          "utilisation": round(layout.utilisation, 4), "nester": layout.nester,
                          "nesting_s": round(layout.seconds, 2)})
    return {"count": n, "materials": materials, "sheets": sheets}


def draw_sheet(placed: list[FlatPart], rules: SheetRules, path: Path, title: str) -> Path:
    """A picture of one sheet: border, margin, parts with their holes and ids."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon as Patch, Rectangle

    from ..export.atomic import atomic_path

    width, height = 12.0, 12.0 * rules.width_mm / rules.length_mm + 0.8
    fig, ax = plt.subplots(figsize=(width, height), dpi=110)
    # margins fixed in inches (tick labels left, the title above, the axis label below): the
    # sheet is the same shape on every picture, and laying it out each time took as long as
    # drawing it
    fig.subplots_adjust(left=0.6 / width, right=1.0 - 0.2 / width, bottom=0.55 / height, top=1.0 - 0.35 / height)
    ax.add_patch(Rectangle((0, 0), rules.length_mm, rules.width_mm, fill=False, lw=1.2, ec="0.3"))
    m = rules.margin_mm
    ax.add_patch(Rectangle((m, m), rules.length_mm - 2 * m, rules.width_mm - 2 * m, fill=False, lw=0.6, ec="0.6", ls="--"))
    for p in placed:
        ax.add_patch(Patch(p.outline.sampled(0.5), closed=True, fc=(0.30, 0.55, 0.62, 0.35), ec=(0.75, 0.1, 0.1), lw=0.8))
        for x, y, d in p.holes:
            ax.add_patch(Circle((x, y), d / 2.0, fill=False, ec=(0.1, 0.5, 0.1), lw=0.6))
        for a, b in p.bend_lines:
            ax.plot([a[0], b[0]], [a[1], b[1]], color=(0.6, 0.1, 0.6), lw=0.4)
        ax.text(p.text_at[0], p.text_at[1], p.id, ha="center", va="center", fontsize=6, rotation=p.text_angle_deg)
    ax.set_xlim(-20, rules.length_mm + 20)
    ax.set_ylim(-20, rules.width_mm + 20)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("mm")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def write_cut_sheets(build, folder: Path, progress=None, workers=None, cache=None) -> dict[str, Path]:
    """``folder/sheet-NN.dxf`` and ``.png`` (nested sheets) and ``folder/parts/<id>.dxf`` (one flat
    pattern each); nothing when the Build has no flat parts."""
    from .dxf import part_document, sheet_document, write_dxf

    layouts = sheet_layout(build, progress, workers, cache)
    if not layouts:
        return {}
    folder = Path(folder)
    (folder / "parts").mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    n = 0
    for material, layout in layouts:
        for p in layout.parts.values():
            write_dxf(part_document(p), folder / "parts" / f"{p.id}.dxf")
        r = layout.rules
        for placed in layout.sheets():
            n += 1
            name = f"sheet-{n:02d}"
            out[name] = write_dxf(sheet_document(placed, (r.length_mm, r.width_mm)), folder / f"{name}.dxf")
            util = sum(p.outline.area for p in placed) / (r.length_mm * r.width_mm)
            draw_sheet(placed, r, folder / f"{name}.png",
                       f"{name}: {material}, {len(placed)} parts, {util:.0%} used ({layout.nester})")
    out["parts"] = folder / "parts"
    return out
