"""Deprecated: moved to :mod:`fossph.app.case`; this name stays importable (it is that module)."""

import importlib
import sys

from .._deprecated import moved

moved("fossph.io.case", "fossph.app.case")
sys.modules[__name__] = importlib.import_module("fossph.app.case")
