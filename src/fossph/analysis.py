"""Deprecated: moved to :mod:`fossph.reference.norms`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.analysis", "fossph.reference.norms")
sys.modules[__name__] = importlib.import_module("fossph.reference.norms")
