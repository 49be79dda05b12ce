"""Deprecated: moved to :mod:`fossph.reference.exact`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.exact", "fossph.reference.exact")
sys.modules[__name__] = importlib.import_module("fossph.reference.exact")
