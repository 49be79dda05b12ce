"""Deprecated: moved to :mod:`fossph.stepping.implicit`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.implicit", "fossph.stepping.implicit")
sys.modules[__name__] = importlib.import_module("fossph.stepping.implicit")
