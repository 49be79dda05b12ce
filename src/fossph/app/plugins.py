"""The case-file plugin hook: ``plugins = ["my_walls.py", "package.module"]``.

Each entry is imported before the rest of the case is parsed, so that the wall conditions (and
schemes) it registers can be named in the same case file. An entry ending in ``.py`` or holding
a path separator is a file, relative to the case file's directory (then to the current
directory); any other entry is an importable module name. A file is imported once per process,
under its stem as module name when that is free (so ``import my_walls`` elsewhere gives the same
module and the same classes), else under a name made unique from its path. A bad entry is a
one-line :class:`~fossph.errors.InputError` naming ``plugins[i]``.

Plugins are Python code and run with the user's rights: a case file with ``plugins`` is as
trusted as the modules it names.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from ..errors import InputError
from .schema import describe, fail

__all__ = ["load_plugins"]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _is_path(entry: str) -> bool:
    return entry.endswith(".py") or "/" in entry or "\\" in entry


def _find(entry: str, base: Path | None, field: str) -> Path:
    given = Path(entry).expanduser()
    if given.is_absolute():
        places = [given]
    else:
        places = ([base / given] if base is not None else []) + [Path.cwd() / given]
    for path in places:
        if path.is_file():
            return path.resolve()
    where = " or ".join(str(p.parent) for p in places)
    raise fail(field, f"plugin file {entry!r} not found (looked in {where})")


def _import_file(path: Path, field: str) -> ModuleType:
    for module in list(sys.modules.values()):  # imported already (by this hook or by the user)
        file = getattr(module, "__file__", None)
        if file and Path(file).resolve() == path:
            return module
    name = path.stem
    if not name.isidentifier() or name in sys.modules:
        name = f"fossph_plugin_{name if name.isidentifier() else 'file'}_{hashlib.sha1(str(path).encode()).hexdigest()[:10]}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise fail(field, f"cannot import {str(path)!r} as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:
        del sys.modules[name]
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise fail(field, f"importing {str(path)!r} failed: {_one_line(exc)}") from None
    return module


def load_plugins(entries: Any, base: Path | None) -> list[ModuleType]:
    """Import the case file's ``plugins`` (a list of file paths or module names); ``base`` is the
    case file's directory (None for a case given as text). Returns the modules."""
    if not isinstance(entries, list):
        raise fail("plugins", f"expected an array of file paths or module names, got {describe(entries)}")
    modules = []
    for i, entry in enumerate(entries):
        field = f"plugins[{i}]"
        if not isinstance(entry, str) or not entry.strip():
            raise fail(field, f"expected a file path or a module name, got {describe(entry)}")
        entry = entry.strip()
        if _is_path(entry):
            modules.append(_import_file(_find(entry, base, field), field))
            continue
        try:
            modules.append(importlib.import_module(entry))
        except InputError as exc:
            raise fail(field, f"importing {entry!r} failed: {exc}") from None
        except ModuleNotFoundError as exc:
            missing = exc.name if exc.name else entry
            raise fail(field, f"no module named {missing!r} (a module name, or a .py file path)") from None
        except Exception as exc:  # noqa: BLE001 - any failure of the user's module, in one line
            raise fail(field, f"importing {entry!r} failed: {_one_line(exc)}") from None
    return modules
