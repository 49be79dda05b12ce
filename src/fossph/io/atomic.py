"""Atomic file replacement.

Every output file of fossph is written to a temporary file in the target's
directory, flushed to disk (``fsync``) and then moved over the target with
:func:`os.replace`, so a reader (ParaView, a plotting script, a restarted run)
never sees a half-written file and a crash leaves the previous version intact.

Two entry points:

* :func:`atomic_write` -- a context manager yielding an open file object;
* :func:`atomic_save` -- for libraries that want a *filename* (meshio,
  matplotlib, numpy).  The temporary name keeps the target's extension
  (``.fields_000000.tmpXXXX.vtu``) because those libraries choose the format
  from it.

Parent directories are created when missing.  Problems a user can fix (a
directory that cannot be created or written, a target that is a directory)
raise :class:`fossph.errors.InputError`; an exception raised by the caller's
own code is re-raised unchanged after the temporary file has been removed.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from fossph.errors import InputError

__all__ = ["atomic_write", "atomic_save", "ensure_directory", "DirectoryLock"]

_UMASK: int | None = None
_UMASK_LOCK = threading.Lock()


def _umask() -> int:
    """The process umask (read once; ``os.umask`` can only be read by setting it)."""
    global _UMASK
    if _UMASK is None:
        with _UMASK_LOCK:
            if _UMASK is None:
                old = os.umask(0o022)
                os.umask(old)
                _UMASK = old
    return _UMASK


#: errors of a full or failing disk: reported naming the file being written
_FULL = frozenset(getattr(errno, name) for name in ("ENOSPC", "EDQUOT", "EFBIG", "EIO", "EROFS")
                  if hasattr(errno, name))


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def ensure_directory(directory: str | os.PathLike[str]) -> Path:
    """Create ``directory`` (and parents) if needed and check it is writable.

    Returns the directory as a :class:`~pathlib.Path`.  Raises
    :class:`InputError` when it cannot be created or written.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"cannot use {d} as output directory: it exists and is not a directory") from None
    except OSError as exc:
        raise InputError(f"cannot create output directory {d}: {_why(exc)}") from None
    if not d.is_dir():
        raise InputError(f"cannot use {d} as output directory: it is not a directory")
    if not os.access(d, os.W_OK | os.X_OK):
        raise InputError(f"output directory {d} is not writable")
    return d


def _make_temp(path: Path) -> tuple[int, Path]:
    """Create an empty temporary file next to ``path`` keeping its extension."""
    if path.name in ("", ".", ".."):
        raise InputError(f"cannot write {path}: not a file name")
    ensure_directory(path.parent)
    if path.is_dir():
        raise InputError(f"cannot write {path}: it is a directory")
    try:
        fd, tmp = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.stem}.tmp", suffix=path.suffix
        )
    except OSError as exc:
        raise InputError(f"cannot write {path}: {_why(exc)}") from None
    return fd, Path(tmp)


def _target_mode(path: Path) -> int:
    """Permission bits the file would get if created normally (or keeps, if it exists)."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


def _fsync_path(path: Path) -> None:
    """Best-effort fsync of an existing file given by name."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    """Best-effort fsync of a directory so the rename itself is durable (POSIX)."""
    if os.name != "posix":
        return
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _remove_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def _commit(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the target's permissions and move it over ``path``."""
    with contextlib.suppress(OSError):
        os.chmod(tmp, _target_mode(path))
    try:
        os.replace(tmp, path)
    except OSError as exc:
        _remove_quietly(tmp)
        raise InputError(f"cannot write {path}: {_why(exc)}") from None
    _fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike[str],
    mode: str = "w",
    *,
    encoding: str = "utf-8",
    newline: str | None = "\n",
) -> Iterator[IO[Any]]:
    """Open a temporary file for writing; on success it atomically replaces ``path``.

    ``mode`` is ``"w"`` (text, ``encoding``/``newline`` apply; lines end with
    ``"\\n"`` by default on every platform) or ``"wb"`` (binary).  If the body
    of the ``with`` block raises, the temporary file is removed, ``path`` is
    left untouched and the exception propagates.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', not {mode!r}")
    target = Path(path)
    fd, tmp = _make_temp(target)
    try:
        if mode == "wb":
            fh: IO[Any] = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        os.close(fd)
        _remove_quietly(tmp)
        raise
    try:
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        _remove_quietly(tmp)
        if exc.errno in _FULL:  # disk full / quota / read-only: say which file could not be written
            raise InputError(f"cannot write {target}: {_why(exc)}") from None
        raise
    except BaseException:
        _remove_quietly(tmp)
        raise
    _commit(tmp, target)


def atomic_save(
    path: str | os.PathLike[str], writer: Callable[[Path], object]
) -> Path:
    """Call ``writer(tmp_path)`` and atomically move the result to ``path``.

    ``tmp_path`` is a :class:`~pathlib.Path` in the same directory with the
    same extension as ``path`` (``.name.tmpXXXX.ext``); it already exists
    (empty) and the writer is expected to overwrite it.  If the writer raises,
    the temporary file is removed, ``path`` is untouched and the exception
    propagates.  Returns ``path`` as a :class:`~pathlib.Path`.

    The writer must write exactly to the name it is given: ``np.save`` or
    ``np.savez`` add ``.npy``/``.npz`` to names lacking that extension, so
    pass them an open file from :func:`atomic_write` instead when the target
    has another extension.
    """
    target = Path(path)
    fd, tmp = _make_temp(target)
    os.close(fd)
    try:
        writer(tmp)
        if not tmp.is_file():
            raise InputError(f"writing {target} failed: the writer did not produce {tmp.name}")
        _fsync_path(tmp)
    except OSError as exc:
        _remove_quietly(tmp)
        if exc.errno in _FULL:
            raise InputError(f"cannot write {target}: {_why(exc)}") from None
        raise
    except BaseException:
        _remove_quietly(tmp)
        raise
    _commit(tmp, target)
    return target


class DirectoryLock:
    """An exclusive lock on an output directory: ``DIR/.fossph.lock`` held with ``flock``.

    Two runs writing one directory would mix their files; the second one is refused with a
    message naming the first one's pid.  The kernel drops the lock when the process ends, on
    every path (SIGKILL included), so a stale lock file never blocks a later run.  Without
    ``fcntl`` (Windows) no lock is taken.
    """

    NAME = ".fossph.lock"

    def __init__(self) -> None:
        self.fd: int | None = None
        self.directory: Path | None = None

    def acquire(self, directory: str | os.PathLike[str]) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            return
        d = Path(directory)
        if self.fd is not None:
            if self.directory == d:
                return
            self.release()
        path = d / self.NAME
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"cannot lock output directory {d}: {_why(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                other = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
            except OSError:
                other = "unknown"
            os.close(fd)
            raise InputError(f"output directory {d} is in use by another fossph run (pid {other}); wait for it "
                             "to finish or choose another directory with -o DIR") from None
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        self.fd, self.directory = fd, d

    def release(self) -> None:
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self.fd, 0)
            with contextlib.suppress(OSError):
                os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = self.directory = None

    def __enter__(self) -> "DirectoryLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
