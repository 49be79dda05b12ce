"""MPI access and agreed failures: an error on any rank is raised on every rank, never a hang.

mpi4py is imported here, lazily: ``import fossph`` (and every serial run) never imports it.

Ranks agree on failures at *sync points*. Work that may fail on one rank only (building the
local operator rows, evaluating an initial field, writing a file) runs inside
:func:`collective`, which catches the exception, takes an ``allreduce`` of a failure flag and, if
any rank failed, raises the same :class:`RankFailure`-marked error on every rank (the message is
that of the lowest failing rank, prefixed ``rank r of P:`` unless every rank failed alike). Failures inside a rate evaluation,
where the ranks are in the middle of halo exchanges, are *deferred*: the failing rank records
the first one, fills its result with NaN and keeps communicating; the next sync point (every
``check_every`` steps and at each output) raises it everywhere. Anything that still escapes
(an error outside these regions) is turned into ``MPI.COMM_WORLD.Abort`` by
:func:`fossph.parallel.run.guarded`, so a run can never hang on a dead rank.
"""

from __future__ import annotations

from contextlib import contextmanager

from .. import errors as _errors
from ..errors import FossphError

_ERROR_TYPES = {c.__name__: c for c in (_errors.InputError, _errors.ParticleError, _errors.StabilityError,
                                        _errors.NumericalError, FossphError)}


def mpi():
    """The ``mpi4py.MPI`` module (``pip install 'fossph[mpi]'``)."""
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover - depends on the environment
        raise FossphError("parallel runs need mpi4py and an MPI library: pip install 'fossph[mpi]'") from None
    return MPI


def world():
    """``MPI.COMM_WORLD``."""
    return mpi().COMM_WORLD


class RankFailure(FossphError):
    """Marker mixed into errors that every rank raised together (agreed at a sync point)."""


def _agreed_error(name: str, message: str) -> FossphError:
    base = _ERROR_TYPES.get(name)
    if base is None:  # MemoryError, a bug, ...: keep the class name in the text
        return RankFailure(message)
    cls = type(base.__name__, (base, RankFailure), {"__module__": base.__module__})
    return cls(message)


def agree(comm, exc: BaseException | None, order: int = 0) -> None:
    """Collective: raise on every rank if ``exc`` is not None on any rank.

    ``order`` ranks simultaneous failures (the smallest ``(order, rank)`` is reported: for
    deferred failures the rate evaluation at which they happened, so the cause is reported,
    not the NaN it spread to other ranks).
    """
    failed = comm.allreduce(0 if exc is None else 1)
    if not failed:
        return
    if exc is None:
        info = None
    else:
        name = type(exc).__name__
        if isinstance(exc, FossphError):
            bases = [c.__name__ for c in type(exc).__mro__ if c.__name__ in _ERROR_TYPES]
            name = bases[0] if bases else name
            text = str(exc)
        else:
            text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        info = (int(order), comm.rank, name, text)
    infos = [i for i in comm.allgather(info) if i is not None]
    _, rank, name, text = min(infos)
    same = len(infos) == comm.size and all(i[2:] == (name, text) for i in infos)
    err = _agreed_error(name, text if same else f"rank {rank} of {comm.size}: {text}")  # rank only if it matters
    if exc is not None:
        raise err from exc
    raise err


@contextmanager
def collective(comm):
    """Run a block on every rank; if it fails on any rank, the same error is raised on all."""
    exc = None
    try:
        yield
    except Exception as e:  # noqa: BLE001 - every failure must be agreed, MemoryError included
        if isinstance(e, RankFailure):
            raise
        exc = e
    agree(comm, exc)


_SHARED: dict = {}


def share_cores(comm) -> int:
    """Limit numba's (and BLAS's) threads so the ranks on one node do not oversubscribe its cores:
    ``max(1, cores // ranks on this node)`` threads per rank, unless ``NUMBA_NUM_THREADS`` is set
    (then it is left alone). Returns the numba thread count of this rank (collective, once)."""
    import os

    if "threads" in _SHARED:
        return _SHARED["threads"]
    MPI = mpi()
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    local = node.size
    node.Free()
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    threads = max(1, cores // max(local, 1))
    try:
        import numba
    except ImportError:
        pass
    else:
        if "NUMBA_NUM_THREADS" not in os.environ and local > 1:
            numba.set_num_threads(min(int(numba.get_num_threads()), threads))
        threads = int(numba.get_num_threads())
    if local > 1 and "OMP_NUM_THREADS" not in os.environ and "OPENBLAS_NUM_THREADS" not in os.environ:
        try:
            from threadpoolctl import threadpool_limits

            _SHARED["blas"] = threadpool_limits(max(1, cores // local), user_api="blas")
        except ImportError:
            pass
    _SHARED["threads"] = threads
    return threads
