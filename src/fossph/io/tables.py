"""Probe time histories (CSV) and JSON summaries.

* :class:`ProbeTable` -- ``time,<name1>,<name2>,...`` CSV, one row per
  recorded time, values written as the shortest text that reads back bit-exact
  (``repr``), times without float noise (``0.05``).  :meth:`ProbeTable.append`
  appends one whole line with a single ``write`` and flushes it (no rewrite, no
  ``fsync`` per row: dense histories cost microseconds a row); a crash can at worst
  leave a torn last line, which the reader drops.  :meth:`ProbeTable.close` (also
  at every :meth:`ProbeTable.sync`) fsyncs.  :meth:`ProbeTable.resume` re-opens a
  table for a restarted run (an atomic rewrite).
* :func:`read_probes` -- read such a table back.
* :func:`write_json` / :func:`read_json` -- atomic, pretty-printed JSON that
  understands numpy scalars and arrays and refuses NaN/inf.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fossph.errors import InputError
from fossph.io.atomic import atomic_write

__all__ = ["ProbeTable", "read_probes", "write_json", "read_json", "same_time", "read_number_rows"]

_TIME_RTOL = 1e-12


def same_time(a: float, b: float) -> bool:
    """Whether two output times denote the same step (relative tolerance 1e-12)."""
    return a == b or abs(a - b) <= _TIME_RTOL * max(abs(a), abs(b))

_NAME_RE = re.compile(r"[^,\s\"'][^,\"'\n\r]*")


def _fmt(v: float) -> str:
    """The shortest text that reads back as the same double (``0.05``, not ``0.050000000000000003``)."""
    return repr(float(v))


_fmt_time = _fmt  # times too: exact, and without the noise of %.17g


def _check_names(names: Sequence[str]) -> list[str]:
    if isinstance(names, str):
        raise InputError("probe names must be a sequence of strings, not a single string")
    out = [n for n in names]
    for n in out:
        if not isinstance(n, str) or not _NAME_RE.fullmatch(n) or n != n.strip():
            raise InputError(
                f"probe name {n!r} is not usable as a CSV column (no commas, quotes, newlines, "
                "leading/trailing spaces)"
            )
        if n == "time":
            raise InputError("probe name 'time' is reserved for the time column")
    dup = {n for n in out if out.count(n) > 1}
    if dup:
        raise InputError(f"duplicate probe names: {', '.join(sorted(dup))}")
    return out


class ProbeTable:
    """CSV table of probe values over time.

    ``ProbeTable(path, names)`` starts a new table (replacing any existing
    file) containing only the header ``time,<name1>,...``.  Use
    :meth:`resume` to continue an existing table after a restart.
    """

    _fd: int | None  # the open descriptor: set by the first append, None once closed

    def __init__(self, path: str | os.PathLike[str], names: Sequence[str]) -> None:
        self.path = Path(path)
        self.names = _check_names(names)
        self._last_time: float | None = None
        self._last_row_offset = 0
        with atomic_write(self.path, "w") as fh:
            fh.write(self._header())
        self._size = len(self._header().encode("utf-8"))

    def _header(self) -> str:
        return ",".join(["time", *self.names]) + "\n"

    @property
    def last_time(self) -> float | None:
        """Time of the last row (``None`` for an empty table)."""
        return self._last_time

    @classmethod
    def resume(
        cls,
        path: str | os.PathLike[str],
        time: float,
        names: Sequence[str] | None = None,
    ) -> ProbeTable:
        """Re-open ``path`` for a run restarted at ``time``.

        Rows with a time later than ``time`` are removed (the file is
        rewritten atomically), as is an incomplete last line left by a crash.
        If ``names`` is given it must match the header; if the file does not
        exist a new table is started with ``names`` (``InputError`` when
        ``names`` is ``None``).
        """
        p = Path(path)
        t = float(time)
        if math.isnan(t):
            raise InputError("probe resume time must be a number, got nan")
        if not p.exists():
            if names is None:
                raise InputError(f"probe table {p} does not exist: nothing to resume")
            return cls(p, names)
        header, rows = _parse(p)
        if names is not None and list(_check_names(names)) != header:
            raise InputError(
                f"probe table {p} has columns {', '.join(header)}, expected {', '.join(names)}"
            )
        kept: list[str] = []
        last: float | None = None
        for rt, line in rows:
            if rt > t and not same_time(rt, t):
                break
            kept.append(line)
            last = rt
        self = cls.__new__(cls)
        self.path = p
        self.names = header
        head = self._header()
        with atomic_write(p, "w") as fh:
            fh.write(head)
            fh.writelines(kept)
        self._size = len(head.encode("utf-8")) + sum(len(s.encode("utf-8")) for s in kept)
        self._last_row_offset = self._size - (len(kept[-1].encode("utf-8")) if kept else 0)
        self._last_time = last
        return self

    def append(self, time: float, values: Sequence[float] | Mapping[str, float] | Any) -> None:
        """Append one row.

        ``values`` is a sequence/array with one value per name (in order) or a
        mapping ``name -> value``.  Non-finite values are written as
        ``nan``/``inf``.  Times must not decrease; a time equal to the last
        row's replaces that row (a resumed run re-recording its start).
        """
        t = float(time)
        if not math.isfinite(t):
            raise InputError(f"probe time must be finite, got {time!r}")
        if isinstance(values, Mapping):
            missing = [n for n in self.names if n not in values]
            if missing:
                raise InputError(f"probe values missing for: {', '.join(missing)}")
            vals = [values[n] for n in self.names]
        else:
            try:
                vals = list(np.asarray(values, dtype=np.float64).reshape(-1))
            except (TypeError, ValueError):
                raise InputError("probe values must be real numbers") from None
        if len(vals) != len(self.names):
            raise InputError(f"expected {len(self.names)} probe values, got {len(vals)}")
        try:
            fvals = [float(v) for v in vals]
        except (TypeError, ValueError):
            raise InputError("probe values must be real numbers") from None
        line = ",".join([_fmt_time(t), *(_fmt(v) for v in fvals)]) + "\n"
        data = line.encode("utf-8")

        if self._last_time is not None and same_time(t, self._last_time):
            offset = self._last_row_offset
        elif self._last_time is not None and t < self._last_time:
            raise InputError(
                f"probe time {t!r} is before the last recorded time {self._last_time!r} in {self.path}"
            )
        else:
            offset = self._size
        try:
            fd = self._descriptor()
            if offset != self._size:  # replace the last row
                os.ftruncate(fd, offset)
            os.lseek(fd, offset, os.SEEK_SET)
            if os.write(fd, data) != len(data):
                raise OSError(28, "short write (disk full?)")
        except FileNotFoundError:
            raise InputError(f"probe table {self.path} disappeared while the run was writing it") from None
        except OSError as exc:
            self.close(sync=False)
            raise InputError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self._last_row_offset = offset
        self._size = offset + len(data)
        self._last_time = t

    def _descriptor(self) -> int:
        fd = getattr(self, "_fd", None)
        if fd is None:
            if not self.path.is_file():
                raise FileNotFoundError(self.path)
            fd = self._fd = os.open(self.path, os.O_WRONLY)
            if os.fstat(fd).st_size != self._size:
                os.ftruncate(fd, self._size)
        return fd

    def sync(self) -> None:
        """Make the rows written so far durable (fsync)."""
        fd = getattr(self, "_fd", None)
        if fd is not None:
            try:
                os.fsync(fd)
            except OSError as exc:
                raise InputError(f"cannot write {self.path}: {exc.strerror or exc}") from None

    def close(self, sync: bool = True) -> None:
        """fsync (unless ``sync=False``) and close the file; a later :meth:`append` reopens it."""
        fd = getattr(self, "_fd", None)
        if fd is not None:
            try:
                if sync:
                    self.sync()
            finally:
                self._fd = None
                os.close(fd)

    def __del__(self):  # pragma: no cover - garbage collection
        fd = getattr(self, "_fd", None)
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass


def _parse(path: Path) -> tuple[list[str], list[tuple[float, str]]]:
    """Header names and ``(time, raw line)`` rows of a probe CSV.

    A final line without newline or with the wrong field count is treated as
    an interrupted write and dropped; any other malformed line raises.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"probe table {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read probe table {path}: {exc}") from None
    lines = text.splitlines(keepends=True)
    if not lines or not lines[0].endswith("\n"):
        raise InputError(f"probe table {path} has no header line")
    cols = lines[0].rstrip("\r\n").split(",")
    if cols[0] != "time":
        raise InputError(f"probe table {path}: first column must be 'time', got {cols[0]!r}")
    names = cols[1:]
    rows: list[tuple[float, str]] = []
    for i, line in enumerate(lines[1:], start=2):
        last = i == len(lines)
        if not line.strip():
            continue
        fields = line.rstrip("\r\n").split(",")
        ok = line.endswith("\n") and len(fields) == len(cols)
        if ok:
            try:
                vals = [float(f) for f in fields]
            except ValueError:
                ok = False
        if not ok:
            if last:
                break  # interrupted write
            raise InputError(f"probe table {path}: malformed line {i}")
        rows.append((vals[0], line if line.endswith("\n") else line + "\n"))
    return names, rows


