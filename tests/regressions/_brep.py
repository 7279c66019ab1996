"""Solids kept as regressions: BRep files (OCC's own format, exact), gzipped."""

from __future__ import annotations

import gzip
from pathlib import Path


def read_brep_gz(path: Path):
    """The solid stored at ``path`` (a gzipped BRep file), as a build123d Solid."""
    import tempfile

    from build123d import Solid
    from OCP.BRep import BRep_Builder
    from OCP.BRepTools import BRepTools
    from OCP.TopoDS import TopoDS_Shape

    shape = TopoDS_Shape()
    with tempfile.NamedTemporaryFile(suffix=".brep") as tmp:
        tmp.write(gzip.decompress(path.read_bytes()))
        tmp.flush()
        assert BRepTools.Read_s(shape, tmp.name, BRep_Builder())
    return Solid(shape)
