"""The example cases shipped with fossph (``src/fossph/examples/*.toml``): their names and files.

``fossph examples`` lists them; :meth:`fossph.app.case.CaseFile.load` accepts an example's name
wherever it accepts a path.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from importlib.resources.abc import Traversable

from ..errors import InputError
from .expressions import suggest

__all__ = ["examples_dir", "list_examples", "example_path", "example_data_files"]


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


def example_data_files(name: str) -> list[Traversable]:
    """The files example ``name`` reads beside it (``NAME.csv``, a scan path), to copy out with it."""
    return sorted((e for e in examples_dir().iterdir() if e.name.startswith(f"{name}.") and e.name != f"{name}.toml"),
                  key=lambda e: e.name)


def example_path(name: str) -> Traversable:
    """The shipped file of example ``name`` (a :mod:`importlib.resources` traversable)."""
    names = list_examples()
    if name not in names:
        raise InputError(f"unknown example {name!r}{suggest(name, names)}; examples: {', '.join(names)}")
    return examples_dir() / f"{name}.toml"
