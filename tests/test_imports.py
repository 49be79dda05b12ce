"""Every module of fossph imports on its own, and the package has no import cycle.

Each module is imported first thing in a process of its own (forked from a parent that holds
numpy and scipy but no fossph module, so that the hundred imports take seconds, not minutes): an
import that works only after some other fossph module was loaded fails here. The package and the
command are also imported in a fresh interpreter. The cycle check reads the import statements
(module level and inside functions) and fails on any cycle among fossph's modules, so that no
function-level import is left that exists only to break one. The same graph holds the layers: the
numerical core imports nothing of the application layer, the parallel runs, validation or plots
(:data:`LAYERS`), no module imports the package's ``__init__`` for a name, and case files are read
in ``fossph.app`` only. The old module paths that moved are gone (fossph has never been released).
"""

from __future__ import annotations

import ast
import importlib.util
import multiprocessing
import os
import pathlib
import subprocess
import sys
import traceback

import pytest

SRC = pathlib.Path(importlib.util.find_spec("fossph").origin).parent
#: third-party modules a module may need without fossph requiring them (optional extras)
OPTIONAL = {"numba", "mpi4py", "meshio", "matplotlib", "skfem", "shapely", "trimesh", "tqdm", "pyamg",
            "threadpoolctl", "gmsh"}


def _modules() -> dict[str, tuple[pathlib.Path, bool]]:
    out = {}
    for path in sorted(SRC.rglob("*.py")):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        package = parts[-1] == "__init__"
        if package:
            parts = parts[:-1]
        out[".".join(parts)] = (path, package)
    return out


MODULES = _modules()


def _import_alone(name: str, conn) -> None:
    try:
        if any(m == "fossph" or m.startswith("fossph.") for m in sys.modules):
            conn.send(("error", "fossph was already imported in the child"))
            return
        importlib.import_module(name)
        conn.send(("ok", ""))
    except ModuleNotFoundError as err:
        root = (err.name or "").split(".")[0]
        conn.send(("optional", root) if root in OPTIONAL else ("error", traceback.format_exc()))
    except BaseException:  # noqa: BLE001 - reported to the parent
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


def test_every_module_imports_on_its_own():
    """Run by this file as a script, in an interpreter that has not loaded fossph."""
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("needs the fork start method")
    out = subprocess.run([sys.executable, __file__], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-6000:]
    assert f"{len(MODULES)} modules" in out.stdout


def _check_all(ctx) -> None:
    failed = {}
    names = [n for n in MODULES if not n.endswith(".__main__")]  # importing one runs its command
    workers = max(1, min(4, os.cpu_count() or 1))  # forked children, each imports one module
    running: list = []

    def collect(item) -> None:
        name, proc, parent = item
        status, text = parent.recv() if parent.poll(120) else ("error", "no answer in 120 s")
        proc.join(30)
        if status == "error":
            failed[name] = text

    for name in names:
        if len(running) >= workers:
            collect(running.pop(0))
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_import_alone, args=(name, child))
        proc.start()
        child.close()
        running.append((name, proc, parent))
    for item in running:
        collect(item)
    if failed:
        raise SystemExit("\n".join(f"{k}:\n{v}" for k, v in failed.items()))
    print(f"{len(MODULES)} modules imported on their own (the __main__ wrappers are run, not imported)")


@pytest.mark.parametrize("name", ["fossph", "fossph.cli"])
def test_fresh_interpreter(name):
    out = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", f"import {name}"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-4000:]


# --------------------------------------------------------------------------- import cycles
def _edges(name: str) -> set[str]:
    """The fossph modules ``name`` imports anywhere in its text (module level or in functions)."""
    path, package = MODULES[name]
    base = name if package else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base.split(".")
                mod = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if sub in MODULES else mod)
    # a package's own ancestors are loaded before it whatever it imports: not an edge
    return {m for m in out if m in MODULES and m != name and not name.startswith(m + ".")}


def import_cycles() -> list[list[str]]:
    """Strongly connected components (more than one module) of fossph's import graph."""
    graph = {m: _edges(m) for m in MODULES}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    assert import_cycles() == []


def test_cycle_check_sees_a_cycle(tmp_path, monkeypatch):
    """The check itself: two modules importing each other inside functions are found."""
    (tmp_path / "a.py").write_text("def f():\n    from . import b\n")
    (tmp_path / "b.py").write_text("from .a import f\n")
    fake = {"pkg.a": (tmp_path / "a.py", False), "pkg.b": (tmp_path / "b.py", False)}
    monkeypatch.setattr(sys.modules[__name__], "MODULES", fake)
    assert import_cycles() == [["pkg.a", "pkg.b"]]


#: what the parent loads before forking (fossph's own imports are then what each child does)
PRELOAD = ("numpy", "scipy.sparse", "scipy.sparse.linalg", "scipy.spatial", "scipy.optimize", "scipy.special",
           "scipy.integrate", "numba", "tomllib", "json", "argparse", "concurrent.futures",
           "matplotlib.pyplot", "meshio", "shapely", "trimesh", "skfem", "tqdm", "threadpoolctl")

if __name__ == "__main__":
    for _name in PRELOAD:
        try:
            importlib.import_module(_name)
        except ImportError:
            pass
    _check_all(multiprocessing.get_context("fork"))


