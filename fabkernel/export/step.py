"""STEP AP214 output of a Model, and a reader to check what a file holds.

Structure written: one root assembly named after the model, and one child per Part that has a
shape, named with ``Part.id`` and coloured with ``Part.colour``. The name goes on both the
product (``PRODUCT('id','id',...)``) and the instance (``NEXT_ASSEMBLY_USAGE_OCCURRENCE(..,'id',..)``)
and the colour is a surface style on the part's geometry (``COLOUR_RGB``, sRGB 0..1). Parts whose
solids are one solid moved (the bowl's ribs, made once and placed in every frame) are instances of
one product, named after the first of them: its geometry is written and read once (the bowl's
file went from 65 to 12.5 MB, its reading from 22 to 4 s). Lengths are
millimetres (``SI_UNIT(.MILLI.,.METRE.)``). Parts without a shape (rope) are not in the file;
they are in the BOM.

:func:`read_step` reads any STEP file back through XCAF (names from ``TDataStd_Name`` on the
instance label, else the product label; colours from the instance, the product, the shape or
its first coloured face, in that order).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import FileError, GeometryError, InputError
from ..model import Model, Part, shape_is_valid, write_step_document
from .atomic import atomic_path

__all__ = [
    "write_step",
    "read_step",
    "to_assembly",
    "count_solids",
    "step_length_units",
    "part_topods",
]


def part_topods(part: Part):
    """The OCP ``TopoDS_Shape`` of a part's shape (build123d, cadquery or raw OCP)."""
    from OCP.TopoDS import TopoDS_Shape

    shape = part.shape
    wrapped = getattr(shape, "wrapped", shape)
    if not isinstance(wrapped, TopoDS_Shape):
        raise InputError(
            f"part {part.id} ({part.family}): shape is a {type(shape).__name__}, not a build123d/cadquery "
            "shape; give a Solid, a Face or None"
        )
    if wrapped.IsNull():
        raise GeometryError(f"part {part.id} ({part.family}): shape is empty (null); rebuild it or set shape=None")
    return wrapped


def _check_colour(part: Part) -> tuple[float, float, float]:
    try:
        r, g, b = (float(c) for c in part.colour)
    except (TypeError, ValueError):
        raise InputError(f"part {part.id}: colour {part.colour!r} must be three numbers in 0..1") from None
    if not all(0.0 <= c <= 1.0 for c in (r, g, b)):
        raise InputError(f"part {part.id}: colour {part.colour!r} must have every component in 0..1")
    return r, g, b


def to_assembly(model: Model, *, check: bool = False):
    """A cadquery ``Assembly`` of the model: one named, coloured child per Part with a shape.

    With ``check`` every shape must pass BRepCheck_Analyzer, else GeometryError names the part
    (a Build's solids were checked once when it was made: :func:`fabkernel.designs.run`).
    """
    import cadquery as cq

    from OCP.TopLoc import TopLoc_Location

    ids = {p.id for p in model.parts}
    root_name = model.name if model.name and model.name not in ids else f"{model.name or 'model'}_assembly"
    assy = cq.Assembly(name=root_name)
    # a shape placed more than once (a part made once and moved, as the bowl's ribs are) is one
    # product in the file, each part an instance of it at its own place: written once, read once
    placed: dict = {}
    for part in model.parts:
        if part.shape is None:
            continue
        wrapped = part_topods(part)
        if not part.is_solid:
            n = count_solids([wrapped])
            if n:
                # the BOM counts Parts whose shape is a Solid; the STEP would hold n more solids
                raise InputError(
                    f"part {part.id} ({part.family}): shape is a {type(part.shape).__name__} holding {n} solid(s); "
                    "give one build123d Solid (e.g. shape.solid()) so that the BOM and the STEP file agree"
                )
        if check and not shape_is_valid(wrapped):
            raise GeometryError(
                f"part {part.id} ({part.family}) is not a valid B-rep shape (BRepCheck failed); "
                "change the parameter that sized it before exporting"
            )
        r, g, b = _check_colour(part)
        base = wrapped.Located(TopLoc_Location())
        same = [s for s in placed.setdefault(hash(base), []) if s.wrapped.IsEqual(base)]
        shape = same[0] if same else cq.Shape.cast(base)
        if not same:
            placed[hash(base)].append(shape)
        assy.add(shape, name=part.id, loc=cq.Location(wrapped.Location()), color=cq.Color(r, g, b))
    return assy


