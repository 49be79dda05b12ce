"""The example cases shipped with fossph (``src/fossph/examples/*.toml``): their names and files.

``fossph examples`` lists them; :meth:`fossph.app.case.CaseFile.load` accepts an example's name
wherever it accepts a path.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from ..errors import InputError
from .expressions import suggest

__all__ = ["examples_dir", "list_examples", "example_path", "example_base", "example_files"]


def examples_dir() -> Traversable:
    """The folder of the shipped examples (a :mod:`importlib.resources` traversable)."""
    return resources.files("fossph") / "examples"


def list_examples() -> dict[str, str]:
    """Names of the shipped example cases with their one-line descriptions (sorted by name)."""
    out = {}
    for entry in sorted(examples_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            try:
                data = tomllib.loads(entry.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError:  # pragma: no cover - shipped files are tested
                data = {}
            out[entry.name[:-5]] = str(data.get("description", ""))
    return out


def example_path(name: str) -> Traversable:
    """The shipped file of example ``name`` (a :mod:`importlib.resources` traversable)."""
    names = list_examples()
    if name not in names:
        raise InputError(f"unknown example {name!r}{suggest(name, names)}; examples: {', '.join(names)}")
    return examples_dir() / f"{name}.toml"


#: the origin :meth:`fossph.app.case.CaseFile.load` gives a case loaded by its example name
EXAMPLE_ORIGIN = "example "


def example_base(origin: str) -> Path | None:
    """The folder an example's relative file paths (a mesh file) are read from, for a case whose
    origin is ``"example NAME"``; None for any other origin (or examples not on the file system)."""
    if not origin.startswith(EXAMPLE_ORIGIN) or origin[len(EXAMPLE_ORIGIN):] not in list_examples():
        return None
    folder = Path(str(examples_dir()))
    return folder if folder.is_dir() else None


def example_files(name: str) -> list[Traversable]:
    """The shipped files example ``name`` reads besides its case file (its ``[domain] file``, its
    scan path ``[source] path``)."""
    data = tomllib.loads(example_path(name).read_text(encoding="utf-8"))
    out = []
    for file in (data.get("domain", {}).get("file"), data.get("source", {}).get("path")):
        if isinstance(file, str) and not Path(file).is_absolute() and (examples_dir() / file).is_file():
            out.append(examples_dir() / file)
    return out
