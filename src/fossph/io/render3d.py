"""3D pictures of slices through a solid with pyvista, off-screen to PNG: ``fossph plot DIR --pyvista``.

pyvista (and VTK under it) is optional, part of the ``plot`` extra (``pip install 'fossph[plot]'``),
imported only here; where VTK cannot open an off-screen window (no libGL / OSMesa / EGL) the
rendering fails with a one-line :class:`~fossph.errors.FossphError` (the flat slices need none of it).
Each plane is the grid of a :class:`fossph.io.slices.Slicer` -- the same interpolation and the same
blank holes as the flat pictures of :func:`fossph.io.plots.slice_figures` -- placed in 3D, coloured by
temperature on one scale for every time, with the outline of the particles' bounding box and the
probes as labelled white points, seen from the (1, 1, 1) direction (unlit: the colours are the scale's).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FossphError, InputError
from .atomic import atomic_save
from .slices import Plane, Slicer, parse_plane, particle_spacings

__all__ = ["require_pyvista", "render_slices", "EXTRA"]

EXTRA = "pip install 'fossph[plot]'"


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
    """One PNG per time (``paths``): the slices of the field on ``planes`` (:class:`fossph.io.slices.Plane`
    or ``"x=0.5"`` texts) rendered in 3D, off-screen. Returns the paths."""
    from scipy.spatial import cKDTree

    pv = require_pyvista()
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise InputError(f"3D rendering needs (n, 3) points, got shape {x.shape}")
    if len(paths) != len(temperatures) or len(times) != len(temperatures):
        raise InputError(f"got {len(paths)} file names and {len(times)} times for {len(temperatures)} fields")
    fields = [np.asarray(T, dtype=float).reshape(-1) for T in temperatures]
    finite = np.concatenate([f[np.isfinite(f)] for f in fields] or [np.zeros(0)])
    if finite.size == 0:
        raise InputError("no finite temperatures to render")
    clim = (float(finite.min()), float(finite.max()))
    if not clim[1] > clim[0]:
        clim = (clim[0] - 1e-3, clim[1] + 1e-3)
    tree = cKDTree(x)
    spacing = particle_spacings(tree, x)
    slicers = [Slicer(x, q if isinstance(q, Plane) else parse_plane(str(q), "plane"), tree=tree, spacing=spacing)
               for q in planes]
    grids = [_grid(pv, sl) for sl in slicers]
    outline = pv.Box(bounds=np.column_stack([x.min(axis=0), x.max(axis=0)]).ravel()).outline()
    written = []
    for path, t, f in zip(paths, times, fields):
        plotter = None
        try:
            plotter = pv.Plotter(off_screen=True, window_size=list(window))
            for i, (sl, grid) in enumerate(zip(slicers, grids)):
                if grid.n_cells == 0:
                    continue
                grid.point_data["T"] = sl(f).ravel()[grid.point_data["row"]]
                plotter.add_mesh(grid.copy(), scalars="T", clim=clim, cmap="inferno", lighting=False,
                                 show_scalar_bar=i == 0, scalar_bar_args={"title": label, "n_labels": 5})
            plotter.add_mesh(outline, color="black")
            if probes:
                q = np.array([np.asarray(v, dtype=float) for v in probes.values()]).reshape(-1, 3)
                plotter.add_point_labels(q, list(probes), point_size=10, point_color="white",
                                         render_points_as_spheres=True, font_size=12, shape_opacity=0.5,
                                         always_visible=True)
            plotter.add_text((f"{title}, " if title else "") + f"t = {float(t):.4g}", font_size=11)
            plotter.camera_position = "iso"
            shot = plotter.screenshot
            written.append(atomic_save(path, lambda tmp: shot(str(tmp))))
        except (RuntimeError, OSError, ImportError) as err:  # no OpenGL context, no libGL
            raise _cannot_render(err) from None
        finally:
            if plotter is not None:
                plotter.close()
    return written


def _grid(pv: Any, sl: Slicer) -> Any:
    """The cells of the slicer's grid whose four corners are inside the solid, as a pyvista mesh in 3D
    (an unstructured grid; point data ``row``: each point's place in the flattened slice)."""
    a, b = sl.plane.in_plane
    U, V = np.meshgrid(sl.u, sl.v)  # (nv, nu), as the slices
    coords: list[np.ndarray] = [np.empty(0)] * 3
    coords[a], coords[b] = U[..., None], V[..., None]
    coords[sl.plane.axis] = np.full_like(U[..., None], sl.plane.value)
    grid = pv.StructuredGrid(*coords)  # points and cells in Fortran order of (nv, nu, 1)
    grid.point_data["row"] = np.arange(U.size).reshape(U.shape).ravel(order="F")
    ok = sl.inside
    cells = ok[:-1, :-1] & ok[1:, :-1] & ok[:-1, 1:] & ok[1:, 1:]
    return grid.extract_cells(np.flatnonzero(cells.ravel(order="F")))