def _fix_names(doc) -> None:
    """Undo the Latin-1 reading of UTF-8 names.

    cadquery sets label names with ``TCollection_ExtendedString(str)``, which takes each UTF-8
    byte as one character: ``träger`` becomes ``trÃ¤ger`` in the document and in the file. Set
    every such name again from the real text (``isMultiByte=True``).
    """
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_ChildIterator

    it = TDF_ChildIterator(doc.Main(), True)
    while it.More():
        label = it.Value()
        name = _label_name(label)
        if name and not name.isascii():
            try:
                fixed = name.encode("latin-1").decode("utf-8")
            except (UnicodeEncodeError, UnicodeDecodeError):
                fixed = name
            if fixed != name:
                TDataStd_Name.Set_s(label, TCollection_ExtendedString(fixed, True))
        it.Next()


def write_step(model: Model, path: str | os.PathLike, *, check: bool = True) -> Path:
    """Write ``model`` as a STEP assembly at ``path`` (atomically) and return the path. With
    ``check`` every shape is checked first; the Build writer passes False, its solids having
    been checked when the Build was made."""
    from cadquery.occ_impl.assembly import toCAF

    path = Path(path)
    if not any(p.shape is not None for p in model.parts):
        raise InputError(f"model {model.name!r} has no part with a shape; there is nothing to write to {path}")
    assy = to_assembly(model, check=check)
    # cadquery's XCAF document (names and colours on the labels); written by our own writer
    # because Assembly.export() drops the writer's status
    _, doc = toCAF(assy, True)
    _fix_names(doc)
    with atomic_path(path) as tmp:
        ok = write_step_document(doc, tmp)
        if not ok or not tmp.is_file() or tmp.stat().st_size == 0:
            raise FileError(path, f"the STEP writer failed for model {model.name!r}; check the folder is writable")
    return path


# --------------------------------------------------------------------------- reading


def _label_name(label) -> str:
    from OCP.TDataStd import TDataStd_Name

    attr = TDataStd_Name()
    if label.FindAttribute(TDataStd_Name.GetID_s(), attr):
        return str(attr.Get().ToExtString())
    return ""


def _rgb(colour) -> tuple[float, float, float]:
    from OCP.Quantity import Quantity_TypeOfColor

    r, g, b = colour.Values(Quantity_TypeOfColor.Quantity_TOC_sRGB)
    return (float(r), float(g), float(b))


def _find_colour(color_tool, labels, shape):
    from OCP.Quantity import Quantity_Color
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.XCAFDoc import XCAFDoc_ColorTool, XCAFDoc_ColorType

    kinds = (XCAFDoc_ColorType.XCAFDoc_ColorSurf, XCAFDoc_ColorType.XCAFDoc_ColorGen)
    col = Quantity_Color()
    for lab in labels:
        for kind in kinds:
            if XCAFDoc_ColorTool.GetColor_s(lab, kind, col):
                return _rgb(col)
    for kind in kinds:
        if color_tool.GetInstanceColor(shape, kind, col) or color_tool.GetColor(shape, kind, col):
            return _rgb(col)
    # area items: the STEP writer puts the style on the faces of a surface model
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        for kind in kinds:
            if color_tool.GetColor(exp.Current(), kind, col):
                return _rgb(col)
        exp.Next()
    return None


