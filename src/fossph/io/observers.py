"""Deprecated: moved to :mod:`fossph.app.observers`; this name stays importable (it is that module)."""

import importlib
import sys

from .._deprecated import moved

moved("fossph.io.observers", "fossph.app.observers")
sys.modules[__name__] = importlib.import_module("fossph.app.observers")
