"""Particle fields as a VTK time series (``.vtu`` files plus a ParaView ``.pvd``).

Each call of :meth:`VTKSeries.write` stores one time step as an unstructured
grid ``<basename>_<index:06d>.vtu`` holding the particles as points and one
``vertex`` cell per particle (so ParaView renders them without a filter), and
rewrites the collection file ``<basename>.pvd`` listing every step with its
time.  Both are written atomically.  Open the ``.pvd`` in ParaView to get the
animation with the physical times.

Requires :mod:`meshio` (``pip install 'fossph[vtk]'``); it is imported only
when a series is created or read.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from fossph.errors import FossphError, InputError
from fossph.io.atomic import atomic_save, atomic_write, ensure_directory
from fossph.io.tables import same_time

__all__ = ["VTKSeries", "read_pvd", "read_series", "read_pvtu"]

def _meshio() -> Any:
    try:
        import meshio
    except ImportError:  # pragma: no cover - depends on the environment
        raise FossphError("VTK output needs meshio: pip install 'fossph[vtk]'") from None
    return meshio


def _check_basename(basename: str) -> str:
    if not isinstance(basename, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.\-]*", basename):
        raise InputError(
            f"VTK basename {basename!r} must be a plain file name (letters, digits, '_', '-', '.')"
        )
    return basename


def read_pvd(path: str | os.PathLike[str]) -> list[tuple[float, str]]:
    """Entries ``(time, file)`` of a ParaView collection file, in file order.

    ``file`` is as written in the pvd (relative to the pvd's directory for
    files written by :class:`VTKSeries`).  Raises :class:`InputError` naming
    the path when it is missing or not a valid collection.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"VTK collection {p} does not exist")
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"VTK collection {p} is not valid XML: {exc}") from None
    coll = root.find("Collection")
    if root.tag != "VTKFile" or root.get("type") != "Collection" or coll is None:
        raise InputError(f"VTK collection {p} is not a ParaView collection (.pvd) file")
    entries: list[tuple[float, str]] = []
    for ds in coll.findall("DataSet"):
        file = ds.get("file")
        try:
            t = float(ds.get("timestep", "nan"))
        except ValueError:
            t = math.nan
        if not file or not math.isfinite(t):
            raise InputError(f"VTK collection {p} has a DataSet without a valid file/timestep")
        entries.append((t, file))
    return entries


def pvd_text(entries: list[tuple[float, str]]) -> str:
    """A ParaView collection (``.pvd``) listing ``(time, file)`` entries (serial and MPI series)."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for t, file in entries:
        lines.append(
            f'    <DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(file)}/>'
        )
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


_VTK_TYPES = {"float64": "Float64", "float32": "Float32", "int64": "Int64", "int32": "Int32",
              "uint8": "UInt8", "uint32": "UInt32", "uint64": "UInt64", "int8": "Int8"}


def pvtu_text(pieces: Sequence[str], fields: Mapping[str, np.ndarray]) -> str:
    """A parallel unstructured grid (``.pvtu``) over the ``.vtu`` pieces of the ranks."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="PUnstructuredGrid" version="0.1" byte_order="LittleEndian">',
             '  <PUnstructuredGrid GhostLevel="0">', "    <PPointData>"]
    for name, a in fields.items():
        comps = f' NumberOfComponents="{a.shape[1]}"' if a.ndim == 2 else ""
        lines.append(f'      <PDataArray type="{_VTK_TYPES[a.dtype.name]}" Name={quoteattr(name)}{comps}/>')
    lines += ["    </PPointData>", "    <PPoints>",
              '      <PDataArray type="Float64" NumberOfComponents="3"/>', "    </PPoints>"]
    lines += [f"    <Piece Source={quoteattr(p)}/>" for p in pieces]
    lines += ["  </PUnstructuredGrid>", "</VTKFile>", ""]
    return "\n".join(lines)


def padded_points(points: Any, writer: str) -> np.ndarray:
    """Particle positions (n, dim), dim 1 to 3, as the contiguous (n, 3) array the VTK and XDMF
    writers store (zero-padded); ``writer`` names the writer in the one-line errors."""
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{writer} points must be a numeric (n, dim) array") from None
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or not 1 <= p.shape[1] <= 3 or p.shape[0] == 0:
        raise InputError(f"{writer} points must have shape (n, dim) with n >= 1 and dim 1..3, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{writer} points contain non-finite coordinates")
    if p.shape[1] < 3:
        p = np.hstack([p, np.zeros((p.shape[0], 3 - p.shape[1]))])
    return np.ascontiguousarray(p)


