"""Deprecated: moved to :mod:`fossph.stepping.compiled`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.fast", "fossph.stepping.compiled")
sys.modules[__name__] = importlib.import_module("fossph.stepping.compiled")
