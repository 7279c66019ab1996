"""The Model: what a design is made of. STEP, BOM, pictures and checks are all derived from it,
so they cannot disagree (the BOM counts the parts that are in the STEP file).

Layer 4: parts build Parts, designs compose a Model, export reads it.
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Iterable, Iterator, Mapping

from .errors import GeometryError, InputError

Quantity = float | int | str


class FrozenMappings:
    """For frozen dataclasses with mapping fields: the fields named in ``_frozen`` are kept as
    read-only views (which do not pickle, so they travel as dicts: parts and builds cross
    process boundaries), and the keys of the mapping named ``_read_through`` read as
    attributes (``project.structure`` for ``project.sections["structure"]``)."""

    _frozen: tuple = ()
    _read_through = None

    def _freeze(self) -> None:
        for name in self._frozen:
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    def __getstate__(self):
        state = dict(self.__dict__)
        for name in self._frozen:
            state[name] = dict(state[name])
        return state

    def __setstate__(self, state):
        for key, value in state.items():
            object.__setattr__(self, key, value)
        self._freeze()

    def __getattr__(self, name: str):
        through = type(self)._read_through
        entries = self.__dict__.get(through) if through else None
        if entries is not None and name in entries:
            return entries[name]
        raise AttributeError(f"{type(self).__name__} has no field{' or ' + through + ' entry' if through else ''} {name!r}")


@dataclass(frozen=True, eq=False)
class Part(FrozenMappings):
    """One thing a workshop makes or buys.

    ``shape`` is a build123d Shape: a Solid for everything cut, bent, welded or cast; a Face
    for an area item (the protective surface); None for items listed by quantity only
    (rope). ``quantities`` carries what the BOM lists: lengths in mm, masses in kg, areas in
    m2, volumes in m3, counts; its keys end in their unit (``cut_length_mm``, ``mass_kg``).
    """

    id: str
    family: str
    material: str
    shape: object | None = None
    section: str | None = None
    centreline: object | None = None
    quantities: Mapping[str, Quantity] = field(default_factory=dict)
    #: RGB in 0..1 for the STEP file and pictures
    colour: tuple[float, float, float] = (0.6, 0.6, 0.62)
    #: structured shop data that is not a single quantity, e.g. ``{"bend_table": BendTable}``
    fabrication: Mapping[str, object] = field(default_factory=dict)

    _frozen = ("quantities", "fabrication")

    def __post_init__(self):
        if not self.id or any(c.isspace() for c in self.id):
            raise InputError(f"part id {self.id!r} must be non-empty and without spaces")
        self._freeze()

    @property
    def is_solid(self) -> bool:
        return self.shape is not None and type(self.shape).__name__ == "Solid"


#: the id a Joint gives the ground a footing bears on
GROUND = "ground"
#: kinds of joint: welded in the shop or on site, sliding (a telescopic footing, clamped), bearing
#: (a plate on its foundation), bolted (a sheet to the fins welded on its tube), screwed (a timber
#: batten in a rib's slot), a puzzle joint (two plywood pieces of one rib locked together)
JOINT_KINDS = ("weld", "slide", "bears", "bolt", "screw", "puzzle")


@dataclass(frozen=True)
class Joint:
    """Two parts joined where they touch: how loads travel from part to part to the ground."""

    a: str
    b: str
    kind: str = "weld"
    #: where (mm), when the joint has one place
    location: tuple[float, float, float] | None = None

    def __post_init__(self):
        if self.kind not in JOINT_KINDS:
            raise InputError(f"joint {self.a}-{self.b}: kind {self.kind!r} must be one of {', '.join(JOINT_KINDS)}")
        if self.a == self.b:
            raise InputError(f"joint {self.a}-{self.b}: a part is not joined to itself")
        if self.location is not None:
            object.__setattr__(self, "location", tuple(float(c) for c in self.location))


def joined(joints: Iterable[Joint], nodes: Iterable[str] = ()) -> list[set[str]]:
    """The sets of part ids (and :data:`GROUND`) that chains of ``joints`` connect, one set per
    connected piece; ``nodes`` that no joint names come out as sets of their own."""
    links: dict[str, set[str]] = {n: set() for n in nodes}
    for j in joints:
        links.setdefault(j.a, set()).add(j.b)
        links.setdefault(j.b, set()).add(j.a)
    out, seen = [], set()
    for start in links:
        if start in seen:
            continue
        piece, todo = {start}, [start]
        while todo:
            for nxt in links[todo.pop()] - piece:
                piece.add(nxt)
                todo.append(nxt)
        seen |= piece
        out.append(piece)
    return out


@dataclass(frozen=True, eq=False)
class Model:
    name: str
    parts: tuple[Part, ...]
    #: free-form facts about how the model was made (recordings, parameters, versions)
    meta: Mapping[str, Quantity] = field(default_factory=dict)
    #: where parts are joined to each other and to the ground (:data:`GROUND`)
    joints: tuple[Joint, ...] = ()

    def __post_init__(self):
        parts = tuple(self.parts)
        seen: set[str] = set()
        for p in parts:
            if p.id in seen:
                raise InputError(f"model {self.name!r}: two parts have the id {p.id!r}")
            seen.add(p.id)
        joints = tuple(self.joints)
        for j in joints:
            for end in (j.a, j.b):
                if end != GROUND and end not in seen:
                    raise InputError(f"model {self.name!r}: joint {j.a}-{j.b} names no part {end!r}")
        object.__setattr__(self, "parts", parts)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    def __iter__(self) -> Iterator[Part]:
        return iter(self.parts)

    def __len__(self) -> int:
        return len(self.parts)

    def family(self, name: str) -> tuple[Part, ...]:
        return tuple(p for p in self.parts if p.family == name)

    @property
    def families(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(p.family for p in self.parts))

    @property
    def solids(self) -> tuple[Part, ...]:
        return tuple(p for p in self.parts if p.is_solid)

    def part(self, part_id: str) -> Part:
        for p in self.parts:
            if p.id == part_id:
                return p
        raise InputError(f"model {self.name!r} has no part {part_id!r}")


def check_parts_valid(parts: Iterable[Part], seen: dict | None = None) -> None:
    """Every part's shape passes BRepCheck_Analyzer, or GeometryError names the first that fails
    (a build checks its parts in groups, as they become ready; :func:`fabkernel.designs.run`
    checks every solid the design did not, so each is checked once between making and export).
    ``seen`` (a dict the build's cache keeps: :func:`valid_shapes`) holds the shape objects found
    valid before, which are not checked again: a rebuild checks only the solids it made anew."""
    for p in parts:
        if p.shape is None:
            continue
        wrapped = getattr(p.shape, "wrapped", p.shape)
        if seen is not None and seen.get(id(wrapped)) is wrapped:
            continue
        if not shape_is_valid(p.shape):
            raise GeometryError(
                f"part {p.id} ({p.family}) is not a valid B-rep shape (BRepCheck failed); "
                "change the parameter that sized it"
            )
        if seen is not None:
            seen[id(wrapped)] = wrapped  # held, so that its id names no other shape while it is here


def valid_shapes(store: dict) -> dict:
    """The record of shapes found valid that :func:`check_parts_valid` keeps in a cache's
    ``store`` (a BuildCache's), made on first use."""
    return store.setdefault(("valid-shapes",), {})


def shape_is_valid(shape) -> bool:
    """The one validity test of the kernel: the shape passes ``BRepCheck_Analyzer``."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    wrapped = getattr(shape, "wrapped", shape)
    return wrapped is not None and not wrapped.IsNull() and BRepCheck_Analyzer(wrapped).IsValid()


def precise_volume(shape, eps: float = 1e-9) -> float:
    """Volume (mm3) by adaptive integration to a relative error of ``eps``. OCC's default volume
    integration is off by up to ~5e-4 on drilled, saddle-cut tubes: too coarse to tell whether a
    shape survived a STEP round trip to 1e-6."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(getattr(shape, "wrapped", shape), props, eps)
    return props.Mass()


#: Deflection (mm) of the triangulation :func:`mesh_volume` and :func:`mesh_area` sum over.
MESH_MEASURE_DEFLECTION_MM = 1.0


def _triangles(face) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A meshed face's triangles as three (n, 3) arrays of corners, wound outward."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    loc = TopLoc_Location()
    tri = BRep_Tool.Triangulation_s(face, loc)
    if tri is None:
        return (np.zeros((0, 3)),) * 3
    tr = loc.Transformation()
    P = np.array([(lambda q: (q.X(), q.Y(), q.Z()))(tri.Node(i).Transformed(tr)) for i in range(1, tri.NbNodes() + 1)])
    T = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
    if face.Orientation() == TopAbs_REVERSED:
        T = T[:, ::-1]
    return P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]


def _meshed_faces(shape, deflection: float):
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    wrapped = getattr(shape, "wrapped", shape)
    BRepTools.Clean_s(wrapped)
    BRepMesh_IncrementalMesh(wrapped, float(deflection), False, 0.2, True)
    exp = TopExp_Explorer(wrapped, TopAbs_FACE)
    faces = []
    while exp.More():
        faces.append(TopoDS.Face_s(exp.Current()))
        exp.Next()
    out = [_triangles(f) for f in faces]
    BRepTools.Clean_s(wrapped)
    return faces, out


def mesh_volume(shape, deflection: float = MESH_MEASURE_DEFLECTION_MM) -> float:
    """Volume (mm3) of a closed shape by the divergence theorem over its triangulation at
    ``deflection``. For large free-form solids (a lofted bowl, a slab with a filleted spline
    edge) where OCC's adaptive integration does not converge (seen 1-13 % off on the bowl's
    deck); the mesh's error is about deflection / size (under 1e-3 on the bowl)."""
    _, tris = _meshed_faces(shape, deflection)
    return float(sum(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() for a, b, c in tris) / 6.0)


def mesh_area(shape, faces, deflection: float = MESH_MEASURE_DEFLECTION_MM) -> float:
    """Area (mm2) of those of ``shape``'s ``faces`` (build123d Faces or TopoDS faces), summed
    over the triangles of the shape's triangulation at ``deflection``."""
    wanted = [getattr(f, "wrapped", f) for f in faces]
    all_faces, tris = _meshed_faces(shape, deflection)
    total = 0.0
    for f, (a, b, c) in zip(all_faces, tris):
        if any(f.IsSame(w) for w in wanted):
            total += float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()) / 2.0
    return total