def _unwrap(shape):
    """A compound of exactly one shape is that shape (cadquery wraps every leaf in one)."""
    from OCP.TopAbs import TopAbs_COMPOUND
    from OCP.TopoDS import TopoDS_Iterator

    while shape.ShapeType() == TopAbs_COMPOUND:
        it = TopoDS_Iterator(shape)
        children = []
        while it.More():
            children.append(it.Value())
            it.Next()
        if len(children) != 1:
            break
        shape = children[0]
    return shape


def read_step(path: str | os.PathLike, *, with_colours: bool = False) -> list:
    """Re-import a STEP file with its names: ``[(name, cadquery Shape), ...]`` in file order.

    One entry per leaf (part) of the assembly tree, placed in world coordinates; a compound
    holding a single shape is unwrapped (a solid part comes back as a ``Solid``, an area part
    as a ``Shell`` or ``Face``). With ``with_colours`` each entry is ``(name, shape, rgb)``,
    ``rgb`` being sRGB in 0..1 or None.
    """
    import cadquery as cq
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

    path = Path(path)
    if not path.is_file():
        raise FileError(path, "no such STEP file")
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    reader.SetColorMode(True)
    if reader.ReadFile(str(path)) != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise FileError(path, "is not a readable STEP file")
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    if not reader.Transfer(doc):
        raise FileError(path, "STEP file could not be transferred to shapes (empty or unsupported content)")

    shape_tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    color_tool = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    out: list = []

    def leaf(name, shape, loc, labels):
        # colours are attached to the shape as stored (unplaced), so look them up before moving
        colour = _find_colour(color_tool, labels, shape) if with_colours else None
        if not loc.IsIdentity():
            shape = shape.Moved(loc)
        item = (name, cq.Shape.cast(_unwrap(shape)))
        out.append(item + (colour,) if with_colours else item)

    def walk(label, loc):
        comps = TDF_LabelSequence()
        XCAFDoc_ShapeTool.GetComponents_s(label, comps, False)
        for i in range(1, comps.Length() + 1):
            comp = comps.Value(i)
            ref = TDF_Label()
            if not XCAFDoc_ShapeTool.GetReferredShape_s(comp, ref):
                continue
            here = loc.Multiplied(XCAFDoc_ShapeTool.GetLocation_s(comp))
            if XCAFDoc_ShapeTool.IsAssembly_s(ref):
                walk(ref, here)
            else:
                name = _label_name(comp) or _label_name(ref)
                leaf(name, XCAFDoc_ShapeTool.GetShape_s(ref), here, (comp, ref))

    roots = TDF_LabelSequence()
    shape_tool.GetFreeShapes(roots)
    for i in range(1, roots.Length() + 1):
        root = roots.Value(i)
        if XCAFDoc_ShapeTool.IsAssembly_s(root):
            walk(root, TopLoc_Location())
        else:
            leaf(_label_name(root), XCAFDoc_ShapeTool.GetShape_s(root), TopLoc_Location(), (root,))
    return out


def count_solids(shapes) -> int:
    """Number of TopAbs_SOLID in the given shapes (cadquery, build123d or OCP)."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    n = 0
    for s in shapes:
        wrapped = getattr(s, "wrapped", s)
        exp = TopExp_Explorer(wrapped, TopAbs_SOLID)
        while exp.More():
            n += 1
            exp.Next()
    return n


def step_length_units(path: str | os.PathLike) -> list[str]:
    """The length unit names the STEP file declares for its shape representations."""
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TColStd import TColStd_SequenceOfAsciiString

    path = Path(path)
    reader = STEPControl_Reader()
    if reader.ReadFile(str(path)) != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise FileError(path, "is not a readable STEP file")
    lengths, angles, solid_angles = (TColStd_SequenceOfAsciiString() for _ in range(3))
    reader.FileUnits(lengths, angles, solid_angles)
    return [lengths.Value(i).ToCString() for i in range(1, lengths.Length() + 1)]
