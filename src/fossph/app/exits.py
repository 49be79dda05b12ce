"""How a command ends on an exception: one line on stderr and an exit code (:func:`exit_for`).

The serial command (:func:`fossph.cli.main`) and every MPI rank (:func:`fossph.parallel.run.guarded`)
use the same table: 2 bad input (:class:`~fossph.errors.InputError`, a file that cannot be
written, the machine's memory exceeded), 1 numerical failure or a bug, 130 interrupted.
"""

from __future__ import annotations

from ..errors import FossphError, InputError, NumericalError, StabilityError

__all__ = ["exit_for", "one_line", "is_bug"]

OUT_OF_MEMORY = ("out of memory: the problem does not fit in this machine's memory; use fewer particles or a "
                 "smaller smoothing factor (FOSSPH_MEMORY_LIMIT makes the check before allocating stricter)")


def one_line(err: BaseException) -> str:
    """The message of ``err`` on one line (its type's name when it has none)."""
    return " ".join(str(err).split()) or type(err).__name__


def is_bug(err: BaseException) -> bool:
    """Whether ``err`` is none of the failures a user can cause (then it is a bug of fossph)."""
    return not isinstance(err, (FossphError, OSError, KeyboardInterrupt, MemoryError))


def exit_for(err: BaseException) -> tuple[int, str]:
    """``(exit code, message)`` of a command that raised ``err``."""
    if isinstance(err, InputError):
        return 2, f"fossph: error: {one_line(err)}"
    if isinstance(err, (NumericalError, StabilityError)):
        return 1, f"fossph: numerical failure: {one_line(err)}"
    if isinstance(err, FossphError):
        return 1, f"fossph: error: {one_line(err)}"
    if isinstance(err, OSError):
        return 2, f"fossph: error: {one_line(err)}"
    if isinstance(err, KeyboardInterrupt):
        return 130, "fossph: interrupted"
    if isinstance(err, MemoryError):
        return 2, f"fossph: error: {OUT_OF_MEMORY}"
    return 1, (f"fossph: internal error (a bug, please report it; FOSSPH_TRACEBACK=1 shows where): "
               f"{type(err).__name__}: {one_line(err)}")