class VTKSeries:
    """A growing series of particle snapshots with its ParaView collection.

    Parameters
    ----------
    directory:
        Output directory (created if missing).
    basename:
        Files are ``<basename>_000000.vtu`` ... and ``<basename>.pvd``.
    resume_time:
        ``None`` (default) starts a new series: the existing pvd, if any, is
        replaced at the first :meth:`write`.  A float resumes a restarted run:
        the existing pvd (if present) is read back, entries with a time later
        than ``resume_time`` are dropped (the pvd is rewritten at once) and new
        steps are appended after the kept ones (``math.inf`` keeps every
        entry).  The ``.vtu`` files of dropped
        entries are left on disk, unlisted; they are overwritten as the
        resumed run writes the same step indices again.
    piece, pieces:
        A series written by ``pieces`` processes (MPI ranks): this one writes
        piece ``piece`` of every step, ``<basename>_000000_<piece:04d>.vtu``, and
        the step is listed as ``<basename>_000000.pvtu`` over the pieces.  Each
        process calls :meth:`write_piece`; once every piece is on disk,
        :meth:`commit` (a no-op except on piece 0) writes the ``.pvtu`` and the
        ``.pvd``.  :meth:`write` is both, for a series of one piece.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        basename: str = "fields",
        *,
        resume_time: float | None = None,
        piece: int = 0,
        pieces: int = 1,
    ) -> None:
        _meshio()
        if not 0 <= int(piece) < int(pieces):
            raise InputError(f"VTK piece {piece!r} is not one of the {pieces!r} pieces")
        self.directory = ensure_directory(directory)
        self.basename = _check_basename(basename)
        self.pvd_path = self.directory / f"{self.basename}.pvd"
        self.piece, self.pieces = int(piece), int(pieces)
        self._entries: list[tuple[float, str]] = []
        self._indices: list[int] = []
        self._fields: dict[str, np.ndarray] = {}  # the last piece's point data (the .pvtu lists its arrays)
        if resume_time is not None:
            t = float(resume_time)
            if math.isnan(t):
                raise InputError("VTK resume time must be a number, got nan")
            if self.pvd_path.exists():
                self._load(t)
                self._write_pvd()

    @classmethod
    def open_existing(
        cls,
        directory: str | os.PathLike[str],
        basename: str = "fields",
        *,
        time: float | None = None,
    ) -> VTKSeries:
        """Re-open the series in ``directory`` to append to it.

        ``time`` is the restart time: entries later than it are dropped
        (``None`` keeps all).  Unlike ``VTKSeries(..., resume_time=t)``, a
        missing pvd raises :class:`InputError`.
        """
        pvd = Path(directory) / f"{_check_basename(basename)}.pvd"
        if not pvd.is_file():
            raise InputError(f"VTK collection {pvd} does not exist: nothing to resume")
        return cls(directory, basename, resume_time=math.inf if time is None else time)

    # -- state ---------------------------------------------------------------

    def _load(self, t: float) -> None:
        pattern = re.compile(rf"{re.escape(self.basename)}_(\d+)\.{self._suffix}")
        for et, file in read_pvd(self.pvd_path):
            if et > t and not same_time(et, t):
                continue
            m = pattern.fullmatch(file)
            idx = int(m.group(1)) if m else -1
            self._entries.append((et, file))
            self._indices.append(idx)
        self._entries_sorted_check()

    def _entries_sorted_check(self) -> None:
        times = [t for t, _ in self._entries]
        if any(b < a for a, b in zip(times, times[1:])):
            raise InputError(f"VTK collection {self.pvd_path} lists times out of order")

    @property
    def entries(self) -> list[tuple[float, str]]:
        """``(time, file name)`` of every listed step (a copy)."""
        return list(self._entries)

    @property
    def times(self) -> list[float]:
        return [t for t, _ in self._entries]

    @property
    def last_time(self) -> float | None:
        return self._entries[-1][0] if self._entries else None

    def __len__(self) -> int:
        return len(self._entries)

    def _next_index(self) -> int:
        return max(self._indices, default=-1) + 1

    @property
    def _suffix(self) -> str:
        return "vtu" if self.pieces == 1 else "pvtu"

    def _write_pvd(self) -> None:
        if self.piece != 0:
            return
        with atomic_write(self.pvd_path, "w") as fh:
            fh.write(pvd_text(self._entries))

    # -- writing -------------------------------------------------------------

    def write(
        self,
        time: float,
        points: Any,
        point_data: Mapping[str, Any] | None = None,
    ) -> Path:
        """Write one snapshot and update the pvd; returns the ``.vtu`` path.

        ``points`` is ``(n, dim)`` with ``dim`` in 1..3 (or ``(n,)`` for 1D);
        coordinates are padded with zeros to 3D.  ``point_data`` maps names to
        ``(n,)`` scalars or ``(n, k)`` arrays; ``k < 3`` is zero-padded to 3
        components so ParaView treats it as a vector.  Times must not
        decrease; a time equal to the last written one replaces that step
        (a resumed run re-writing its initial state).
        """
        target = self.write_piece(time, points, point_data)
        self.commit()
        return target

    def write_piece(
        self,
        time: float,
        points: Any,
        point_data: Mapping[str, Any] | None = None,
    ) -> Path:
        """This process's piece of one snapshot (as :meth:`write`, without the index files)."""
        meshio = _meshio()
        t = float(time)
        if not math.isfinite(t):
            raise InputError(f"VTK output time must be finite, got {time!r}")
        pts = padded_points(points, "VTK")
        n = pts.shape[0]
        data = {name: self._field(name, arr, n) for name, arr in (point_data or {}).items()}

        replace = False
        if self._entries:
            last = self._entries[-1][0]
            if same_time(t, last):
                replace = True
            elif t < last:
                raise InputError(
                    f"VTK output time {t!r} is before the last written time {last!r} in {self.pvd_path}"
                )
        if replace and self._indices[-1] >= 0:
            index = self._indices[-1]
        else:
            index = self._next_index()
        stem = f"{self.basename}_{index:06d}"
        fname = f"{stem}.vtu" if self.pieces == 1 else f"{stem}_{self.piece:04d}.vtu"

        mesh = meshio.Mesh(
            pts,
            [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))],
            point_data=data,
        )
        target = self.directory / fname
        atomic_save(target, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))

        entry = (t, f"{stem}.{self._suffix}")
        if replace:
            self._entries[-1] = entry
            self._indices[-1] = index
        else:
            self._entries.append(entry)
            self._indices.append(index)
        self._fields = data
        return target

    def commit(self) -> None:
        """List the last snapshot: the ``.pvtu`` over its pieces (several pieces) and the ``.pvd``
        (on piece 0 only, after every piece is written)."""
        if self.piece != 0 or not self._entries:
            return
        if self.pieces > 1:
            stem = self._entries[-1][1][: -len(".pvtu")]
            with atomic_write(self.directory / f"{stem}.pvtu", "w") as fh:
                fh.write(pvtu_text([f"{stem}_{r:04d}.vtu" for r in range(self.pieces)], self._fields))
        self._write_pvd()

    @staticmethod
    def _field(name: str, arr: Any, n: int) -> np.ndarray:
        if not isinstance(name, str) or not name or any(c in name for c in '<>&"\n'):
            raise InputError(f"VTK field name {name!r} must be a non-empty plain string")
        a = np.asarray(arr)
        if a.dtype == bool:
            a = a.astype(np.uint8)
        if a.dtype.kind not in "iuf":
            raise InputError(f"VTK field {name!r} must be real numeric, got dtype {a.dtype}")
        if a.ndim == 2 and a.shape[0] == n and a.shape[1] < 3:
            a = np.hstack([a, np.zeros((n, 3 - a.shape[1]), dtype=a.dtype)])
        if a.ndim not in (1, 2) or a.shape[0] != n or (a.ndim == 2 and a.shape[1] == 0):
            raise InputError(f"VTK field {name!r} must have shape ({n},) or ({n}, k), got {a.shape}")
        return np.ascontiguousarray(a)


