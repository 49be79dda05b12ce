"""Old import paths of modules that moved: each warns once, with the new path."""

import warnings


def moved(old: str, new: str) -> None:
    """Warn that module ``old`` is now ``new`` (a :class:`DeprecationWarning` at the importer)."""
    warnings.warn(f"{old} is deprecated; import {new} instead", DeprecationWarning, stacklevel=3)
