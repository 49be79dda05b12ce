"""Every fossph name that README.md and docs/*.md give exists: module paths import, the attributes
named after them resolve, and ``fossph/...`` file paths are files of the package.

Read are: dotted ``fossph.x.y`` names anywhere in the text (prose, backticks and code blocks); the
names of ``from fossph.x import a, b`` lines; backticked ``sub.x`` names whose first word is one of
fossph's subpackages (``stepping.sdirk``, ``app.case``); the ``.x`` siblings or children that the
README's module table lists beside a full name (``fossph.operators.fourth``, ``.mehrstellen``); and
``src/fossph/...`` or ``fossph/...`` file paths. A module reached as an attribute must be reached by
its own path: ``fossph.exact`` (an attribute of the package that is ``fossph.reference.exact``) is a
stale module path, ``fs.exact`` is not read.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = Path(importlib.util.find_spec("fossph").origin).parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: files a run writes, not names of the package
NOT_NAMES = {"fossph.log"}
#: third-party modules of optional extras: a name that needs a missing one is skipped
OPTIONAL = {"numba", "mpi4py", "meshio", "matplotlib", "skfem", "shapely", "trimesh", "tqdm", "pyamg",
            "threadpoolctl", "gmsh"}
SUBPACKAGES = sorted(p.parent.name for p in SRC.glob("*/__init__.py"))

_DOTTED = re.compile(r"(?<![\w./-])fossph(?:\.[A-Za-z_]\w*)+")
_FROM = re.compile(r"^\s*from\s+(fossph[\w.]*)\s+import\s+(\([^)]*\)|[^\n#]*)", re.M)
_SUB = re.compile(rf"`((?:{'|'.join(SUBPACKAGES)})(?:\.[A-Za-z_]\w*)+)")
_PATH = re.compile(r"(?<![\w./-])(?:src/)?fossph/[\w/.-]+\.(?:py|toml)")
_ROW = re.compile(r"^\| *`(fossph(?:\.\w+)+)`([^|]*)\|", re.M)


def named(text: str) -> set[str]:
    """The fossph names ``text`` gives: dotted names (resolved later) and ``fossph/`` paths."""
    out = {m.rstrip(".") for m in _DOTTED.findall(text)} - NOT_NAMES
    for module, names in _FROM.findall(text):
        for item in names.strip("()").split(","):
            if item.split():
                out.add(f"{module}.{item.split()[0]}")  # ``a as b`` names a
    out.update(f"fossph.{m}" for m in _SUB.findall(text))
    for first, rest in _ROW.findall(text):
        for rel in re.findall(r"`(\.\w+(?:\.\w+)*)`", rest):
            out.add(f"{first}|{rel}")  # a child or a sibling of ``first``: resolved later
    out.update(_PATH.findall(text))
    return out


def resolve(name: str) -> object:
    """The object ``name`` is; AssertionError (naming why) if it names nothing of fossph."""
    if "/" in name:
        path = SRC.parent / name.removeprefix("src/")
        assert path.is_file(), f"{name}: no such file in the package"
        return path
    if "|" in name:
        first, rel = name.split("|")
        tried = [first + rel, first.rpartition(".")[0] + rel]
        for cand in tried:
            try:
                return resolve(cand)
            except AssertionError:
                pass
        raise AssertionError(f"{rel} beside {first}: neither {' nor '.join(tried)} exists")
    parts = name.split(".")
    obj: object = importlib.import_module(parts[0])
    path = parts[0]
    for part in parts[1:]:
        path = f"{path}.{part}"
        if isinstance(obj, types.ModuleType) and hasattr(obj, "__path__"):
            try:
                obj = importlib.import_module(path)
                continue
            except ModuleNotFoundError as err:
                if err.name != path:
                    raise
        assert hasattr(obj, part), f"{name}: {path} does not exist"
        obj = getattr(obj, part)
        if isinstance(obj, types.ModuleType):
            assert obj.__name__ == path, f"{name}: {path} is not a module path; the module is {obj.__name__}"
    return obj


NAMES = sorted({(doc.relative_to(ROOT).as_posix(), n) for doc in DOCS for n in named(doc.read_text())})


@pytest.mark.parametrize("doc,name", NAMES, ids=[f"{d}:{n}" for d, n in NAMES])
def test_named_module_path_exists(doc, name):
    try:
        resolve(name)
    except ModuleNotFoundError as err:
        if (err.name or "").split(".")[0] in OPTIONAL:
            pytest.skip(f"needs {err.name}")
        raise AssertionError(f"{doc} names {name}: {err}") from None
    except AssertionError as err:
        raise AssertionError(f"{doc} names {err}") from None


def test_the_reader_finds_names_of_every_form():
    text = ("`fossph.operators.positive.PositiveConduction`, `fossph.log`, `.fossph.lock`, `material.k`\n"
            "| `fossph.operators.fourth`, `.mehrstellen` | with `stepping.sdirk` |\n"
            "| `fossph.stability` (`.step`) | (`src/fossph/examples/plate.toml`)\n\n"
            "    from fossph.app.case import CaseFile, OutputOptions as O  # comment\n"
            "    from fossph.boundary import (\n        Dirichlet,\n        Flux,\n    )\n")
    assert named(text) == {
        "fossph.operators.positive.PositiveConduction", "fossph.operators.fourth", "fossph.operators.fourth|.mehrstellen",
        "fossph.stepping.sdirk", "fossph.stability", "fossph.stability|.step", "src/fossph/examples/plate.toml",
        "fossph.app.case", "fossph.app.case.CaseFile", "fossph.app.case.OutputOptions", "fossph.boundary",
        "fossph.boundary.Dirichlet", "fossph.boundary.Flux"}
    for name in named(text):
        resolve(name)
    assert len(NAMES) > 50  # README and the docs are read


@pytest.mark.parametrize("stale, why", [
    ("fossph.fast", "does not exist"),                     # a removed module
    ("fossph.exact.plate", "is not a module path"),        # the package's attribute, not the module's path
    ("fossph.operators.positive.Nothing", "does not exist"),
    ("fossph.operators.fourth|.nothing", "neither"),
    ("src/fossph/examples/none.toml", "no such file"),
])
def test_a_stale_name_fails(stale, why):
    with pytest.raises(AssertionError, match=re.escape(why)):
        resolve(stale)
