"""A climbing panel (the second recording's panel-LSHO-RSHO-06, 10-14 s of HDM_mm_01-02_03,
a sheet of 204 plane and cylinder faces) that OCC checks as valid, of volume +8.39e6 mm3 in
memory, came back from the STEP file with every face reversed: OCC's reader orients a closed
shell by classifying a point at infinity against it, and on this sheet the classification
came out wrong. Read into the shared-steel check, it "shared" its whole volume with its
neighbours. The solid is kept here as it was made (BRep, gzipped); the panel now lists the
same faces in another order in its shell until the sheet survives a STEP round trip."""

from __future__ import annotations

from pathlib import Path

import pytest

from _brep import read_brep_gz

DATA = Path(__file__).parent / "data" / "panel_read_inside_out.brep.gz"


def _panel():
    return read_brep_gz(DATA)


def _step_volume(solid, tmp_path) -> float:
    """The solid written by the export's writer and read back by OCC's STEP reader: its volume."""
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    from fabkernel.model import precise_volume, write_step_document

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()).AddShape(solid.wrapped, False)
    path = tmp_path / "panel.step"
    assert write_step_document(doc, path)
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    return precise_volume(reader.OneShape(), 1e-6)


def test_the_sheet_is_read_back_inside_out_until_its_faces_are_listed_otherwise(tmp_path):
    from fabkernel.model import precise_volume, shape_is_valid
    from fabkernel.parts.panel import _reads_back

    raw = _panel()
    v = precise_volume(raw, 1e-6)
    assert shape_is_valid(raw) and v == pytest.approx(8.3877e6, rel=1e-4)
    assert _step_volume(raw, tmp_path) == pytest.approx(-v, rel=1e-6)  # the reader turns it inside out
    fixed = _reads_back(raw, "panel-LSHO-RSHO-06")
    assert shape_is_valid(fixed) and len(fixed.faces()) == len(raw.faces())
    assert precise_volume(fixed, 1e-6) == pytest.approx(v, rel=1e-9)
    assert _step_volume(fixed, tmp_path) == pytest.approx(v, rel=1e-6)
