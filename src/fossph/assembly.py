"""Deprecated: moved to :mod:`fossph.operators.assembly`; this name stays importable (it is that module)."""

import importlib
import sys

from ._deprecated import moved

moved("fossph.assembly", "fossph.operators.assembly")
sys.modules[__name__] = importlib.import_module("fossph.operators.assembly")
