"""Measuring solids read back from the output files, quickly and without giving anything away.

A boolean or an extrema search of two whole bent tubes is slow, and most pairs whose boxes
touch are nowhere near each other. Two solids can share volume only where a face of one meets
a face of the other (or where one lies wholly inside the other's box), and their distance is
found between the faces that come within it: both tests here prune by the faces' boxes and
leave OCC to answer on what is left.
"""

from __future__ import annotations

import numpy as np

#: every face box is widened by this much (mm), beyond OCC's own enlargement
_PAD_MM = 0.1


def _box(shape) -> np.ndarray:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    b = Bnd_Box()
    BRepBndLib.Add_s(shape, b, False)  # from the geometry, not a triangulation: never too small
    x0, y0, z0, x1, y1, z1 = b.Get()
    return np.array([x0, y0, z0, x1, y1, z1]) + np.array([-1, -1, -1, 1, 1, 1]) * _PAD_MM


class Boxed:
    """A solid with its box and its faces' boxes."""

    def __init__(self, solid):
        from OCP.TopAbs import TopAbs_FACE
        from OCP.TopExp import TopExp_Explorer
        from OCP.TopoDS import TopoDS

        self.solid = solid
        self.box = _box(solid.wrapped)
        faces, boxes = [], []
        ex = TopExp_Explorer(solid.wrapped, TopAbs_FACE)
        while ex.More():
            f = TopoDS.Face_s(ex.Current())
            faces.append(f)
            boxes.append(_box(f))
            ex.Next()
        self.faces, self.face_boxes = faces, np.array(boxes).reshape(-1, 6)


def _meet(a: np.ndarray, b: np.ndarray, pad: float = 0.0) -> np.ndarray:
    """(len a, len b): which boxes of ``a`` come within ``pad`` of which of ``b``."""
    a, b = a[:, None, :], b[None, :, :]
    return np.all(a[..., :3] - pad <= b[..., 3:], axis=-1) & np.all(b[..., :3] - pad <= a[..., 3:], axis=-1)


def _inside(inner: np.ndarray, outer: np.ndarray) -> bool:
    return bool(np.all(inner[:3] >= outer[:3]) and np.all(inner[3:] <= outer[3:]))


def may_share(a: Boxed, b: Boxed) -> bool:
    """False only where ``a`` and ``b`` cannot share volume: no face of one meets a face of the
    other (by their boxes) and neither lies inside the other's box."""
    if not _meet(a.box[None], b.box[None])[0, 0]:
        return False
    if _inside(a.box, b.box) or _inside(b.box, a.box):
        return True
    return bool(_meet(a.face_boxes, b.face_boxes).any())


def shared_volume(a: Boxed, b: Boxed) -> float:
    """The volume (mm^3) ``a`` and ``b`` share, by OCC's boolean (0 where they cannot share any)."""
    if not may_share(a, b):
        return 0.0
    return _common_volume(a.solid, b.solid)


def _common_volume(a, b) -> float:
    from build123d import Solid
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common

    from fabkernel.model import precise_volume

    return precise_volume(Solid(BRepAlgoAPI_Common(a.wrapped, b.wrapped).Shape()))


def distance(a: Boxed, b: Boxed, within: float) -> float:
    """OCC's distance (mm) between the boundaries of ``a`` and ``b`` where it is under
    ``within``; ``inf`` where no face of one comes that near a face of the other. Measured
    between the faces whose boxes come within ``within`` of each other (the nearest ones are
    always among them)."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.TopoDS import TopoDS_Compound

    near = _meet(a.face_boxes, b.face_boxes, within)
    ia, ib = np.flatnonzero(near.any(axis=1)), np.flatnonzero(near.any(axis=0))
    if not len(ia):
        return float("inf")

    def compound(faces, idx):
        c, builder = TopoDS_Compound(), BRep_Builder()
        builder.MakeCompound(c)
        for i in idx:
            builder.Add(c, faces[i])
        return c

    d = BRepExtrema_DistShapeShape(compound(a.faces, ia), compound(b.faces, ib))
    d.Perform()
    if not d.IsDone():
        raise AssertionError("OCC's distance did not finish")
    return d.Value()


def _boxed(context: dict, name: str) -> Boxed:
    """The Boxed solid ``name`` of a map's context, made once per process that needs it."""
    made = context.setdefault("boxed", {})
    if name not in made:
        made[name] = Boxed(context["solids"][name])
    return made[name]


def _volume_job(pair: tuple[str, str], context: dict) -> float:
    return _common_volume(context["solids"][pair[0]], context["solids"][pair[1]])


def _distance_job(job: tuple[str, str, float], context: dict) -> float:
    a, b, within = job
    return distance(_boxed(context, a), _boxed(context, b), within)


def _mapped(fn, jobs: list, solids: dict, names, workers) -> list:
    """``[fn(job, context)]``, the context holding the solids ``names`` (build123d Solids, which
    travel to the workers through BRep, exactly): on the workers if given, else here."""
    context = {"solids": {n: solids[n].solid for n in names}}
    if workers is None:
        context["boxed"] = {n: solids[n] for n in names}
        return [fn(job, context) for job in jobs]
    return workers.map(fn, jobs, context=context)


def shared_volumes(solids: dict, workers=None) -> dict:
    """(name, name) -> the volume two of ``solids`` (name -> Boxed) share, for every pair that
    can share any; the surfacing layers are left out (they are ground, not steel, and the
    footings stand in them on purpose). The booleans run on ``workers``
    (fabkernel.parallel.Workers) when given."""
    names = [n for n in solids if not n.startswith("surface")]
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:] if may_share(solids[a], solids[b])]
    used = sorted({n for pair in pairs for n in pair})
    return dict(zip(pairs, _mapped(_volume_job, pairs, solids, used, workers)))


def distances(jobs: list[tuple[str, str, float]], solids: dict, workers=None) -> list[float]:
    """:func:`distance` of each (name, name, within) of ``jobs`` between ``solids`` (name ->
    Boxed), on ``workers`` when given."""
    used = sorted({n for a, b, _ in jobs for n in (a, b)})
    return _mapped(_distance_job, list(jobs), solids, used, workers)
