"""The field series of a run directory, whichever format wrote it: :func:`read_fields`.

Shared by :func:`fossph.load` (:mod:`fossph.io.results`) and the plots of a run
(:mod:`fossph.app.figures`), which :meth:`fossph.RunResults.plot` calls: kept apart from both, so
that neither imports the other.
"""

from __future__ import annotations

from pathlib import Path

from .vtk import read_series
from .xdmf import read_xdmf

__all__ = ["read_fields"]


def read_fields(directory: Path) -> list:
    """The field series of a run directory, ``[(time, mesh), ...]`` (``mesh.points``, ``mesh.point_data``):
    its VTK series (``fields.pvd``), else its XDMF file (``fields.xdmf``, :func:`fossph.io.xdmf.read_xdmf`),
    else none."""
    d = Path(directory)
    if (d / "fields.pvd").is_file():
        return read_series(d)
    if (d / "fields.xdmf").is_file():
        return read_xdmf(d / "fields.xdmf")
    return []