def read_series(
    directory: str | os.PathLike[str], basename: str = "fields"
) -> list[tuple[float, Any]]:
    """Read a series back: ``[(time, meshio.Mesh), ...]`` in pvd order."""
    meshio = _meshio()
    d = Path(directory)
    pvd = d / f"{_check_basename(basename)}.pvd"
    out = []
    for t, file in read_pvd(pvd):
        f = d / file
        if not f.is_file():
            raise InputError(f"VTK file {f} listed in {pvd} does not exist")
        out.append((t, read_pvtu(f) if f.suffix == ".pvtu" else _read_vtu(meshio, f)))
    return out


def _read_vtu(meshio, f: Path):
    try:
        return meshio.read(f)
    except Exception as exc:  # meshio raises assorted types on bad files
        raise InputError(f"cannot read VTK file {f}: {exc}") from None


def read_pvtu(path: str | os.PathLike[str]):
    """A parallel ``.pvtu`` (an MPI run's pieces, one per rank) as one ``meshio.Mesh``.

    The pieces are concatenated and, when they carry ``global_index``, put in that order
    (the serial particle order), so a parallel run reads back like a serial one.
    """
    meshio = _meshio()
    p = Path(path)
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"VTK file {p} is not valid XML: {exc}") from None
    listed = [piece.get("Source") for piece in root.iter("Piece")]
    sources = [src for src in listed if src is not None]
    if root.tag != "VTKFile" or root.get("type") != "PUnstructuredGrid" or not sources or len(sources) < len(listed):
        raise InputError(f"VTK file {p} is not a parallel unstructured grid (.pvtu) with pieces")
    pts: list[np.ndarray] = []
    data: dict[str, list[np.ndarray]] = {}
    for src in sources:
        f = p.parent / src
        if not f.is_file():
            raise InputError(f"VTK piece {f} listed in {p} does not exist")
        mesh = _read_vtu(meshio, f)
        pts.append(np.asarray(mesh.points))
        for k, v in mesh.point_data.items():
            data.setdefault(k, []).append(np.asarray(v))
    points = np.concatenate(pts)
    fields = {k: np.concatenate(v) for k, v in data.items() if len(v) == len(pts)}
    if "global_index" in fields:
        order = np.argsort(fields["global_index"], kind="stable")
        points = points[order]
        fields = {k: v[order] for k, v in fields.items()}
    n = points.shape[0]
    return meshio.Mesh(points, [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))], point_data=fields)