def write_step_document(doc, path) -> bool:
    """Write an XCAF document (names and colours on its labels) as STEP at ``path``, with the
    kernel's one set of writer settings (mm in and out; no p-curves: every edge is written by
    its 3D curve only, which the reader projects onto its faces again: the file is less than half
    the size, and a footing ring whose written p-curves lost a hole on reading comes back whole)
    and OCC's transfer statistics kept off stdout. True when the writer says done.
    The STEP export and any check that a shape survives a STEP file write (:func:`round_trips`)
    go through this."""
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Interface import Interface_Static
    from OCP.Message import Message, Message_Gravity
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_StepModelType
    from OCP.XSControl import XSControl_WorkSession

    for printer in Message.DefaultMessenger_s().Printers():
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    writer = STEPCAFControl_Writer(XSControl_WorkSession(), False)
    writer.SetColorMode(True)
    writer.SetNameMode(True)
    writer.SetLayerMode(True)
    Interface_Static.SetIVal_s("write.surfacecurve.mode", 0)
    Interface_Static.SetIVal_s("write.precision.mode", 0)
    Interface_Static.SetIVal_s("write.stepcaf.subshapes.name", 1)
    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    if not writer.Transfer(doc, STEPControl_StepModelType.STEPControl_AsIs):
        return False
    return writer.Write(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone


def round_trips(shape, *, rel: float = 1e-6, eps: float | None = 1e-9) -> bool:
    """Whether ``shape`` (a solid) comes back from a STEP file as itself: valid, and of the same
    volume (to ``rel``; a solid read back inside out has it negative), integrated to ``eps``
    (:func:`precise_volume`; None: OCC's default integration, exact on plane faces and many
    times faster on a faceted sheet, to be compared only to a coarser ``rel``). Written as the export
    writes (:func:`write_step_document`) to a temporary file and read back by OCC's STEP reader,
    as a receiving CAD built on OCC reads it: a solid can pass BRepCheck and still be turned
    inside out by the reader's orientation fix (seen: footing rings cut at a sphere's pole,
    faceted panels whose classification from infinity came out wrong on reading)."""
    import os
    import tempfile

    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    wrapped = getattr(shape, "wrapped", shape)
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()).AddShape(wrapped, False)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "shape.step")
        if not write_step_document(doc, path):
            return False
        reader = STEPControl_Reader()
        if reader.ReadFile(path) != IFSelect_ReturnStatus.IFSelect_RetDone or not reader.TransferRoots():
            return False
        back = reader.OneShape()
    def volume(s) -> float:
        if eps is not None:
            return precise_volume(s, eps)
        from OCP.BRepGProp import BRepGProp
        from OCP.GProp import GProp_GProps

        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(s, props)
        return props.Mass()

    v = volume(wrapped)
    return shape_is_valid(back) and abs(volume(back) - v) <= rel * abs(v)