def read_probes(path: str | os.PathLike[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a probe table: ``(times, {name: values})`` as float64 arrays."""
    p = Path(path)
    names, rows = _parse(p)
    if rows:
        data = np.array([[float(f) for f in line.rstrip("\r\n").split(",")] for _, line in rows])
    else:
        data = np.zeros((0, len(names) + 1))
    return data[:, 0].copy(), {n: data[:, j + 1].copy() for j, n in enumerate(names)}


# -- JSON ----------------------------------------------------------------------


def _to_json(obj: Any, key: str) -> Any:
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            raise InputError(f"cannot write {v} to JSON at {key or 'top level'}: JSON has no NaN/inf")
        return v
    if isinstance(obj, (complex, np.complexfloating)):
        raise TypeError(f"cannot write a complex number to JSON at {key or 'top level'}")
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise TypeError(f"cannot write a {obj.dtype} array to JSON at {key or 'top level'}")
        if obj.ndim == 0:
            return _to_json(obj.item(), key)
        return [_to_json(v, f"{key}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if isinstance(k, np.generic):
                k = k.item()
            if not isinstance(k, (str, int, float, bool)) and k is not None:
                raise TypeError(f"JSON object keys must be strings, got {type(k).__name__} at {key or 'top level'}")
            sk = k if isinstance(k, str) else json.dumps(k)
            out[sk] = _to_json(v, f"{key}.{sk}" if key else sk)
        return out
    if isinstance(obj, (list, tuple)):
        return [_to_json(v, f"{key}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"cannot write {type(obj).__name__} to JSON at {key or 'top level'}")


def write_json(path: str | os.PathLike[str], obj: Any, *, indent: int = 2) -> Path:
    """Write ``obj`` as pretty JSON, atomically; returns the path.

    numpy scalars/arrays become numbers/lists, paths become strings, tuples
    lists.  A NaN or infinite value raises :class:`InputError` (a
    ``ValueError``) naming its key, e.g. ``errors.L2[3]``, and nothing is
    written.  Unsupported types raise ``TypeError`` naming the key.
    """
    data = _to_json(obj, "")
    text = json.dumps(data, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"
    p = Path(path)
    with atomic_write(p, "w") as fh:
        fh.write(text)
    return p


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file; a missing or invalid file raises :class:`InputError` naming it."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"JSON file {p} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read JSON file {p}: {exc}") from None


def read_number_rows(path: str | os.PathLike[str], field: str) -> list[tuple[list[float], int]]:
    """The rows of numbers of a small CSV input file (a scan path, a c_p table), each with its line
    number: blank lines and lines starting with ``#`` are skipped, and so is a line of names before the
    first row (a header); any other cell that is not a number is a one-line error naming ``field``,
    the file and the line."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"{field}: cannot read {str(path)!r}: {err.strerror}") from None
    rows: list[tuple[list[float], int]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not cells or not cells[0] or cells[0].startswith("#"):
            continue
        try:
            rows.append(([float(c) for c in cells], lineno))
        except ValueError:
            if not rows and not any(_is_number(c) for c in cells):
                continue  # a header
            raise InputError(f"{field}: {str(path)!r} line {lineno}: not a number in {','.join(cells)}") from None
    return rows


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True
