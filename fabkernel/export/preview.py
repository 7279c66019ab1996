"""An offscreen PNG picture of a Model: isometric, white background, part colours, thin edges.

Two routes, same picture:

* ``"vtk"``: cadquery's own VTK conversion (``cadquery.occ_impl.assembly.toVTKAssy`` on the
  model's cadquery Assembly: one face actor and one edge actor per part) in an offscreen render
  window, read back with ``vtkWindowToImageFilter`` and written by ``vtkPNGWriter``. Without a
  display (no ``DISPLAY``/``WAYLAND_DISPLAY``) the window is a ``vtkEGLRenderWindow`` made
  directly, which needs a system EGL + OpenGL driver (Debian: ``libegl1``, ``libegl-mesa0``,
  ``libgl1-mesa-dri`` for Mesa's software llvmpipe); with a display, VTK's default window.
* ``"matplotlib"``: the shapes tessellated and drawn as shaded triangles by matplotlib (Agg).
  Slower and without hidden-line accuracy, but needs no OpenGL at all.

``backend="auto"`` (the default) uses VTK and falls back to matplotlib when VTK cannot give a
picture (no OpenGL context, or the image read back is blank).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from ..errors import FabError, InputError
from ..model import Model
from .atomic import atomic_path

__all__ = ["render_preview", "vtk_available"]

#: unit vector from the target towards the camera: the usual CAD isometric (Z up)
_ISO_DIRECTION = (1.0, -1.0, 1.0)
_BACKGROUND = (1.0, 1.0, 1.0)
_EDGE_COLOUR = (0.12, 0.12, 0.12)


class PreviewError(FabError, RuntimeError):
    """The picture could not be made by the requested route."""


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"preview size {size!r} must be (width, height) in pixels") from None
    if not (16 <= w <= 16384 and 16 <= h <= 16384):
        raise InputError(f"preview size {size!r} must be between 16 and 16384 pixels each way")
    return w, h


def _headless() -> bool:
    return sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _render_window():
    """An offscreen render window that has an OpenGL context, or PreviewError."""
    if _headless():
        try:
            from vtkmodules.vtkRenderingOpenGL2 import vtkEGLRenderWindow
        except ImportError as exc:
            raise PreviewError(f"this VTK build has no EGL render window ({exc}); cannot render without a display") from exc
        win = vtkEGLRenderWindow()
        win.SetOffScreenRendering(1)
        if not win.SupportsOpenGL():
            raise PreviewError(
                "no EGL/OpenGL driver for offscreen VTK rendering; install libegl1 libegl-mesa0 libgl1-mesa-dri"
            )
        return win
    import importlib

    from vtkmodules.vtkRenderingCore import vtkRenderWindow

    importlib.import_module("vtkmodules.vtkRenderingOpenGL2")  # registers the OpenGL window factory

    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    if not win.SupportsOpenGL():
        raise PreviewError("VTK found no usable OpenGL for offscreen rendering")
    return win


def vtk_available() -> bool:
    """True if an offscreen VTK render window with OpenGL can be made here."""
    try:
        win = _render_window()
    except (PreviewError, ImportError):
        return False
    win.Finalize()
    return True


def _bounds(props):
    lo = [math.inf] * 3
    hi = [-math.inf] * 3
    for p in props:
        b = p.GetBounds()
        if b is None or b[0] > b[1]:
            continue
        for i in range(3):
            lo[i] = min(lo[i], b[2 * i])
            hi[i] = max(hi[i], b[2 * i + 1])
    if not all(math.isfinite(v) for v in lo + hi):
        return None
    return lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]


def _place_camera(camera, bounds, aspect: float, margin: float = 1.06):
    """Parallel isometric view, fitted to the projected corners of ``bounds``."""
    cx, cy, cz = ((bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2)
    n = math.sqrt(sum(c * c for c in _ISO_DIRECTION))
    d = [c / n for c in _ISO_DIRECTION]
    diag = math.dist(bounds[0::2], bounds[1::2]) or 1.0
    up0 = (0.0, 0.0, 1.0)
    # screen axes: right = up0 x d, up = d x right
    right = (up0[1] * d[2] - up0[2] * d[1], up0[2] * d[0] - up0[0] * d[2], up0[0] * d[1] - up0[1] * d[0])
    rn = math.sqrt(sum(c * c for c in right))
    right = tuple(c / rn for c in right)
    up = (d[1] * right[2] - d[2] * right[1], d[2] * right[0] - d[0] * right[2], d[0] * right[1] - d[1] * right[0])
    half_w = half_h = 0.0
    for x in bounds[0:2]:
        for y in bounds[2:4]:
            for z in bounds[4:6]:
                v = (x - cx, y - cy, z - cz)
                half_w = max(half_w, abs(sum(a * b for a, b in zip(v, right))))
                half_h = max(half_h, abs(sum(a * b for a, b in zip(v, up))))
    scale = max(half_h, half_w / aspect, diag * 1e-6) * margin
    camera.ParallelProjectionOn()
    camera.SetFocalPoint(cx, cy, cz)
    camera.SetPosition(cx + d[0] * diag * 2, cy + d[1] * diag * 2, cz + d[2] * diag * 2)
    camera.SetViewUp(*up)
    camera.SetParallelScale(scale)
    camera.SetClippingRange(diag * 0.5, diag * 3.5)


def _image_is_blank(image) -> bool:
    from vtkmodules.util.numpy_support import vtk_to_numpy

    scalars = image.GetPointData().GetScalars()
    if scalars is None:
        return True
    arr = vtk_to_numpy(scalars)
    return arr.size == 0 or int(arr.max()) == int(arr.min())


def _frame_bounds(model: Model, frame) -> tuple | None:
    """The box (xmin, xmax, ymin, ymax, zmin, zmax) of the parts named in ``frame``, by OCC's
    quick box (a camera frame needs no tighter one)."""
    boxes = [p.shape.bounding_box(optimal=False) for p in model.parts if p.id in frame and p.shape is not None]
    if not boxes:
        return None
    lo = [min(getattr(b.min, a) for b in boxes) for a in "XYZ"]
    hi = [max(getattr(b.max, a) for b in boxes) for a in "XYZ"]
    return lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]


def _render_vtk(model: Model, tmp: Path, size: tuple[int, int], edges: bool, tolerance: float, angular: float,
                frame=None) -> None:
    from cadquery.occ_impl.assembly import toVTKAssy
    from vtkmodules.vtkIOImage import vtkPNGWriter
    from vtkmodules.vtkRenderingCore import vtkMapper, vtkRenderer, vtkWindowToImageFilter

    from .step import to_assembly

    win = _render_window()
    try:
        assy = to_assembly(model, check=False)
        renderer = vtkRenderer()
        renderer.SetBackground(*_BACKGROUND)
        props = toVTKAssy(
            assy, edgecolor=(*_EDGE_COLOUR, 1.0), edges=edges, linewidth=1.0,
            tolerance=tolerance, angularTolerance=angular,
        )
        for i, actor in enumerate(props):
            if i % 2 == 0:  # toVTKAssy gives (faces, edges) pairs
                # the headlight alone leaves faces seen at a slant dark: lift them with ambient
                actor.GetProperty().SetAmbient(0.3)
                actor.GetProperty().SetDiffuse(0.75)
                actor.GetProperty().SetSpecular(0.15)
                actor.GetProperty().SetSpecularPower(20)
            renderer.AddActor(actor)
        bounds = _bounds(props)
        if bounds is None:
            raise PreviewError(f"model {model.name!r}: the shapes gave no triangles to draw")
        if frame is not None:  # framed on what the picture is about (the ground runs out of it)
            bounds = _frame_bounds(model, set(frame)) or bounds
        # draw edges just in front of the faces they lie on
        vtkMapper.SetResolveCoincidentTopologyToPolygonOffset()
        vtkMapper.SetResolveCoincidentTopologyPolygonOffsetParameters(1, 1)
        vtkMapper.SetResolveCoincidentTopologyLineOffsetParameters(-1, -1)
        renderer.SetUseFXAA(True)
        win.AddRenderer(renderer)
        win.SetSize(*size)
        win.SetMultiSamples(0)
        _place_camera(renderer.GetActiveCamera(), bounds, size[0] / size[1])
        win.Render()

        grab = vtkWindowToImageFilter()
        grab.SetInput(win)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        image = grab.GetOutput()
        dims = image.GetDimensions()
        if (dims[0], dims[1]) != size:
            raise PreviewError(f"VTK rendered {dims[0]}x{dims[1]} instead of {size[0]}x{size[1]}")
        if _image_is_blank(image):
            raise PreviewError("VTK rendered a blank image (no working OpenGL driver?)")
        writer = vtkPNGWriter()
        writer.SetFileName(str(tmp))
        writer.SetInputData(image)
        writer.Write()
        if writer.GetErrorCode():
            raise PreviewError(f"vtkPNGWriter failed with error code {writer.GetErrorCode()}")
    finally:
        win.Finalize()


def _subdivide(tris, normals, max_edge: float, rounds: int = 6):
    """Split triangles longer than ``max_edge`` into four, so that matplotlib's per-triangle
    depth sort (painter's algorithm) does not draw a large face over what stands on it."""
    import numpy as np

    for _ in range(rounds):
        edges = np.linalg.norm(tris - np.roll(tris, -1, axis=1), axis=2).max(axis=1)
        big = edges > max_edge
        if not big.any():
            break
        t = tris[big]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        new = np.concatenate([np.stack(q, axis=1) for q in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        tris = np.concatenate([tris[~big], new])
        normals = np.concatenate([normals[~big], np.tile(normals[big], (4, 1))])
    return tris, normals


def _render_matplotlib(model: Model, tmp: Path, size: tuple[int, int]) -> None:
    import numpy as np
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    import cadquery as cq

    from .step import part_topods

    items = [(p, cq.Shape.cast(part_topods(p))) for p in model.parts if p.shape is not None]
    bb = None
    for _, s in items:
        b = s.BoundingBox()
        bb = b if bb is None else bb.add(b)
    diag = max(bb.DiagonalLength, 1e-9)
    tol = diag / 400.0

    d = np.array(_ISO_DIRECTION, float)
    d /= np.linalg.norm(d)
    light = np.array([0.35, -0.6, 0.72])
    light /= np.linalg.norm(light)
    tris, colours = [], []
    for part, shape in items:
        verts, faces = shape.tessellate(tol, 0.3)
        if not faces:
            continue
        v = np.array([(p.x, p.y, p.z) for p in verts], float)
        f = np.asarray(faces, int)
        t = v[f]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        nn = np.linalg.norm(n, axis=1)
        ok = nn > 0
        t, n = t[ok], n[ok] / nn[ok, None]
        t, n = _subdivide(t, n, diag / 30.0)
        # two-sided lighting: an open face is lit from whichever side faces the camera
        n = np.where((n @ d)[:, None] < 0, -n, n)
        shade = 0.35 + 0.65 * np.clip(n @ light, 0.0, 1.0)
        base = np.array(part.colour, float)
        colours.append(np.clip(base[None, :] * shade[:, None], 0, 1))
        tris.append(t)
    if not tris:
        raise PreviewError(f"model {model.name!r}: the shapes gave no triangles to draw")
    tris = np.concatenate(tris)
    colours = np.concatenate(colours)

    w, h = size
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor=_BACKGROUND)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1), projection="3d", proj_type="ortho", facecolor=_BACKGROUND)
    ax.view_init(elev=math.degrees(math.asin(d[2])), azim=math.degrees(math.atan2(d[1], d[0])))
    # triangles are depth-sorted by matplotlib (painter's algorithm); edges drawn in the face
    # colour hide the seams between triangles
    coll = Poly3DCollection(tris, facecolors=colours, edgecolors=colours, linewidths=0.3)
    ax.add_collection3d(coll)
    lo = np.array([bb.xmin, bb.ymin, bb.zmin])
    hi = np.array([bb.xmax, bb.ymax, bb.zmax])
    c = (lo + hi) / 2
    r = max(float((hi - lo).max()) / 2, 1e-9)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1), zoom=1.6)
    ax.set_axis_off()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    out = np.ones((h, w, 4), dtype=np.uint8) * 255
    hh, ww = min(h, rgba.shape[0]), min(w, rgba.shape[1])
    out[:hh, :ww] = rgba[:hh, :ww]
    imsave(tmp, out, format="png")


