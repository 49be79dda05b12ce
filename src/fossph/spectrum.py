"""Deprecated: moved to :mod:`fossph.stability`; this name stays importable (it is that package)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.spectrum", "fossph.stability")
sys.modules[__name__] = importlib.import_module("fossph.stability")
