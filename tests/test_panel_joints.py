"""Two panels meeting where their strip folds (fabkernel.parts.panel): a sheet is thick, so on
the inside of a fold its faces meet before its mid-surface does. The panels' ends stand off
the joint ruling until the solids keep the joint gap there, measured on the solids with OCC;
the wedge this opens on the outside of the fold is checked against its closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.forms.developable import developable_strip
from fabkernel.parts import panel as panel_mod
from fabkernel.parts.panel import JOINT_RESOLUTION_MM, PanelRules, panel_findings, panel_solid, panels_between, sheet_material

MATERIAL = sheet_material("hdpe_recycled_12")
T = MATERIAL.thickness_mm


def _folded(deg: float):
    """Two parallel straight rails 600 mm apart, 3 m long, folded by ``deg`` about the ruling
    halfway along: two plane strips meeting at a ruling."""
    s = np.linspace(0.0, 3000.0, 61)
    r = math.radians(deg)
    x = np.where(s <= 1500.0, s, 1500.0 + (s - 1500.0) * math.cos(r))
    z = np.where(s <= 1500.0, 0.0, (s - 1500.0) * math.sin(r))
    a = np.stack([x, np.zeros_like(s), z], axis=1)
    b = a + [0.0, 600.0, 0.0]
    t = np.gradient(a, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    return developable_strip(s, a, t, s, b, t.copy())


def _panels(deg: float):
    strip = _folded(deg)
    panels, _ = panels_between(("LA", "RA"), strip, (20.0, 20.0), joints_at=np.array([0.5]), rules=PanelRules(),
                               sheet_size=(1480.0, 2980.0), min_cold_bend_mm=MATERIAL.min_cold_bend_mm, thickness_mm=T)
    assert len(panels) == 2 and panels[0].rulings[1] == panels[1].rulings[0]
    return strip, panels


def _common_and_distance(a, b) -> tuple[float, float]:
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(BRepAlgoAPI_Common(a, b).Shape(), props)
    dist = BRepExtrema_DistShapeShape(a, b)
    dist.Perform()
    return props.Mass(), dist.Value()


def _end_standoff(strip, panel, k: int) -> float:
    """How far the panel's outline keeps off ruling k in the development (shapely)."""
    from shapely.geometry import LineString, Polygon

    i, j = strip.path[k]
    return Polygon(panel.outline).distance(LineString([strip.a2[i], strip.b2[j]]))


@pytest.mark.parametrize("deg", [0.0, 30.0, 60.0, -60.0, 90.0])
def test_panels_at_a_fold_keep_the_joint_gap_inside_it(deg):
    strip, (p, q) = _panels(deg)
    rules = PanelRules()
    common, gap = _common_and_distance(panel_solid(p, T).wrapped, panel_solid(q, T).wrapped)
    assert common == 0.0
    assert gap >= rules.joint_gap_mm - 2 * JOINT_RESOLUTION_MM - 1e-6, gap
    assert gap <= rules.joint_gap_mm + 2.0, gap  # and no farther apart than it takes
    # the opening on the outside of the fold: where the outer faces meet, beyond the fold, the
    # ends lie s + (t/2) tan(theta/2) along them, at theta between the faces
    k = p.rulings[1]
    s = _end_standoff(strip, p, k)
    assert s == pytest.approx(_end_standoff(strip, q, k), abs=1e-6)
    half = math.radians(abs(deg)) / 2.0
    opening = 2.0 * (s + T / 2.0 * math.tan(half)) * math.cos(half)
    assert p.joint_openings[1] == q.joint_openings[0] == pytest.approx(opening, abs=0.3)
    assert p.joint_openings[0] == q.joint_openings[1] == 0.0  # the strip's ends are no joints
    wedge = [f for f in panel_findings(p, MATERIAL) if f.rule == "panel.joint_gap"]
    assert bool(wedge) == (opening >= 8.0)
    if deg == 0.0:
        assert s == pytest.approx(rules.joint_gap_mm / 2.0, abs=1e-6)


def test_without_the_standoff_the_sheets_at_a_fold_share_material(monkeypatch):
    """The check bites: with the ends at half the joint gap, the sheets at a 60 degree fold
    run into each other on its inside."""
    monkeypatch.setattr(panel_mod, "_joint_shift", lambda *a, **k: (0.0, 0.0))
    _, (p, q) = _panels(60.0)
    common, _ = _common_and_distance(panel_solid(p, T).wrapped, panel_solid(q, T).wrapped)
    assert common > 100.0
