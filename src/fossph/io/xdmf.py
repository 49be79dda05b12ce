"""Particle fields as one HDF5 file per run and its XDMF index (``fields.h5`` + ``fields.xdmf``).

:class:`XDMFSeries` writes the same point data as :class:`fossph.io.vtk.VTKSeries`, but every
output time goes into one HDF5 file, described by an XDMF 3 index that ParaView (Xdmf3 reader),
VisIt and ``meshio.xdmf.TimeSeriesReader`` open as a time series. Layout of the HDF5 file::

    /mesh/geometry            (n, 3) float64  particle positions, zero-padded to 3D (written once)
    /mesh/topology            (n, 1) int64    one Polyvertex cell per particle (written once)
    /static/<name>            fields that do not change over the run (wall_tag, normal, material, ...)
    /steps/<slot:06d>/<name>  the fields of the slot-th output time (temperature, heat_flux)
    /steps/<slot:06d>/time    its time (NaN in a slot not yet written)

The index is a temporal collection of one Uniform grid per output time (``Name="<basename>_<slot:06d>"``);
each grid's Geometry, Topology and static Attributes point at the same datasets, so the static data is
stored once.

**Why h5py and not meshio's writer.** meshio 5.3's ``meshio.xdmf.TimeSeriesWriter`` (read in
``meshio/xdmf/time_series.py``) writes the XML index only when the writer is closed (``__exit__``),
so an interrupted run leaves an HDF5 file with no index at all; it opens the HDF5 file with mode
``"w"`` only, so a restarted run cannot continue a series; it creates the ``.h5`` next to the
current directory, not next to the index; it never flushes between steps; and it writes the mesh
once but every other field per step. The writer here is h5py; the layout is one meshio's
``TimeSeriesReader`` reads (the tests open every file with it).

**Interrupted runs.** HDF5 (without SWMR) is not safe against a writer killed while it changes the
file's structure: adding a group or dataset rewrites B-tree nodes and heaps of existing groups in
place, one ``pwrite`` after the other, and a file cut between them loses existing datasets too
(measured: a kill after the third of the 16 writes of adding one step's group made every earlier
step unreadable). So the structure is written once: the first :meth:`XDMFSeries.write` lays out
``slots`` slots, every dataset allocated then (contiguous and not filled, so the file is sparse:
it has its full length at once, the disk holds what is written), and each output after that
writes only the bytes of its own slot's datasets, into space no listed step uses. After writing
it closes the file, ``fsync``s it, and only then replaces the index atomically (temporary file,
``fsync``, rename: :mod:`fossph.io.atomic`) with one that lists the new slot. A run killed at any
moment leaves a file whose listed steps are intact and an index of every complete output (tested by
replaying every prefix of the ``pwrite`` calls of an output, and by killing a writer in the
middle of one). The exceptions: a series that outgrows its slots lays out as many again (a run
lays out exactly its number of outputs, so it never does), and the first write (nothing is listed
then). The file keeps HDF5's earliest format (no superblock status flags that a killed writer
would leave set, after which HDF5 refuses to open the file until ``h5clear``), and is opened
without HDF5's file lock, so a viewer that holds it open cannot make a run fail.

A restarted run (``resume_time``) reopens both, drops the steps after the restart time from the
index and writes the next ones into the slots they used (a slot is written only while it is not
listed: a replaced step is unlisted first). A restart that keeps no step starts the file again.

Requires :mod:`h5py` (``pip install 'fossph[xdmf]'``), imported only when a series is created or read.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from fossph.errors import FossphError, InputError
from fossph.io.atomic import _fsync_path, atomic_write, ensure_directory
from fossph.io.tables import same_time
from fossph.io.vtk import padded_points

__all__ = ["XDMFSeries", "Snapshot", "read_xdmf", "read_xdmf_index", "h5py_module"]

#: numpy dtype -> XDMF (DataType, Precision)
_XDMF_TYPES = {"float64": ("Float", "8"), "float32": ("Float", "4"), "int64": ("Int", "8"), "int32": ("Int", "4"),
               "int16": ("Int", "2"), "int8": ("Int", "1"), "uint64": ("UInt", "8"), "uint32": ("UInt", "4"),
               "uint16": ("UInt", "2"), "uint8": ("UInt", "1")}
_NUMPY_TYPES = {v: k for k, v in _XDMF_TYPES.items()}
_STEP = re.compile(r"(.+)_(\d+)")


def h5py_module() -> Any:
    """:mod:`h5py`, or a :class:`FossphError` saying how to install it."""
    try:
        import h5py
    except ImportError:  # pragma: no cover - depends on the environment
        raise FossphError("XDMF output needs h5py: pip install 'fossph[xdmf]'") from None
    return h5py


def _open(h5py: Any, path: Path, mode: str) -> Any:
    """An HDF5 file opened without HDF5's advisory file lock (where this h5py / HDF5 can)."""
    try:
        return h5py.File(path, mode, locking=False)
    except TypeError:  # pragma: no cover - h5py < 3.5 has no locking argument
        return h5py.File(path, mode)


