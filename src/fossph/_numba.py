"""Whether numba is installed: the one switch of every compiled path (assembly, steppers, stencils)."""

import importlib.util

#: numba is importable (the ``fast`` extra); the compiled modules are imported only then
HAVE_NUMBA = importlib.util.find_spec("numba") is not None
