"""Deprecated: moved to :mod:`fossph.operators.positive`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.positive", "fossph.operators.positive")
sys.modules[__name__] = importlib.import_module("fossph.operators.positive")
