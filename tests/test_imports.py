"""Every module of fossph imports on its own, and the package has no import cycle.

Each module is imported first thing in a process of its own (forked from a parent that holds
numpy and scipy but no fossph module, so that the hundred imports take seconds, not minutes): an
import that works only after some other fossph module was loaded fails here. The package and the
command are also imported in a fresh interpreter. The cycle check reads the import statements
(module level and inside functions) and fails on any cycle among fossph's modules, so that no
function-level import is left that exists only to break one.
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
            "threadpoolctl"}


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
    import warnings

    warnings.simplefilter("ignore", DeprecationWarning)  # the old paths warn by design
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
           "scipy.integrate", "numba", "tomllib", "json", "argparse", "concurrent.futures")

if __name__ == "__main__":
    for _name in PRELOAD:
        try:
            importlib.import_module(_name)
        except ImportError:
            pass
    _check_all(multiprocessing.get_context("fork"))
