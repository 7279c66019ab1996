"""The panel's solid when OCC's face merge leaves a shell it cannot orient
(fabkernel.parts.panel.panel_solid): the sheet is made again with its faces as sewn and its
holes as polygons, and it is a valid solid of the volume its development gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkernel.parts import panel as panel_mod
from fabkernel.parts.panel import HOLE_SIDES, PanelRules, panel_solid, panels_between

from test_panel_joints import MATERIAL, T, _folded


def _volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, 1e-9)
    return props.Mass()


def _valid(shape) -> bool:
    from OCP.BRepCheck import BRepCheck_Analyzer

    return BRepCheck_Analyzer(shape).IsValid()


def test_a_sheet_whose_merge_fails_is_made_with_its_faces_as_sewn(monkeypatch):
    strip = _folded(0.0)  # plane: the volume is the development's area times the thickness
    (panel, _), _ = panels_between(("LA", "RA"), strip, (20.0, 20.0), joints_at=np.array([0.5]), rules=PanelRules(),
                                   sheet_size=(1480.0, 2980.0), min_cold_bend_mm=MATERIAL.min_cold_bend_mm, thickness_mm=T)
    assert len(panel.holes) > 0
    made = []
    sewn = panel_mod._sewn

    def failing_merge(p, thickness, holes, merge=True):
        shape = sewn(p, thickness, holes, merge)
        made.append((holes, merge))
        return shape.Reversed() if merge else shape  # stands in for a merge OCC cannot orient

    monkeypatch.setattr(panel_mod, "_sewn", failing_merge)
    monkeypatch.setattr(panel_mod, "_drilled", lambda *a: None)
    monkeypatch.setattr(panel_mod, "_valid", lambda s: _valid(s) and _volume(s) > 0)
    solid = panel_solid(panel, T)
    assert made[-1] == (True, False)  # polygon holes, faces as sewn
    assert _valid(solid.wrapped)
    from shapely.geometry import Polygon

    r = panel.hole_diameter_mm / 2.0
    polygon_hole = 0.5 * HOLE_SIDES * r * r * math.sin(2.0 * math.pi / HOLE_SIDES)
    area = Polygon(panel.outline, panel.cuts).area - len(panel.holes) * polygon_hole
    assert _volume(solid.wrapped) == pytest.approx(area * T, rel=1e-9)
