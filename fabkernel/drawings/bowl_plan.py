"""Plan and sections of a bowl build, for people who would rather look than read.

The plan draws the dent of the surface by repulsion (its depth shaded), the repelling curves
and the spines' paths, the slice and the lip rebuilt from it, the edge of the flat bottom (the
arcs' feet), the deck's outer edge, the coping's pieces and splices, and the thesis's Fig. 150
analysis: every division of the lip joined to its closest point on the spines' paths, cyan
where it lies at least half the transition radius away, magenta where nearer (the thesis's
pink). The section draws the wall as every frame cuts it (the transition's radius is one for
the whole bowl, so every frame's profile is the same): the riding arc, the shell's back, the
flat bottom, the deck and the coping, dimensioned, beside a key plan of the frames with the one
drawn marked. Both read the Build only.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..parts.shell import level_faces  # noqa: E402
from .motion_plot import save_figure  # noqa: E402

__all__ = ["draw_bowl_plan", "draw_bowl_section"]

_PASS, _FAIL = "#00b7c7", "#d81b9c"  # the thesis's cyan and magenta (pink)


def _deck_edge(build) -> np.ndarray | None:
    from build123d import Face

    deck = next(iter(build.model.family("concrete_deck")), None)
    if deck is None:
        return None
    z0 = build.extras["frames"].level
    tops = level_faces(deck.shape, z0)
    if not tops:
        return None
    wire = max(max(tops, key=lambda f: f.area).wires(), key=lambda w: Face(w).area)
    return np.array([tuple(wire.position_at(t)) for t in np.linspace(0.0, 1.0, 400)])


def draw_bowl_plan(build, path: Path, dpi: int = 110) -> Path:
    ex = build.extras
    grid, lip, frames, coping = ex["grid"], ex["lip"], ex["frames"], ex["coping"]
    P, Q, d = ex["flat_reach"]
    r = frames.radius
    fig, ax = plt.subplots(figsize=(13, 9))
    dent = grid.params.level - grid.z
    shade = ax.contourf(grid.x, grid.y, dent.T, levels=12, cmap="Greys", alpha=0.45)
    fig.colorbar(shade, ax=ax, shrink=0.6, label="dent of the surface by repulsion (mm)")
    for name, dc in ex["curves"].items():
        s = dc.sample(200)
        ax.plot(s[:, 0], s[:, 1], color="#9aa3ad", lw=0.6)
    for k, t in enumerate(ex["tracks"]):
        ax.plot(t[:, 0], t[:, 1], "--", color="#555", lw=1.0, label="spine (C7) paths" if k == 0 else None)
    loop = ex["lip_loop"].points
    ax.plot(*np.vstack([loop, loop[:1]])[:, :2].T, ":", color="#333", lw=1.0, label="slice of the surface")
    L = lip.sample(600)
    ax.plot(*np.vstack([L, L[:1]])[:, :2].T, color="black", lw=2.0, label=f"lip (min radius {lip.report.min_radius:.0f} mm)")
    F = frames.feet
    ax.plot(*np.vstack([F, F[:1]])[:, :2].T, color="#1e6fb8", lw=1.0, label="edge of the flat bottom")
    edge = _deck_edge(build)
    if edge is not None:
        ax.plot(edge[:, 0], edge[:, 1], color="#7a6a4f", lw=1.0, label="deck's outer edge")
    for k, piece in enumerate(coping.pieces):
        for a in piece.arcs:
            pts = np.array([a.point(t) for t in np.linspace(0.0, 1.0, 8)])
            ax.plot(pts[:, 0], pts[:, 1], color=("#c0392b", "#e67e22")[k % 2], lw=2.6, alpha=0.8,
                    label=f"coping pieces ({len(coping.pieces)})" if k == 0 and a is piece.arcs[0] else None)
        s = piece.arcs[0].start
        ax.plot(s[0], s[1], "s", color="black", ms=5, label="splices" if k == 0 else None)
    short = d < r / 2.0
    for ok, colour, what in ((False, _PASS, f">= r/2 = {r / 2:.0f} mm"), (True, _FAIL, f"< r/2 ({int(short.sum())})")):
        sel = np.flatnonzero(short == ok)
        for n, i in enumerate(sel):
            ax.plot([P[i, 0], Q[i, 0]], [P[i, 1], Q[i, 1]], color=colour, lw=0.9 if not ok else 1.6,
                    label=f"lip to path {what}" if n == 0 else None)
    for n, i in enumerate(np.flatnonzero(short), 1):
        ax.annotate(str(n), P[i, :2], color=_FAIL, fontsize=8, xytext=(4, 4), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    m = build.model.meta
    ax.set_title(f"{build.model.name}: plan, {m.get('movements')} movements on {m.get('paths')} paths; transition "
                 f"r {r:.0f} mm, lip {lip.report.length / 1000:.1f} m (thesis Fig. 150 distances)")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return save_figure(fig, Path(path), dpi)


def draw_bowl_section(build, path: Path, dpi: int = 110) -> Path:
    """The wall across one frame (the horizontal distance from the lip towards the bowl's
    inside against the height), dimensioned, and the key plan of the frames."""
    ex = build.extras
    frames, coping = ex["frames"], ex["coping"]
    spec = build.project.section("bowl")
    r, t, z0 = frames.radius, spec.thickness_mm, frames.level
    od = coping.section.od
    fig, (ax, key) = plt.subplots(1, 2, figsize=(15, 6), gridspec_kw={"width_ratios": [3, 2]})
    th = np.linspace(0.0, np.pi / 2, 60)
    ride = np.column_stack([r - r * np.cos(th), z0 - r * np.sin(th)])
    back = np.column_stack([r - (r + t) * np.cos(th), z0 - (r + t) * np.sin(th)])
    reach = r + min(1500.0, 0.8 * r)
    concrete = np.vstack([ride, [[reach, z0 - r], [reach, z0 - r - t]], back[::-1], [[-t, z0], [0.0, z0]]])
    ax.fill(concrete[:, 0], concrete[:, 1], color="#c9c6bd", ec="#555", lw=0.8, label=f"shell, {t:.0f} thick")
    w, dd = spec.deck_width_mm, spec.deck_depth_mm
    ax.fill([-t, -t - w, -t - w, -t], [z0, z0, z0 - dd, z0 - dd], color="#aaa69b", ec="#555", lw=0.8,
            label=f"deck {w:.0f} x {dd:.0f}, edge rounded {spec.edge_round_mm:g}")
    # the formwork rib of this frame (every rib is the same), in its pieces, under the shell
    pieces = [p for p in build.model.family("rib") if p.fabrication.get("frame") == 0]
    for k, part in enumerate(pieces):
        q = np.asarray(part.fabrication["outline"], float)
        ribs = build.project.section("ribs")
        ax.fill(q[:, 0], q[:, 1] + z0, color=("#e6c98f", "#d2ad66")[k % 2], ec="#8a6d3b", lw=0.6,
                label=None if k else f"rib in {len(pieces)} pieces (puzzle joints), {ribs.back_mm:g} behind the wall, "
                                     f"on a base line {ribs.base_mm:g} under the shell")
    cx, cz = -(od / 2.0 - coping.forward_mm), z0 + coping.upward_mm - od / 2.0
    ring = np.linspace(0, 2 * np.pi, 80)
    ax.fill(cx + od / 2 * np.cos(ring), cz + od / 2 * np.sin(ring), color="#c0392b",
            label=f"coping {coping.section.name}: {coping.forward_mm:g} forward, {coping.upward_mm:g} up")
    c45 = (r - r * np.cos(np.pi / 4), z0 - r * np.sin(np.pi / 4))
    ax.annotate("", (r, z0), c45, arrowprops=dict(arrowstyle="<->", color="#1e6fb8"))
    ax.text(r * 0.72, z0 - r * 0.3, f"r {r:.0f}", color="#1e6fb8", fontsize=10)
    ax.annotate("", (reach * 0.95, z0), (reach * 0.95, z0 - r), arrowprops=dict(arrowstyle="<->", color="#333"))
    ax.text(reach * 0.95 + 40, z0 - r / 2, f"{r:.0f} lip to flat", fontsize=9, rotation=90, va="center")
    ax.set_aspect("equal")
    ax.set_xlabel("from the lip towards the inside (mm)")
    ax.set_ylabel("z (mm)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"the wall across every frame ({len(frames.s)} frames, loft within "
                 f"{build.model.meta.get('loft_deviation_mm', 0.0):.1f} mm of the arcs)", fontsize=10)
    L = ex["lip"].sample(600)
    key.plot(*np.vstack([L, L[:1]])[:, :2].T, color="black", lw=1.5)
    F = frames.feet
    key.plot(*np.vstack([F, F[:1]])[:, :2].T, color="#1e6fb8", lw=0.8)
    for p, f in zip(frames.points, frames.feet):
        key.plot([p[0], f[0]], [p[1], f[1]], color="#999", lw=0.4)
    p, f = frames.points[0], frames.feet[0]
    key.plot([p[0], f[0]], [p[1], f[1]], color="#c0392b", lw=2.0)
    key.annotate("section", p[:2], color="#c0392b", fontsize=9, xytext=(6, 6), textcoords="offset points")
    key.set_aspect("equal")
    key.set_title("key plan: the lip, the frames, the flat bottom's edge", fontsize=10)
    key.set_xlabel("x (mm)")
    fig.suptitle(f"{build.model.name}: section of the bowl (EN 14974 coping projections)")
    return save_figure(fig, Path(path), dpi)
