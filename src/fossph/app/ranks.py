"""Where a run on one process and a run on MPI ranks differ: :class:`Ranks`.

One application layer runs every case (:func:`fossph.app.session.run_case`); what changes
with the number of processes sits behind this class, as py-pde's MPI solver subclasses its
serial one and leaves the PDE unchanged. :class:`Ranks` is the serial implementation (one
process: every reduction is the value itself, every block is trivially collective, one
``checkpoint.npz``); :class:`fossph.parallel.ranks.MPIRanks` subclasses it for the ranks of a
communicator (reductions over the ranks, failures agreed at sync points, one checkpoint per
rank, VTK pieces, the model built by :class:`~fossph.parallel.model.DistributedModel`).

The observers of :mod:`fossph.app.observers` take a ``ranks`` argument (default: serial) and
use only the members below, so each observer is written once.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.checkpoint import load_checkpoint
from ..operators.auto import scheme_text

__all__ = ["Ranks", "LaggedMax", "SERIAL"]


class LaggedMax:
    """The maximum over the ranks of an integer posted at one poll.

    Serial: :meth:`post` returns the value at once. On MPI ranks (see
    :class:`fossph.parallel.ranks.MPIRanks`) the reduction is non-blocking and its result is
    read at the next :meth:`post` (or :meth:`complete`), so no rank waits for another between
    polls while every rank still sees the same values at the same step.
    """

    def post(self, value: int) -> int:
        """Post this rank's ``value``; return the agreed maximum of the previous post (serial: of this one)."""
        return int(value)

    def complete(self) -> int:
        """Wait for a pending reduction; its maximum (0 when none is pending)."""
        return 0


class Ranks:
    """One process: the serial implementation of everything a run does across processes."""

    rank = 0
    size = 1
    #: steps between the polls of signals and checkpoint clocks (a poll costs a reduction on ranks)
    poll = 1
    #: whether a run screens the operator for growing modes before stepping
    checks_modes = True
    #: what a checkpoint of this run is called (a file in the run directory)
    CHECKPOINT = "checkpoint.npz"

    @property
    def root(self) -> bool:
        """Whether this process writes the shared files (summary, log, tables)."""
        return self.rank == 0

    # -- agreement ---------------------------------------------------------------------------
    def collective(self) -> contextlib.AbstractContextManager[None]:
        """A block that may fail on some ranks only: the failure is raised on every rank."""
        return contextlib.nullcontext()

    def allreduce(self, value: Any, op: str = "sum") -> Any:
        """``value`` reduced over the ranks with ``op`` ("sum", "min", "max")."""
        return value

    def bcast(self, value: Any) -> Any:
        """Rank 0's ``value`` on every rank."""
        return value

    def lagged_max(self) -> LaggedMax:
        """A :class:`LaggedMax` over these ranks (signals, checkpoint clocks)."""
        return LaggedMax()

    def field_range(self, T: np.ndarray) -> tuple[float, float]:
        """(min, max) of the whole field, whose owned part is ``T``."""
        return self.allreduce(float(np.min(T)), "min"), self.allreduce(float(np.max(T)), "max")

    # -- the model -----------------------------------------------------------------------------
    def n_particles(self, model: Any) -> int:
        """The number of particles of the whole problem."""
        return int(model.n)

    def gather(self, model: Any, values: np.ndarray) -> np.ndarray | None:
        """The whole array (one row a particle, global order) on rank 0 from this process's part."""
        return values

    def build(self, case: Any, phases: Callable) -> tuple[Any, Any]:
        """``(model, simulation)`` of a case, set-up phases timed by ``phases``."""
        built = case.build(phases)
        with phases("stable time step" + ("" if kernels_compiled() else " (and compiling kernels, first run only)")):
            sim = case.simulation(built)
        mark_compiled()
        return built.model, sim

    def probe_sampler(self, model: Any, points: Any) -> Any:
        """How probe rows keep a field and turn it into values at ``points`` (see
        :class:`~fossph.app.observers.ProbeRecorder`); None: the serial
        :class:`~fossph.app.observers.ProbeSampler`."""
        return None

    def vtk_fields(self, model: Any) -> dict[str, np.ndarray]:
        """Point data the VTK pieces of this process carry besides the physical fields (none serially)."""
        return {}

    def model_text(self, case: Any, model: Any, sim: Any) -> str:
        """The log line on the assembled problem."""
        return (f"{model.n} particles ({case.domain_type} {case.domain_text()}), scheme {scheme_text(case.scheme, model)}, "
                f"integrator {case.integrator}, dt = {sim.dt:.6g} (stable limit {sim.dt_limit:.6g})")

    def summary_entries(self, model: Any) -> dict:
        """What ``summary.json`` says of the processes and their parts (nothing for one process)."""
        return {}

    def where(self) -> str:
        """`` on P ranks`` in messages (empty for one process)."""
        return ""

    def restart_command(self, outdir: Path) -> str:
        return f"fossph run --restart {outdir}"

    # -- checkpoints ---------------------------------------------------------------------------
    def checkpoint_path(self, outdir: Path) -> Path:
        """This process's checkpoint in ``outdir``."""
        return Path(outdir) / self.CHECKPOINT

    def checkpoint_meta(self, model: Any) -> dict:
        """Entries a checkpoint of this process stores about the decomposition (none serially)."""
        return {}

    def check_restart(self, outdir: Path) -> None:
        """Refuse a restart in ``outdir`` that has no checkpoint of this run's processes."""
        if not self.checkpoint_path(outdir).is_file():
            raise InputError(f"--restart {outdir}: no {self.CHECKPOINT} there; nothing to continue")

    def load_checkpoint(self, outdir: Path) -> tuple[dict, dict]:
        """``(state, meta)`` of this process's checkpoint in ``outdir``."""
        state = load_checkpoint(self.checkpoint_path(outdir))
        return state, state.pop("meta")

    def check_checkpoint(self, meta: dict, model: Any, outdir: Path) -> None:
        """Refuse a checkpoint written for another decomposition of the model (nothing serially)."""


#: the one-process :class:`Ranks`
SERIAL = Ranks()

#: whether this process has compiled its kernels already (the first set-up compiles numba kernels)
_KERNELS_COMPILED = False


def kernels_compiled() -> bool:
    return _KERNELS_COMPILED


def mark_compiled() -> None:
    global _KERNELS_COMPILED
    _KERNELS_COMPILED = True
