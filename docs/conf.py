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
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
# optional extras that a docs build may lack: their modules still document
autodoc_mock_imports: list[str] = []
napoleon_google_docstring = True
napoleon_numpy_docstring = True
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


def _is_type(text: str) -> bool:
    """Whether ``text`` after ``name :`` reads as a type (short, no markup, no sentence)."""
    text = text.strip()
    return len(text) <= 40 and "`" not in text and ":" not in text and not text.endswith((".", ";"))


def _descriptions_after_names(app, what, name, obj, options, lines: list[str]) -> None:
    """Rewrite ``name : description`` fields (above) in place; prose after a field list (a paragraph
    at the fields' indentation after a blank line, which napoleon would read as more fields) goes
    under a ``Notes`` heading."""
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


def setup(app):
    app.connect("autodoc-process-docstring", _descriptions_after_names, priority=100)  # before napoleon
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
