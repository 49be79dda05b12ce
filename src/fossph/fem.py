"""Deprecated: moved to :mod:`fossph.reference.fem`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.fem", "fossph.reference.fem")
sys.modules[__name__] = importlib.import_module("fossph.reference.fem")
