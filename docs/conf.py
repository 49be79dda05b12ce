"""Sphinx configuration of fossph's documentation site.

Build (from the repository root; ``pip install -e ".[docs]"`` first)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The pages are the markdown documents of ``docs/`` as they are (read by myst-parser), an API
reference generated from the docstrings (autodoc + autosummary + napoleon; stubs written to
``docs/api/``) and a gallery of examples (sphinx-gallery: ``docs/gallery/plot_*.py`` run at build
time, written to ``docs/auto_examples/``).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
sys.path.insert(0, str(SRC))  # document the checkout's sources, installed or not
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(SRC), os.environ.get("PYTHONPATH", "")) if p)
os.environ.setdefault("MPLBACKEND", "Agg")

import fossph  # noqa: E402

# the package's ``__main__`` modules run their command line when imported (autosummary's scan of a
# package imports its submodules): stand-ins keep them from reading sphinx's arguments
for _main in ("fossph.__main__", "fossph.parallel.__main__", "fossph.validate.__main__"):
    sys.modules.setdefault(_main, __import__("types").ModuleType(_main))

project = "fossph"
author = "fossph developers"
copyright = "fossph developers, MIT licence"
release = fossph.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "gallery/README.rst", "**/sg_execution_times.rst", "sg_execution_times.rst"]

# -- markdown (the documents of docs/ as they are) ----------------------------------------------
myst_heading_anchors = 4  # GitHub-style slugs: the documents' "#exact-solutions" links resolve
myst_enable_extensions = ["dollarmath"]

# -- API reference ------------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
# optional extras that a docs build may lack: their modules still document
autodoc_mock_imports: list[str] = []
napoleon_google_docstring = True
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # an ``Attributes`` section as fields: the attributes are documented once, as members
add_module_names = False

# -- gallery ------------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "abort_on_example_error": False,  # every failing example is reported (and fails the -W build)
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "write_computation_times": True,
}

# -- HTML ---------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"fossph {release}"
html_static_path: list[str] = []


# -- the package's exports: one table, kept in step with ``fossph.__all__`` ------------------------
def _export_rows() -> list[tuple[str, str]]:
    """``(name, cross-reference)`` for each name of ``fossph.__all__``, pointing at where it is defined."""
    import inspect

    rows = []
    for name in fossph.__all__:
        obj = getattr(fossph, name)
        if inspect.ismodule(obj):
            ref = f":mod:`{obj.__name__}`"
        elif inspect.isclass(obj):
            ref = f":class:`~{obj.__module__}.{obj.__qualname__}`"
        elif callable(obj):
            ref = f":func:`~{obj.__module__}.{obj.__qualname__}`"
        else:
            ref = f"``{obj!r}``"
        rows.append((name, ref))
    return rows


# -- the sources' parameter lists ----------------------------------------------------------------
# fossph's numpy-style sections mostly write ``name : what it is`` (a description after the colon,
# not a type); napoleon would read that description as the type. Such a line becomes ``name`` with
# the description on the next line; a real type (``x : array_like``, ``H : float``) stays as it is.
_FIELD_SECTIONS = {"Parameters", "Other Parameters", "Attributes", "Keyword Arguments"}
_FIELD = re.compile(r"^(?P<indent> *)(?P<names>[\w*][\w*, ]*?) : (?P<rest>.+)$")


_BARE_NAME = re.compile(r"^[\w*]+(, [\w*]+)*$")  # ``name`` alone, its description below


_ONE_TYPE = r"[A-Za-z_][\w.]*(\[[\w., |\[\]]*\])?"
_TYPE = re.compile(rf"^{_ONE_TYPE}( \| {_ONE_TYPE})*$")  # ``float``, ``np.ndarray``, ``dict[str, float] | None``


def _is_type(text: str) -> bool:
    """Whether ``text`` after ``name :`` reads as a type (a dotted name, subscripts, ``|``), not prose."""
    text = text.strip()
    return len(text) <= 60 and bool(_TYPE.match(text))


_PROSE: dict[tuple[str, str], list[str]] = {}  # attribute docstrings napoleon is to leave as they are


def _restore_prose(app, what, name, obj, options, lines: list[str]) -> None:
    """After napoleon: put back the attribute docstrings :func:`_descriptions_after_names` kept."""
    kept = _PROSE.pop((what, name), None)
    if kept is not None:
        lines[:] = kept


def _descriptions_after_names(app, what, name, obj, options, lines: list[str]) -> None:
    """Rewrite ``name : description`` fields (above) in place; prose after a field list (a paragraph
    at the fields' indentation after a blank line, which napoleon would read as more fields) goes
    under a ``Notes`` heading."""
    if what in ("attribute", "property", "data") and lines:
        # napoleon reads an attribute's first line ``type: description``; the house style's first lines
        # are prose with a colon (``Area (2D) or volume (3D): the sum ...``): such a docstring skips napoleon
        head, colon, _ = lines[0].partition(":")
        if colon and not _is_type(head):
            _PROSE[(what, name)] = list(lines)
        return
    section, base = None, 0
    out: list[str] = []
    for i, line in enumerate(lines):
        stripped = line.strip()
        underline = lines[i + 1].strip() if i + 1 < len(lines) else ""
        indent = len(line) - len(line.lstrip())
        if underline and set(underline) == {"-"} and len(underline) >= len(stripped) > 0:
            section, base = stripped, indent
        elif section in _FIELD_SECTIONS and stripped and indent == base:
            m = _FIELD.match(line)
            if m and not _is_type(m["rest"]):
                out += [f"{m['indent']}{m['names']}", f"{m['indent']}    {m['rest']}"]
                continue
            if not m and i > 0 and not lines[i - 1].strip() and not _BARE_NAME.match(stripped):
                out += [" " * base + "Notes", " " * base + "-----"]
                section = "Notes"
        out.append(line)
    lines[:] = out


# -- cross-references -------------------------------------------------------------------------------
# The docstrings name objects as their readers import them: ``fossph.HeatModel`` (an export of the
# package), ``InputError`` (imported into the module that mentions it), ``shapes.Polygon``. Sphinx
# knows each object under the module that defines it; a reference it cannot place is looked up as a
# Python object (from the referring module, then from the package) and sent to that object's page,
# else to the one documented object whose dotted name ends with it. What is left is a warning
# (``nitpicky``: the -W build fails on it), but for the standard library's and numpy's types, which
# this site does not document.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:(class|obj|data|mod|func|meth|exc)", r"(typing|collections\.abc|numpy|np|npt|scipy|sp|pathlib|types|enum|"
                                               r"abc|dataclasses|threading|contextlib|argparse|os|importlib|ast|"
                                               r"difflib|meshio|h5py|gmsh|vtk|pyamg|tqdm|shapely|trimesh|skfem|numba|mpi4py|matplotlib)(\..+)?"),
    # private helpers (``_assembly``, ``fossph.operators._positive_materials``): not on this site
    (r"py:.*", r"(.+\.)?_[A-Za-z]\w*(\..+)?"),
    (r"py:(class|obj|data|exc|func|meth|attr)", r"(object|int|float|complex|str|bytes|bool|list|tuple|dict|set|"
                                                r"frozenset|type|None|callable|Callable|Any|Protocol|Sequence|"
                                                r"Iterable|Iterator|Mapping|ndarray|array_like|ArrayLike|"
                                                r"Exception|ValueError|TypeError|KeyError|RuntimeError|OSError|"
                                                r"Path|Enum|IntEnum|NamedTuple|TextIO|Traversable)"),
]

# references the docstrings make today to what the site does not document (instance attributes set in
# ``__init__``, module constants without a docstring, names in numpy-style field lists): listed one by one,
# so that any new unresolved reference fails the build
nitpick_ignore = [
    ('py:attr', 'MaterialMap.names'),
    ('py:attr', 'StepController.ladder'),
    ('py:attr', 'fossph.materials.MaterialMap.names'),
    ('py:attr', 'growth_check'),
    ('py:attr', 'immediate'),
    ('py:attr', 'members'),
    ('py:attr', 'parts'),
    ('py:attr', 'scheme_reason'),
    ('py:attr', 'spec'),
    ('py:attr', 'stable_step'),
    ('py:class', 'End'),
    ('py:class', 'Source'),
    ('py:class', 'chunk_count'),
    ('py:class', 'chunk_start'),
    ('py:class', 'nmodes'),
    ('py:class', 'offsets'),
    ('py:class', 'shape'),
    ('py:class', 't_left'),
    ('py:data', 'GROWTH_LIMIT'),
    ('py:data', 'LOCAL'),
    ('py:data', 'METHODS'),
    ('py:data', 'RUN_FORMAT'),
    ('py:data', 'SCHEMES'),
    ('py:data', 'fossph.stability.GROWTH_LIMIT'),
    ('py:data', 'fossph.stepping.compiled.EXPLICIT_METHODS'),
    ('py:exc', 'a ValueError'),
    ('py:func', 'estimate'),
    ('py:func', 'run_case'),
    ('py:func', 'start'),
    ('py:meth', 'MaterialRows.side_mean'),
]
suppress_warnings = ["ref.python"]  # a field list's ``n`` matches several attributes named ``n``


def _python_names(name: str, module: str | None) -> list[str]:
    """Dotted names under which the object ``name`` (read from ``module``, else from the package) may be
    defined: an attribute of a class is named after the class (``fossph.HeatModel.materials`` ->
    ``fossph.model.HeatModel.materials``), an instance attribute after its class too."""
    import importlib

    out = []
    for base in ([module] if module else []) + ["fossph", ""]:
        parts = (f"{base}.{name}" if base else name).split(".")
        for cut in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except Exception:
                continue
            known, rest = obj.__name__, []
            for i, attr in enumerate(parts[cut:]):
                try:
                    obj = getattr(obj, attr)
                except AttributeError:
                    if i > 0:  # an attribute that the class's instances set
                        out.append(".".join([known, *rest, *parts[cut + i:]]))
                    break
                canonical = _canonical(obj)
                known, rest = (canonical, []) if canonical else (known, [*rest, attr])
            else:
                out.append(".".join([known, *rest]))
            break
    return out


def _canonical(obj) -> str | None:
    import inspect

    if inspect.ismodule(obj):
        return obj.__name__
    module, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and isinstance(qual, str) and "<" not in qual:
        return f"{module}.{qual}"
    return None


def _resolve_alias(app, env, node, contnode):
    """``missing-reference``: place a Python reference the docstrings write as it is imported."""
    from sphinx.util.nodes import make_refnode

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.").removesuffix("()")
    objects = env.get_domain("py").objects
    names = []
    names += _python_names(target, node.get("py:module"))
    if node.get("py:class"):
        names.append(f"{node.get('py:module')}.{node.get('py:class')}.{target}")
    suffix = [n for n in objects if n.endswith("." + target)]
    if len(suffix) == 1:
        names.append(suffix[0])
    for name in names:
        if name and name in objects:
            entry = objects[name]
            return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name)
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _descriptions_after_names, priority=100)  # before napoleon
    app.connect("autodoc-process-docstring", _restore_prose, priority=900)  # after napoleon
    app.connect("missing-reference", _resolve_alias)
    from docutils import nodes
    from docutils.statemachine import StringList
    from sphinx.util.docutils import SphinxDirective

    class Exports(SphinxDirective):
        """``.. fossph-exports::``: a table of the names ``import fossph as fs`` gives."""

        def run(self):
            lines = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
                     "   * - ``fs.`` name", "     - defined as"]
            for name, ref in _export_rows():
                lines += [f"   * - ``fs.{name}``", f"     - {ref}"]
            node = nodes.container()
            self.state.nested_parse(StringList(lines, source="fossph.__all__"), self.content_offset, node)
            return node.children

    app.add_directive("fossph-exports", Exports)
    return {"parallel_read_safe": True}