def _check_basename(basename: str) -> str:
    if not isinstance(basename, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.\-]*", basename):
        raise InputError(f"XDMF basename {basename!r} must be a plain file name (letters, digits, '_', '-', '.')")
    return basename


def _field(name: str, arr: Any, n: int) -> np.ndarray:
    """A field as the VTK series stores it: booleans as uint8, (n, k < 3) zero-padded to 3 components."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*", name):
        raise InputError(f"XDMF field name {name!r} must be a plain name (letters, digits, '_', '-', '.')")
    a = np.asarray(arr)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if a.dtype.name not in _XDMF_TYPES:
        raise InputError(f"XDMF field {name!r} must be real numeric, got dtype {a.dtype}")
    if a.ndim == 2 and a.shape[0] == n and a.shape[1] < 3:
        a = np.hstack([a, np.zeros((n, 3 - a.shape[1]), dtype=a.dtype)])
    if a.ndim not in (1, 2) or a.shape[0] != n or (a.ndim == 2 and a.shape[1] == 0):
        raise InputError(f"XDMF field {name!r} must have shape ({n},) or ({n}, k), got {a.shape}")
    return np.ascontiguousarray(a)


def _item(dtype: str, shape: tuple[int, ...], ref: str) -> str:
    kind, precision = _XDMF_TYPES[dtype]
    dims = " ".join(str(d) for d in shape)
    return (f'<DataItem DataType="{kind}" Precision="{precision}" Dimensions="{dims}" Format="HDF">'
            f"{ref}</DataItem>")


def _attribute(name: str, shape: tuple[int, ...], dtype: str, ref: str) -> str:
    kind = "Scalar" if len(shape) == 1 else "Vector" if shape[1] == 3 else "Matrix"
    return (f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" Center="Node">'
            f"{_item(dtype, shape, ref)}</Attribute>")


_HEAD = ('<?xml version="1.0"?>\n<Xdmf Version="3.0">\n  <Domain>\n'
         '    <Grid Name="TimeSeries" GridType="Collection" CollectionType="Temporal">\n')
_TAIL = "    </Grid>\n  </Domain>\n</Xdmf>\n"


class XDMFSeries:
    """A growing series of particle snapshots in ``<basename>.h5`` with its index ``<basename>.xdmf``.

    Parameters
    ----------
    directory:
        Output directory (created if missing).
    points:
        ``(n, dim)`` particle positions (dim 1..3, zero-padded to 3D), the same at every step.
    static:
        Fields that do not change over the run (written once, listed at every step).
    basename:
        Files are ``<basename>.h5`` and ``<basename>.xdmf``.
    slots:
        How many output times the file is laid out for at the first write (a run passes its number
        of outputs). A series that outgrows them lays out as many again: the one write that changes
        the file's structure after the first (see the module's notes).
    resume_time:
        ``None`` starts a new series (an existing file of that name is replaced). A float resumes a
        restarted run: the steps listed with a time later than ``resume_time`` are dropped (the index
        is rewritten at once) and new steps follow the kept ones (``math.inf`` keeps every step).
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        points: Any,
        static: Mapping[str, Any] | None = None,
        basename: str = "fields",
        *,
        slots: int = 16,
        resume_time: float | None = None,
    ) -> None:
        self._h5py = h5py_module()
        self.directory = ensure_directory(directory)
        self.basename = _check_basename(basename)
        self.h5_path = self.directory / f"{self.basename}.h5"
        self.xdmf_path = self.directory / f"{self.basename}.xdmf"
        self.points = padded_points(points, "XDMF")
        self.n = self.points.shape[0]
        self.static = {name: _field(name, a, self.n) for name, a in (static or {}).items()}
        if isinstance(slots, bool) or not isinstance(slots, int | np.integer) or slots < 1:
            raise InputError(f"XDMF slots must be a whole number >= 1, got {slots!r}")
        self.slots = int(slots)
        if resume_time is not None and math.isnan(float(resume_time)):
            raise InputError("XDMF resume time must be a number, got nan")
        self._steps: list[tuple[float, int, str]] = []  # (time, slot, grid XML); slot k holds the k-th step
        #: the per-step fields, name -> (shape, dtype), fixed by the first write (None: no slot laid out)
        self._layout: dict[str, tuple[tuple[int, ...], str]] | None = None
        self._allocated = 0
        self._pending: tuple[float, int] | None = None  # the (time, slot) _begin made ready
        if resume_time is not None and self.h5_path.is_file() and self.xdmf_path.is_file():
            t = float(resume_time)
            self._steps = [s for s in self._read_steps() if s[0] <= t or same_time(s[0], t)]
        if self._steps:  # continue the file: its structure stays as it is
            with _open(self._h5py, self.h5_path, "r") as f:
                self._check_same(f)
                self._layout, self._allocated = _layout_of(f)
        else:  # a new file (also a restart that keeps no step: nothing listed to keep)
            with _open(self._h5py, self.h5_path, "w") as f:
                f.create_dataset("mesh/geometry", data=self.points)
                f.create_dataset("mesh/topology", data=np.arange(self.n, dtype=np.int64).reshape(-1, 1))
                for name, a in self.static.items():
                    f.create_dataset(f"static/{name}", data=a)
            _fsync_path(self.h5_path)
        self._mesh_xml = self._mesh_text()
        self._write_index()

    def _check_same(self, f: Any) -> None:
        """A resumed file must hold this run's positions and static fields."""
        for path, a in (("mesh/geometry", self.points), *((f"static/{k}", a) for k, a in self.static.items())):
            old = f.get(path)
            if old is None or old.shape != a.shape or old.dtype != a.dtype or not np.array_equal(old[()], a):
                raise InputError(f"XDMF file {self.h5_path} holds another {path} than this run: it cannot be resumed")

    # -- state ---------------------------------------------------------------
    def _read_steps(self) -> list[tuple[float, int, str]]:
        steps: list[tuple[float, int, str]] = []
        for grid in _collection(self.xdmf_path):
            t = _grid_time(grid, self.xdmf_path)
            m = _STEP.fullmatch(grid.get("Name", ""))
            if m is None or int(m.group(2)) != len(steps):
                raise InputError(f"XDMF index {self.xdmf_path}: step {len(steps)} is not named "
                                 f"{self.basename}_{len(steps):06d}; it cannot be resumed")
            steps.append((t, int(m.group(2)), "      " + ET.tostring(grid, encoding="unicode").strip() + "\n"))
        times = [s[0] for s in steps]
        if any(b < a for a, b in zip(times, times[1:])):
            raise InputError(f"XDMF index {self.xdmf_path} lists times out of order")
        return steps

    @property
    def times(self) -> list[float]:
        return [t for t, _, _ in self._steps]

    @property
    def last_time(self) -> float | None:
        return self._steps[-1][0] if self._steps else None

    def __len__(self) -> int:
        return len(self._steps)

    def _ref(self, path: str) -> str:
        return f"{self.h5_path.name}:{path}"

    def _mesh_text(self) -> str:
        return (f'<Topology TopologyType="Polyvertex" NumberOfElements="{self.n}" NodesPerElement="1">'
                f'{_item("int64", (self.n, 1), self._ref("/mesh/topology"))}</Topology>'
                f'<Geometry GeometryType="XYZ">{_item("float64", self.points.shape, self._ref("/mesh/geometry"))}</Geometry>'
                + "".join(_attribute(k, a.shape, a.dtype.name, self._ref(f"/static/{k}")) for k, a in self.static.items()))

    def _write_index(self) -> None:
        with atomic_write(self.xdmf_path, "w") as fh:
            fh.write(_HEAD + "".join(xml for _, _, xml in self._steps) + _TAIL)

    # -- writing -------------------------------------------------------------
    def write(self, time: float, point_data: Mapping[str, Any] | None = None) -> None:
        """Write one output time: its fields into the HDF5 file, then the index listing it.

        ``point_data`` maps names to ``(n,)`` or ``(n, k)`` arrays (``k < 3`` zero-padded to 3), the
        same names, shapes and dtypes at every step. Times must not decrease; a time equal to the last
        written one replaces that step (a resumed run re-writing its initial state).
        """
        data = {name: _field(name, a, self.n) for name, a in (point_data or {}).items()}
        group = self._begin(time, {k: (a.shape, a.dtype.name) for k, a in data.items()})
        with _open(self._h5py, self.h5_path, "r+") as f:
            g = f[group]
            g["time"][()] = self._pending[0]  # type: ignore[index]
            for name, a in data.items():
                g[name][...] = a
        self._commit()

    def _begin(self, time: float, layout: Mapping[str, tuple[tuple[int, ...], str]]) -> str:
        """Check an output time and its fields; return the HDF5 group of the slot it goes into, laid
        out and unlisted (the caller writes its ``time`` and fields into it, then :meth:`_commit`
        lists it)."""
        t = float(time)
        if not math.isfinite(t):
            raise InputError(f"XDMF output time must be finite, got {time!r}")
        layout = dict(layout)
        clash = sorted(set(layout) & (set(self.static) | {"time"}))
        if clash:
            raise InputError(f"XDMF field {clash[0]!r} is a static field or the step's time, not a per-step field")
        if self._layout is not None and layout != self._layout:
            raise InputError(f"XDMF step fields {_describe(layout)} differ from the series' {_describe(self._layout)}")
        if self._steps:
            last = self._steps[-1][0]
            if same_time(t, last):  # replace the last step: unlist its slot before writing it again
                self._steps.pop()
                self._write_index()
            elif t < last:
                raise InputError(f"XDMF output time {t!r} is before the last written time {last!r} in {self.xdmf_path}")
        slot = len(self._steps)
        if self._layout is None or slot >= self._allocated:
            self._layout = layout
            self._allocate(self._allocated + self.slots)
        self._pending = (t, slot)
        return f"/steps/{slot:06d}"

    def _commit(self) -> None:
        """fsync the HDF5 file, then list the slot :meth:`_begin` returned in the index."""
        if self._pending is None:
            raise RuntimeError("XDMFSeries._commit without _begin")
        (t, slot), self._pending = self._pending, None
        _fsync_path(self.h5_path)
        group = f"/steps/{slot:06d}"
        assert self._layout is not None
        xml = (f'      <Grid Name="{self.basename}_{slot:06d}" GridType="Uniform"><Time Value="{t!r}"/>'
               f"{self._mesh_xml}"
               + "".join(_attribute(k, shape, dtype, self._ref(f"{group}/{k}")) for k, (shape, dtype) in self._layout.items())
               + "</Grid>\n")
        self._steps.append((t, slot, xml))
        self._write_index()

    def _allocate(self, stop: int) -> None:
        """Lay out the slots up to ``stop``: each a group ``/steps/NNNNNN`` of the fields of
        :attr:`_layout` and a scalar ``time`` (NaN until written), every dataset allocated now
        (contiguous, not filled: the file is sparse until written), so that writing a step later
        changes no HDF5 structure, only the bytes of its own datasets."""
        assert self._layout is not None
        h5py = self._h5py
        with _open(h5py, self.h5_path, "r+") as f:
            for slot in range(self._allocated, stop):
                g = f.require_group(f"/steps/{slot:06d}")
                for name, (shape, dtype) in self._layout.items():
                    g.create_dataset(name, shape=shape, dtype=dtype, dcpl=_early(h5py, fill=False))
                g.create_dataset("time", shape=(), dtype="float64", dcpl=_early(h5py, fill=True), fillvalue=np.nan)
        _fsync_path(self.h5_path)
        self._allocated = stop


