"""3D pictures of slices through a solid with pyvista, off-screen to PNG: ``fossph plot DIR --pyvista``.

pyvista (and VTK under it) is optional, part of the ``plot`` extra (``pip install 'fossph[plot]'``),
imported only here; where VTK cannot open an off-screen window (no libGL / OSMesa / EGL) the
rendering fails with a one-line :class:`~fossph.errors.FossphError` (the flat slices need none of it). The
particles are tetrahedralised once (VTK's Delaunay with an ``alpha`` of a few particle spacings, so a
hole is not filled in), cut by the planes (:class:`fossph.io.slices.Plane`) and drawn in perspective,
coloured by temperature on one scale for every time, with the outline of the particles' bounding box
and the probes as white points. The flat pictures of the same planes are
:func:`fossph.io.plots.slice_figures` (matplotlib; no VTK needed).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FossphError, InputError
from ..geometry import spread_subset
from .atomic import atomic_save
from .slices import Plane, parse_plane, particle_spacings

__all__ = ["require_pyvista", "render_slices", "EXTRA", "MAX_RENDER_POINTS"]

EXTRA = "pip install 'fossph[plot]'"
#: larger particle sets are tetrahedralised from an evenly spread subset of this many
MAX_RENDER_POINTS = 200_000
#: tetrahedra with a circumradius above this many particle spacings are dropped (holes stay open)
ALPHA_SPACINGS = 1.5


def require_pyvista() -> Any:
    """The pyvista module (set to render off-screen, VTK's warnings off), or a one-line error: naming
    the extra where pyvista is not installed, the cause where it (or VTK's libraries) cannot load."""
    try:
        import pyvista
    except ModuleNotFoundError as err:
        if err.name and err.name.split(".")[0] in ("pyvista", "vtk", "vtkmodules"):
            raise FossphError(f"--pyvista needs pyvista: {EXTRA}") from None
        raise _cannot_render(err) from None
    except (ImportError, OSError) as err:
        raise _cannot_render(err) from None
    pyvista.OFF_SCREEN = True
    try:  # "bad X server connection" and the like: VTK falls back to off-screen rendering by itself
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

        vtkObject.GlobalWarningDisplayOff()
        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    except (ImportError, AttributeError):  # pragma: no cover - older VTK
        pass
    return pyvista


def _cannot_render(err: BaseException) -> FossphError:
    first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return FossphError(f"--pyvista: VTK cannot render off-screen here ({first}); it needs libGL, OSMesa "
                       f"or EGL (e.g. apt-get install libgl1 libosmesa6); the matplotlib slices need none")


def render_slices(
    paths: Sequence[str | os.PathLike[str]],
    points: Any,
    temperatures: Sequence[Any],
    times: Sequence[float],
    planes: Sequence[Any],
    *,
    probes: Mapping[str, Any] | None = None,
    title: str | None = None,
    label: str = "T",
    window: tuple[int, int] = (900, 700),
) -> list[Path]:
    """One PNG per time (``paths``): the planes cut through the tetrahedralised particles, rendered
    off-screen. Returns the paths."""
    from scipy.spatial import cKDTree

    pv = require_pyvista()
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise InputError(f"3D rendering needs (n, 3) points, got shape {x.shape}")
    if len(paths) != len(temperatures) or len(times) != len(temperatures):
        raise InputError(f"got {len(paths)} file names and {len(times)} times for {len(temperatures)} fields")
    keep = spread_subset(x, MAX_RENDER_POINTS)
    xs = x[keep]
    d = float(np.median(particle_spacings(cKDTree(xs), xs)))
    mesh = pv.PolyData(xs).delaunay_3d(alpha=ALPHA_SPACINGS * d)
    fields = [np.asarray(T, dtype=float).reshape(-1)[keep] for T in temperatures]
    finite = np.concatenate([f[np.isfinite(f)] for f in fields] or [np.zeros(0)])
    if finite.size == 0:
        raise InputError("no finite temperatures to render")
    clim = (float(finite.min()), float(finite.max()))
    if not clim[1] > clim[0]:
        clim = (clim[0] - 1e-3, clim[1] + 1e-3)
    chosen = [q if isinstance(q, Plane) else parse_plane(str(q), "plane") for q in planes]
    written = []
    for path, t, f in zip(paths, times, fields):
        mesh.point_data["T"] = f
        plotter = None
        try:
            plotter = pv.Plotter(off_screen=True, window_size=list(window))
            _scene(plotter, mesh, chosen, x.mean(axis=0), clim, label, probes)
            plotter.add_text((f"{title}, " if title else "") + f"t = {float(t):.4g}", font_size=11)
            shot = plotter.screenshot
            written.append(atomic_save(path, lambda tmp: shot(str(tmp))))
        except (RuntimeError, OSError, ImportError) as err:  # no OpenGL context, no libGL
            raise _cannot_render(err) from None
        finally:
            if plotter is not None:
                plotter.close()
    return written


def _scene(plotter: Any, mesh: Any, planes: Sequence[Plane], centre: np.ndarray, clim: tuple[float, float],
           label: str, probes: Mapping[str, Any] | None) -> None:
    """The cuts of ``mesh`` by ``planes`` (one colour scale ``clim``, one scalar bar), its outline and
    the probes (white points, labelled), seen from the (1, 1, 1) direction."""
    bar = True  # one scalar bar, from the first slice drawn
    for plane in planes:
        origin = centre.copy()
        origin[plane.axis] = plane.value
        cut = mesh.slice(normal=np.eye(3)[plane.axis], origin=origin)
        if cut.n_points:
            plotter.add_mesh(cut, scalars="T", clim=clim, cmap="inferno", show_scalar_bar=bar,
                             scalar_bar_args={"title": label, "n_labels": 5})
            bar = False
    plotter.add_mesh(mesh.outline(), color="black")
    if probes:
        q = np.array([np.asarray(v, dtype=float) for v in probes.values()]).reshape(-1, 3)
        plotter.add_point_labels(q, list(probes), point_size=10, point_color="white",
                                 render_points_as_spheres=True, font_size=12, shape_opacity=0.5,
                                 always_visible=True)
    plotter.camera_position = "iso"