def render_preview(
    model: Model,
    path: str | os.PathLike,
    *,
    size: tuple[int, int] = (1600, 1000),
    backend: str = "auto",
    edges: bool = True,
    tolerance: float = 5e-3,
    angular_tolerance: float = 0.3,
    frame=None,
) -> Path:
    """Write an isometric PNG of every Part with a shape; returns ``path``.

    ``backend`` is ``"auto"``, ``"vtk"`` or ``"matplotlib"`` (see the module doc). ``edges``
    (thin dark B-rep edges) and ``tolerance`` (tessellation deviation, relative to each part's
    size) and ``angular_tolerance`` (radians between facets; it sets the triangle count of
    tubes, and so the time: 0.1 is about six times slower than 0.3) apply to the VTK route; the matplotlib route draws faces only.
    ``frame``: the ids of the parts the view is fitted to (default: all; VTK route), e.g. the
    structure without the ground it stands on.
    """
    size = _check_size(size)
    if backend not in ("auto", "vtk", "matplotlib"):
        raise InputError(f"preview backend {backend!r} must be 'auto', 'vtk' or 'matplotlib'")
    if not any(p.shape is not None for p in model.parts):
        raise InputError(f"model {model.name!r} has no part with a shape; there is nothing to draw in {path}")
    path = Path(path)
    with atomic_path(path) as tmp:
        if backend == "matplotlib":
            _render_matplotlib(model, tmp, size)
        elif backend == "vtk":
            _render_vtk(model, tmp, size, edges, tolerance, angular_tolerance, frame)
        else:
            try:
                _render_vtk(model, tmp, size, edges, tolerance, angular_tolerance, frame)
            except PreviewError:
                if tmp.exists():
                    tmp.unlink()
                _render_matplotlib(model, tmp, size)
    return path