def _early(h5py: Any, fill: bool) -> Any:
    """A dataset creation property list: storage allocated at creation, filled (with the fill value) or not."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5py.h5d.FILL_TIME_ALLOC if fill else h5py.h5d.FILL_TIME_NEVER)
    return dcpl


def _layout_of(f: Any) -> tuple[dict[str, tuple[tuple[int, ...], str]] | None, int]:
    """The per-step fields of an open series file (those of slot 0) and how many slots it has."""
    steps = f.get("steps")
    slots = sorted(k for k in steps if k.isdigit()) if steps is not None else []
    if not slots:
        return None, 0
    first = steps[slots[0]]
    layout = {k: (tuple(d.shape), d.dtype.name) for k, d in first.items() if k != "time"}
    return layout, len(slots)


def _describe(layout: Mapping[str, tuple[tuple[int, ...], str]]) -> str:
    return "{" + ", ".join(f"{k}: {dtype}{list(shape)}" for k, (shape, dtype) in layout.items()) + "}"


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class Snapshot:
    """One output time of an XDMF series: ``points`` (n, 3) and ``point_data`` (name -> array), the
    attributes of a ``meshio.Mesh`` that :func:`fossph.io.vtk.read_series` returns."""

    points: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)


def _collection(path: Path) -> list[ET.Element]:
    if not path.is_file():
        raise InputError(f"XDMF index {path} does not exist")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"XDMF index {path} is not valid XML: {exc}") from None
    coll = root.find("Domain/Grid[@GridType='Collection']")
    if root.tag != "Xdmf" or coll is None or coll.get("CollectionType") != "Temporal":
        raise InputError(f"XDMF index {path} is not an XDMF temporal collection")
    return [g for g in coll if g.tag == "Grid"]


def _grid_time(grid: ET.Element, path: Path) -> float:
    node = grid.find("Time")
    try:
        t = float(node.get("Value", "nan")) if node is not None else math.nan
    except ValueError:
        t = math.nan
    if not math.isfinite(t):
        raise InputError(f"XDMF index {path} has a step without a valid time")
    return t


def read_xdmf_index(path: str | os.PathLike[str]) -> list[float]:
    """The times an XDMF index lists, in file order."""
    p = Path(path)
    return [_grid_time(g, p) for g in _collection(p)]


class _Reader:
    """HDF5 datasets named by the DataItems of an index, each read once (static fields are shared)."""

    def __init__(self, index: Path):
        self.index = index
        self.h5py = h5py_module()
        self.files: dict[Path, Any] = {}
        self.cache: dict[tuple[Path, str], np.ndarray] = {}

    def read(self, item: ET.Element | None) -> np.ndarray:
        if item is None or item.get("Format") != "HDF" or not (item.text or "").strip():
            raise InputError(f"XDMF index {self.index}: only HDF data items are read")
        name, _, h5path = item.text.strip().partition(":")  # type: ignore[union-attr]
        file = self.index.parent / name
        key = (file, h5path)
        if key not in self.cache:
            if file not in self.files:
                if not file.is_file():
                    raise InputError(f"HDF5 file {file} listed in {self.index} does not exist")
                try:
                    self.files[file] = _open(self.h5py, file, "r")
                except OSError as exc:
                    raise InputError(f"cannot read HDF5 file {file}: {exc}") from None
            try:
                a = np.asarray(self.files[file][h5path][()])
            except (KeyError, OSError) as exc:
                raise InputError(f"cannot read {h5path} of {file} (listed in {self.index}): {exc}") from None
            dtype = _NUMPY_TYPES.get((item.get("DataType", "Float"), item.get("Precision", "4")))
            self.cache[key] = a if dtype is None else a.astype(dtype, copy=False)
        return self.cache[key]

    def close(self) -> None:
        for f in self.files.values():
            f.close()


def read_xdmf(path: str | os.PathLike[str]) -> list[tuple[float, Snapshot]]:
    """Read an XDMF series back: ``[(time, Snapshot), ...]`` in index order (datasets the steps share,
    the positions and static fields, are read once and shared).

    fossph reads with h5py rather than ``meshio.xdmf.TimeSeriesReader``, which reads every
    attribute of every step again, the static fields included.
    """
    p = Path(path)
    reader = _Reader(p)
    out = []
    try:
        for grid in _collection(p):
            t = _grid_time(grid, p)
            geometry = grid.find("Geometry")
            points = reader.read(geometry.find("DataItem") if geometry is not None else None)
            data = {a.get("Name", ""): reader.read(a.find("DataItem")) for a in grid.findall("Attribute")
                    if a.get("Center", "Node") == "Node"}
            out.append((t, Snapshot(points, data)))
    finally:
        reader.close()
    return out