# --------------------------------------------------------------------------- layers
#: the numerical core (the solver, usable without case files, MPI, validation or plots)
CORE = ("kernels", "particles", "geometry", "neighbors", "ordering", "material", "boundary", "conditions", "operators",
        "stepping", "stability", "model", "reference", "efg", "paper_cases")
#: (the layer, what it must not import, directly or through other modules)
LAYERS = [(CORE, ("app", "cli", "validate", "parallel", "io.plots")), (("shapes",), ("app",))]
#: edges of the graph that break a layer and are known; each names the item of its issue that removes it
KNOWN: set[tuple[str, str]] = set()


def _in(module: str, layer) -> bool:
    rel = module.removeprefix("fossph.")
    return any(rel == part or rel.startswith(part + ".") for part in layer)


def layer_violations() -> list[str]:
    """Each module of a layer that reaches a module it must not import, with the chain of imports."""
    graph = {m: {e for e in _edges(m) if (m, e) not in KNOWN} for m in MODULES}
    out = []
    for layer, banned in LAYERS:
        for start in (m for m in MODULES if _in(m, layer)):
            came_from = {start: ""}
            todo = [start]
            while todo:
                v = todo.pop()
                for w in sorted(graph[v]):
                    if w in came_from:
                        continue
                    came_from[w] = v
                    if _in(w, banned):
                        chain = [w]
                        while chain[-1] != start:
                            chain.append(came_from[chain[-1]])
                        out.append(" -> ".join(reversed(chain)))
                    else:
                        todo.append(w)
    return out


def test_layers():
    assert layer_violations() == []


def test_layer_check_sees_an_indirect_import(tmp_path, monkeypatch):
    """The check itself: a core module reaching the application layer through another module."""
    (tmp_path / "m.py").write_text("def f():\n    from .io import tables\n")
    (tmp_path / "t.py").write_text("from ..app.case import CaseFile\n")
    fake = {"fossph.model": (tmp_path / "m.py", False), "fossph.io.tables": (tmp_path / "t.py", False),
            "fossph.app.case": (tmp_path / "t.py", False)}
    monkeypatch.setattr(sys.modules[__name__], "MODULES", fake)
    assert layer_violations() == ["fossph.model -> fossph.io.tables -> fossph.app.case"]


def _imports(name: str) -> list[tuple[str, str]]:
    """(module, name) of every import in ``name``'s text; name is "" for ``import module``."""
    path, package = MODULES[name]
    base = name if package else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                parts = base.split(".")
                mod = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            out += [(mod, a.name) for a in node.names]
    return out


def test_no_module_imports_the_package_init_for_a_name():
    """``__version__`` lives in the leaf ``fossph._version``; names come from the module that defines them."""
    found = [f"{m}: {mod}{' ' + name if name else ''}" for m in MODULES if m != "fossph"
             for mod, name in _imports(m)
             if mod == "fossph" and f"fossph.{name}" not in MODULES and (m, "fossph") not in KNOWN]
    assert found == []


def test_every_known_exception_is_still_there():
    """An exception whose import went must go from :data:`KNOWN` too (so none outlives its reason)."""
    for module, target in KNOWN:
        assert module in MODULES and target in {m for m, _ in _imports(module)}, (module, target)


def test_case_files_are_read_in_the_application_layer():
    readers = sorted(m for m in MODULES for mod, _ in _imports(m) if mod == "tomllib")
    assert readers and all(_in(m, ("app",)) for m in readers), readers


#: the module paths that moved (issue 12 and before) and no longer import
REMOVED = ("analysis", "assembly", "exact", "fast", "fem", "implicit", "integrators", "positive", "schemes",
           "spectrum", "io.budget", "io.case", "io.expressions", "io.observers", "shapes.spec", "_deprecated")


@pytest.mark.parametrize("old", REMOVED)
def test_old_module_paths_are_gone(old):
    assert f"fossph.{old}" not in MODULES
    out = subprocess.run([sys.executable, "-c", f"import fossph.{old}"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "ModuleNotFoundError" in out.stderr, out.stderr[-2000:]


def test_no_alias_of_a_removed_path():
    import fossph

    assert not hasattr(fossph, "fast")
    assert all("deprecat" not in path.read_text().lower() for path, _ in MODULES.values())


def test_nothing_names_a_removed_path():
    """Code, docstrings, tests, docs, benchmarks and examples name each module by its path (CHANGELOG.md
    keeps the history)."""
    import re

    root = SRC.parent.parent
    old = re.compile(r"(?<![\w.])fossph\.(" + "|".join(re.escape(o) for o in REMOVED) + r")\b")
    texts = [p for d in ("src", "tests", "benchmarks", "docs") for p in (root / d).rglob("*")
             if p.suffix in (".py", ".md", ".toml", ".rst", ".txt")] + [root / "README.md"]
    tests_of_removal = {pathlib.Path(__file__).resolve(), pathlib.Path(__file__).resolve().with_name("test_doc_paths.py")}
    found = [f"{p.relative_to(root)}:{i}: {line.strip()}" for p in texts if p.resolve() not in tests_of_removal and p.is_file()
             for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1) if old.search(line)]
    assert found == [], "\n".join(found)


def test_the_version_has_one_source():
    """``fossph._version`` is the leaf module that pyproject.toml reads the version from."""
    import tomllib

    import fossph
    from fossph import _version

    project = tomllib.loads((SRC.parent.parent / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "fossph._version.__version__"}
    assert fossph.__version__ is _version.__version__ and _imports("fossph._version") == []
