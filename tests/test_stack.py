"""The CAD stack: cadquery and build123d import side by side on ONE OpenCascade binding, and each
builds a valid solid whose volume matches its formula."""

from __future__ import annotations

import math
from importlib.metadata import version

import pytest


def test_pinned_versions_share_one_ocp():
    import build123d
    import cadquery
    import OCP

    assert version("cadquery").startswith("2.8.") and version("build123d").startswith("0.12.")
    assert version("cadquery-ocp").startswith("7.9.3")
    # both libraries wrap the same OCP module, so their shapes can be mixed
    assert cadquery.occ_impl.shapes.TopoDS_Shape is build123d.topology.shape_core.TopoDS_Shape
    assert OCP.__file__


def test_cadquery_solid():
    import cadquery as cq

    box = cq.Workplane().box(10, 20, 30).val()
    assert box.isValid() and box.Volume() == pytest.approx(6000.0, rel=1e-9)


def test_build123d_solid_and_mixing():
    import build123d as bd
    import cadquery as cq

    cyl = bd.Solid.make_cylinder(5.0, 40.0)
    assert cyl.is_valid and cyl.volume == pytest.approx(math.pi * 25.0 * 40.0, rel=1e-6)
    # a build123d solid handed to cadquery keeps its geometry
    assert cq.Shape.cast(cyl.wrapped).Volume() == pytest.approx(cyl.volume, rel=1e-12)
