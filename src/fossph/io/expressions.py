"""Deprecated: moved to :mod:`fossph.app.expressions`; this name stays importable (it is that module)."""

import importlib
import sys

from .._deprecated import moved

moved("fossph.io.expressions", "fossph.app.expressions")
sys.modules[__name__] = importlib.import_module("fossph.app.expressions")
