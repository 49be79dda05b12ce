"""Deprecated: moved to :mod:`fossph.app.budget`; this name stays importable (it is that module)."""

import importlib
import sys

from .._deprecated import moved

moved("fossph.io.budget", "fossph.app.budget")
sys.modules[__name__] = importlib.import_module("fossph.app.budget")
