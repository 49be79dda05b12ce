"""Stability checks: spectral checks of an assembled linear rate ``dT/dt = L T + c``, the stable
explicit step (:class:`StableStep`), the growing-mode screen and its verdict (:class:`GrowthCheck`,
:func:`growth_verdict`, :func:`growing_mode_error`), the decay of the answer and the run-time checks
of a field (:func:`check_field`, :class:`DataRange`). :class:`fossph.Simulation` delegates to them.

A heat-conduction discretisation must not have growing modes: every eigenvalue of
``L`` restricted to the free (non-Dirichlet) particles should have a non-positive
real part. The two-pass first-derivative schemes lose this on strongly irregular
particle sets (graded lattices with large spacing ratios, strong jitter), so fossph
looks for the rightmost eigenvalues before a run.

Methods: on lattices (operators that are mostly stencil sweeps, cheap to apply), a Chebyshev
filter that amplifies any mode growing faster than a threshold, then a few Arnoldi steps
(:func:`screen_growth`); otherwise shift-invert Arnoldi about ``sigma`` = the Gershgorin
radius (:func:`rightmost_eigenvalues`): every
stable eigenvalue lies at distance ``>= sigma`` from the shift, while an unstable one with
``|lambda - sigma| < sigma`` lies closer, so the eigenvalues nearest the shift are the
unstable ones whenever there are any. Both start from a seeded random vector.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from .boundary import Flux, Robin
from .errors import NumericalError, StabilityError

#: problems above this many free particles skip the check (one sparse LU of L)
MAX_PARTICLES = 200_000


def rightmost_eigenvalues(L: sp.spmatrix, radius: float, k: int = 2, mass: sp.spmatrix | None = None) -> np.ndarray:
    """Eigenvalues of ``L`` nearest the shift ``sigma = radius`` (complex, sorted by real part, descending);
    with a ``mass`` matrix M those of ``M^-1 L`` (``L v = lambda M v``).

    Shift-invert with a sparse LU (minimum-degree ordering on ``A + A^T``: 2x faster than
    COLAMD on these stencils, same eigenvalues) and a seeded random start vector (a symmetric
    one, e.g. all ones, is blind to the antisymmetric modes of a symmetric lattice: it missed
    the plate's odd-even mode at 81^2).
    """
    n = L.shape[0]
    if n <= 300:
        if mass is not None:
            import scipy.linalg as sla

            ev = sla.eigvals(L.toarray(), mass.toarray())
        else:
            ev = np.linalg.eigvals(L.toarray())
        return ev[np.argsort(-ev.real)][:k]
    sigma = float(radius)
    kk = min(k, n - 2)
    # a loose tolerance suffices to find growing modes (they are the eigenvalues nearest the shift);
    # a tight one costs hundreds of iterations in the cluster of slow decaying modes
    M = sp.identity(n, format="csc") if mass is None else sp.csc_matrix(mass)
    lu = spla.splu(sp.csc_matrix(L - sigma * M), permc_spec="MMD_AT_PLUS_A")
    if mass is None:
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        A = L
    else:  # (M^-1 L - sigma)^-1 = (L - sigma M)^-1 M
        mlu = spla.splu(M, permc_spec="MMD_AT_PLUS_A")
        op = spla.LinearOperator((n, n), matvec=lambda v: lu.solve(M @ v), dtype=float)
        A = spla.LinearOperator((n, n), matvec=lambda v: mlu.solve(L @ v), dtype=float)
    ev = spla.eigs(A, k=kk, sigma=sigma, OPinv=op, which="LM", return_eigenvectors=False,
                   tol=1e-4, ncv=min(n - 1, 30), v0=np.random.default_rng(0).standard_normal(n))
    return ev[np.argsort(-ev.real)]


def growth_rate(L: sp.spmatrix, free: np.ndarray, radius: float, stepper=None,
                detect: float | None = None, mass: sp.spmatrix | None = None) -> float | None:
    """Largest real part of the eigenvalues of ``L`` on the free particles (None when too large to check).

    Positive values are growing modes of the semi-discrete system: they grow at any time step.
    On lattices -- a compiled ``stepper`` (:class:`fossph.fast.LinearStepper` of the same ``L``)
    whose rows are mostly stencil rows -- the check is :func:`screen_growth`, which resolves any
    mode growing faster than ``detect`` [1/s] (default ``1e-5 radius``); otherwise
    :func:`rightmost_eigenvalues`. A value <= 0 means no growing mode was found; it is then a
    decaying eigenvalue or (screening) a decaying Ritz value, not necessarily the slowest one.
    """
    idx = np.flatnonzero(free)
    if idx.size == 0 or idx.size > MAX_PARTICLES:
        return None
    if uses_screen(stepper, idx.size):
        full = np.zeros(stepper.n)

        def matvec(v):
            full[idx] = v
            return stepper.matvec(full)[idx]

        g = 1e-5 * radius if detect is None else float(detect)
        return float(screen_growth(matvec, idx.size, radius, g).real)
    Lf = sp.csr_matrix(L, copy=True)[idx][:, idx]  # a copy: indexing may sort the indices in place
    Mf = None if mass is None else sp.csr_matrix(mass, copy=True)[idx][:, idx]
    return float(rightmost_eigenvalues(Lf, radius, mass=Mf)[0].real)


def uses_screen(stepper, n_free: int) -> bool:
    """Whether :func:`growth_rate` screens (a compiled stepper, mostly stencil rows: a lattice)
    rather than computing the rightmost eigenvalues by shift-invert."""
    split = getattr(stepper, "split", None)
    return n_free > 300 and split is not None and split.stencil_rows >= 0.5 * stepper.rows.size


def screen_growth(matvec, n: int, radius: float, detect: float, amplification: float = 1e8,
                  krylov: int = 10, seed: int = 0) -> complex:
    """Screen for growing modes: the rightmost Ritz value after a Chebyshev filter.

    The Chebyshev polynomial ``T_m((2 lambda + radius) / radius)`` is bounded by 1 on
    ``[-radius, 0]`` (where a stable lattice operator has its spectrum) and grows as
    ``cosh(m acosh(1 + 2 g / radius))`` at ``lambda = g > 0``. Its degree m is chosen so that a mode
    growing at ``g = detect`` is amplified ``amplification``-fold: applied to a seeded random
    vector (three-term recurrence, 3 vectors), it leaves such a mode dominant, and ``krylov``
    Arnoldi steps from there give its Ritz value. The cost is ``m ~ sqrt(radius / detect)``
    products and ``krylov + 1`` vectors: no factorisation, no long restarted basis (ARPACK's
    restarts took 22 s at 321^2 to resolve the plate's odd-even mode; this screen 2.6 s, and
    0.05 s at 81^2 for the run's own threshold). Without a growing mode the result is a decaying
    Ritz value, not an eigenvalue.
    """
    radius = float(radius)
    m = max(1, int(np.ceil(np.arccosh(amplification) / np.arccosh(1.0 + 2.0 * detect / radius))))
    v = np.random.default_rng(seed).standard_normal(n)
    v /= np.linalg.norm(v)

    def shifted(x):  # (2 L + radius I) / radius: [-radius, 0] -> [-1, 1]
        return (2.0 * np.asarray(matvec(x), dtype=float) + radius * x) / radius

    y0, y1 = v, shifted(v)
    for k in range(1, m):
        y0, y1 = y1, 2.0 * shifted(y1) - y0
        if k % 16 == 0:  # keep the magnitudes in range
            s = np.linalg.norm(y1)
            y0, y1 = y0 / s, y1 / s
    ev = ritz_values(matvec, y1 / np.linalg.norm(y1), krylov)
    return complex(ev[np.argmax(ev.real)])


class Reductions:
    """The reductions of the Krylov estimates on one process: sums and norms are local and a
    decision is this process's own. The distributed model passes its ranks' (sums by
    ``Allreduce``, decisions and eigenvalues from rank 0: :mod:`fossph.parallel.eigen`), so
    that one Arnoldi and one power iteration serve serial and MPI runs."""

    def sum(self, a: np.ndarray) -> np.ndarray:
        return a

    def norm(self, v: np.ndarray) -> float:
        return float(np.linalg.norm(v))

    def agree(self, flag: bool) -> bool:
        return bool(flag)

    def eigvals(self, H: np.ndarray) -> np.ndarray:
        return np.linalg.eigvals(H)


LOCAL = Reductions()


def ritz_values(matvec, v: np.ndarray, krylov: int, red: Reductions = LOCAL) -> np.ndarray:
    """Ritz values of ``krylov`` Arnoldi steps from the unit vector ``v`` (two-pass classical
    Gram-Schmidt; fewer when an invariant subspace is found, whose Ritz values are eigenvalues)."""
    n = v.size
    V = np.empty((krylov + 1, n))
    H = np.zeros((krylov + 1, krylov))
    V[0] = v
    m = krylov
    for k in range(krylov):
        w = np.array(matvec(V[k]), dtype=float)
        for _ in range(2):  # re-orthogonalised once
            c = red.sum(V[:k + 1] @ w)
            w -= c @ V[:k + 1]
            H[:k + 1, k] += c
        H[k + 1, k] = red.norm(w)
        if red.agree(H[k + 1, k] <= 1e-14 * np.abs(H[:k + 2, :k + 1]).max()):
            m = k + 1
            break
        V[k + 1] = w / H[k + 1, k]
    return red.eigvals(H[:m, :m])


def dominant_eigenvalue(matvec, n: int, power_steps: int = 100, krylov: int = 8, seed: int = 0,
                       red: Reductions = LOCAL, start: np.ndarray | None = None) -> complex:
    """Eigenvalue of largest modulus of a linear operator, cheaply: ``power_steps`` power
    iterations from a seeded random vector, then ``krylov`` Arnoldi steps (two-pass classical
    Gram-Schmidt) from the result; the Ritz value of largest modulus.

    Used in place of ARPACK above :data:`fossph.model.ARPACK_MAX` particles, where ARPACK's
    restarts on long vectors cost seconds: the power steps concentrate the start vector on
    the top of the spectrum, so a short Krylov basis (``krylov + 1`` vectors of memory)
    resolves its modulus and phase. On the plate (161^2), a jittered flux/convection square
    (161^2), a graded square with a flux wall (61^2) and the 3D plate (21^3) it matched
    ARPACK's ``tol = 1e-6`` modulus to 1e-4 relative or better (tests/test_assembly.py); it
    approaches from below, which the 0.9 default safety factor of the explicit step covers.

    ``red`` (:class:`Reductions`) and ``start`` (this process's entries of the start vector) make it
    the estimate of a distributed operator.
    """
    v = np.random.default_rng(seed).standard_normal(n) if start is None else np.array(start, dtype=float)
    v /= red.norm(v)
    for _ in range(power_steps):
        w = matvec(v)
        nw = red.norm(w)
        if nw == 0.0:
            return 0j
        v = w / nw
    ev = ritz_values(matvec, v, krylov, red)
    return complex(ev[np.argmax(np.abs(ev))])


# --------------------------------------------------------------------------- the stable explicit step
def conductivity_bound(model, lo: float, hi: float) -> np.ndarray:
    """The largest conductivity per axis (dim,) of ``model`` over temperatures in ``[lo, hi]``."""
    k = model.k
    if k.is_constant:
        return np.broadcast_to(k.constant, (model.dim,)).astype(float)
    return k.maximum(lo, hi)


class StableStep:
    """The stable limit of an explicit time step, following the conductivity during a run.

    An explicit integrator with stability polynomial ``R`` is stable at ``dt`` when
    ``|R(dt lambda)| <= 1`` for the eigenvalues ``lambda`` of the rate's Jacobian; fossph takes
    ``lam``, the eigenvalue of largest modulus of the linear rate with the conductivity frozen at
    ``k_assumed`` (per axis, the largest k(T) over the temperatures seen so far), and
    ``dt_limit = integrator.stable_dt(lam)`` (``2 / |lam|`` for explicit Euler and a real
    negative ``lam``). The rate is linear in k, so when k(T) grows past ``k_assumed``
    :meth:`follow` scales ``lam`` by the growth. Implicit integrators have ``lam = 0`` and no
    limit (``dt_limit`` inf).
    """

    def __init__(self, integrator, lam: complex, k_assumed: np.ndarray):
        self.integrator = integrator
        self.lam = lam
        self.k_assumed = np.asarray(k_assumed, dtype=float)
        self.dt_limit = math.inf if getattr(integrator, "implicit", False) else integrator.stable_dt(lam)

    @classmethod
    def of(cls, model, integrator, lo: float, hi: float, t: float = 0.0, matvec=None) -> "StableStep":
        """The limit for ``model`` with temperatures in ``[lo, hi]`` at time ``t`` (``matvec``: a
        fast product of the linear rate, passed to ``model.jacobian_radius``; collective on a
        distributed model). Implicit integrators skip the eigenvalue estimate."""
        k = conductivity_bound(model, lo, hi)
        if getattr(integrator, "implicit", False):
            return cls(integrator, complex(0.0, 0.0), k)
        return cls(integrator, model.jacobian_radius(k, t, matvec=matvec), k)

    def require(self, dt: float) -> None:
        """Raise :class:`StabilityError` when ``dt`` exceeds the limit (by more than 1e-9 relative)."""
        if dt > self.dt_limit * (1 + 1e-9):
            raise StabilityError(
                f"dt = {dt:.6g} exceeds the stable limit {self.dt_limit:.6g} of the "
                f"'{self.integrator.name}' integrator for this problem (largest Jacobian eigenvalue "
                f"|lambda| = {abs(self.lam):.6g}); use dt <= {self.dt_limit:.6g} or leave dt unset"
            )

    def follow(self, model, lo: float, hi: float) -> bool:
        """Rescale the estimate when k(T) on ``[lo, hi]`` exceeds the value it assumed; True when
        it did (the limit then fell)."""
        k = conductivity_bound(model, lo, hi)
        if not np.any(k > self.k_assumed * (1 + 1e-6)):
            return False
        growth = float(np.max(k / self.k_assumed))
        self.k_assumed = np.maximum(k, self.k_assumed)
        self.lam = self.lam * growth
        self.dt_limit = self.integrator.stable_dt(self.lam)
        return True


# --------------------------------------------------------------------------- growing modes: screen and verdict
#: a growing mode may gain at most this factor on the answer over a run (else the run is refused)
GROWTH_LIMIT = 100.0


class GrowthCheck:
    """The growing-mode screen of one model: :meth:`rate`, cached per duration.

    How the last rate was found is ``method``: ``"M-matrix"`` (positive stencils: off-diagonal
    >= 0 and row sums <= 0 on every row, so by Gershgorin no eigenvalue has a positive real part;
    nothing to search), ``"symmetric"`` (compact stencils with Dirichlet walls on a lattice: ``L_ff``
    symmetric negative definite, ``(M C)_ff`` symmetric positive definite, every eigenvalue real and
    negative), ``"eigenvalues"`` (shift-invert: the rightmost eigenvalues, of ``(M C)^-1 L`` with the
    mass operator of scheme "fourth-order") or ``"screen"`` (lattices: modes faster than
    ``threshold`` [1/s]); None when nothing was computed. ``stepper`` returns the compiled product
    stepper of the model's operator (or None); it is called only when a screen may use it.
    """

    def __init__(self, model, stepper: Callable[[], Any] | None = None):
        self.model = model
        self._stepper = stepper
        self._cache: dict[float | None, tuple[float | None, str | None, float | None]] = {}
        self.method: str | None = None
        self.threshold: float | None = None

    def rate(self, duration: float | None = None) -> float | None:
        """Largest real part of the eigenvalues of the linear rate on the free particles [1/s].

        Positive values are growing modes of the semi-discrete system: they grow at any time
        step. On lattices the check screens for modes that would grow 100-fold within ``duration``
        (default: growing faster than 1e-5 of the spectral radius); a value <= 0 means none was
        found (see :func:`growth_rate`). None when not computed (nonlinear k(T), or more than
        :data:`MAX_PARTICLES` free particles).
        """
        detect = None if duration is None or not duration > 0 else math.log(100.0) / float(duration)
        if detect not in self._cache:
            self._cache[detect] = self._search(detect)
        g, self.method, self.threshold = self._cache[detect]
        return g

    def _search(self, detect: float | None) -> tuple[float | None, str | None, float | None]:
        model = self.model
        L = getattr(model, "linear", None)
        nfree = int(np.count_nonzero(model.free))
        if getattr(model.conduction, "m_matrix", False):
            return 0.0, "M-matrix", 0.0
        if getattr(model, "definite_pencil", False):
            return 0.0, "symmetric", 0.0
        if L is None and getattr(model, "stiffness", None) is not None and nfree <= MAX_PARTICLES:
            radius = abs(model.jacobian_radius(np.broadcast_to(model.k.constant, (model.dim,)), 0.0))
            g = growth_rate(model.stiffness, model.free, radius, mass=model.mass)
            return g, "eigenvalues", 1e-5 * radius if detect is None else detect
        if L is not None and nfree <= MAX_PARTICLES:
            radius = float(abs(L).sum(axis=1).max())  # Gershgorin bound on the spectral radius
            stepper = None if self._stepper is None else self._stepper()
            g = growth_rate(L, model.free, radius, stepper=stepper, detect=detect)
            method = "screen" if uses_screen(stepper, nfree) else "eigenvalues"
            return g, method, 1e-5 * radius if detect is None else detect
        return None, None, None


@dataclass(frozen=True)
class GrowthVerdict:
    """What a growing mode does to the answer over a run (:func:`growth_verdict`)."""

    rate: float  #: the mode's growth rate g [1/s]
    answer_decay: float  #: the answer's decay rate d [1/s] (0: it keeps the scale of the data)
    log_factor: float  #: log of what the mode gains on the answer, (g + d) duration
    refused: bool  #: whether the gain exceeds the limit
    warning: str | None  #: the warning an accepted run carries (None when refused)


def growth_verdict(rate: float | None, duration: float, model, T: np.ndarray,
                   limit: float = GROWTH_LIMIT) -> GrowthVerdict | None:
    """How a mode growing at ``rate`` compares with the answer of ``model`` from ``T`` over
    ``duration``; None without a growing mode (``rate`` None or <= 0).

    The rule (docs/method.md, "Growing modes"): a mode growing at rate ``g`` is judged against
    what it does to the answer, not against itself. When the data are homogeneous (zero
    boundary values and sources, no time-dependent walls) the answer decays, at least at the
    rate ``d`` of the slowest physical mode (:func:`answer_decay`), and the mode gains
    ``exp((g + d) duration)`` on it; otherwise the answer keeps the scale of the data and the mode
    gains ``exp(g duration)``. A run on which it gains more than ``limit`` is refused; one with
    any positive rate accepted carries a warning.
    """
    if rate is None or rate <= 0:
        return None
    decay = answer_decay(model, T)
    log_factor = (rate + decay) * float(duration)
    refused = log_factor > math.log(limit)
    warning = None if refused else (
        f"accepted a growing mode (eigenvalue real part +{rate:.4g} 1/s): it may gain up to "
        f"x{math.exp(min(log_factor, 700)):.3g} on the answer by the end of the run (limit x{limit:g})"
        + (f", which decays at {decay:.4g} 1/s" if decay > 0 else ""))
    return GrowthVerdict(rate, decay, log_factor, refused, warning)


def growing_mode_error(model, verdict: GrowthVerdict | None, t_end: float) -> NumericalError | None:
    """The refusal of a run of ``model`` to ``t_end`` on a refused ``verdict`` (None otherwise),
    naming the mode's rate, the answer's decay and what to change for the model's scheme."""
    if verdict is None or not verdict.refused:
        return None
    g, decay, factor = verdict.rate, verdict.answer_decay, verdict.log_factor
    against = (f"relative to the answer, which decays at {decay:.4g} 1/s, it would grow by exp({factor:.3g})"
               if decay > 0 else f"it would grow by exp({factor:.3g})")
    if model.scheme == "fourth-order":
        return NumericalError(
            f"the discretised operator has a growing mode (eigenvalue real part +{g:.4g} 1/s): {against} "
            f"until t = {t_end:.6g}. The fourth-order scheme's RBF-FD rows are unstable on this particle "
            "set; add hyperviscosity (HeatModel(..., fourth={'rbf': {'hyperviscosity': 0.05}})), larger "
            "stencils (fourth={'rbf': {'stencil': ...}}), or use scheme 'positive' (docs/method.md)")
    return NumericalError(
        f"the discretised operator has a growing mode (eigenvalue real part +{g:.4g} 1/s): {against} "
        f"until t = {t_end:.6g}. The '{model.scheme}' scheme is unstable "
        f"on this particle set: strong grading or jitter, or a wide kernel support (h/d = "
        f"{smoothing_text(model.particles)}; on lattices cubic h/d >= 1.4 has growing modes next to Dirichlet "
        f"walls); use scheme 'positive' (positive stencils: no growing modes on any particle set), a more "
        f"uniform or relaxed particle set, a smaller smoothing factor, or scheme 'msph'"
    )


def smoothing_text(particles) -> str:
    """The smoothing factor h/d of a particle set: one value, or its range ``lo-hi``."""
    r = particles.h / particles.spacing
    lo, hi = float(r.min()), float(r.max())
    return f"{lo:.3g}" if hi - lo <= 1e-9 * hi else f"{lo:.3g}-{hi:.3g}"


# --------------------------------------------------------------------------- the answer and the data's range
def answer_decay(model, T: np.ndarray) -> float:
    """Decay rate of the answer from ``T`` when the data are homogeneous (zero sources, wall data and
    Dirichlet values; 0 when the answer keeps a scale): the slowest physical mode, by the Rayleigh
    quotient ``-v.L v / v.v`` of a smooth one-signed trial field, the distance ``v`` to the nearest
    Dirichlet particle (a tent vanishing on those walls, flat towards the others; 12 / pi^2 = 1.2
    times the exact rate on an interval, 1.01 times on a ball). See docs/method.md, "Growing modes"."""
    rate = model.linear_rate
    L, c = (None, None) if rate is None else (rate.L, rate.constant)
    free = model.free
    if L is None or c is None or np.any(c[free] != 0.0) or np.any(T[~free] != 0.0):
        return 0.0
    if not np.any(T[free] != 0.0):
        return 0.0
    pinned = ~free
    if np.any(pinned):
        x = model.particles.x
        v = np.zeros(model.n)
        v[free] = cKDTree(x[pinned]).query(x[free])[0]
    else:
        v = np.ones(model.n)
    norm = float(v @ v)
    if not norm > 0:
        return 0.0
    return max(0.0, -float(v @ (L @ v)) / norm)


class DataRange:
    """The range ``[lo, hi]`` of the initial and boundary data, where the maximum principle bounds
    the solution: without sources and with walls that add no heat of their own (Dirichlet,
    insulated, Robin/convection towards their ambient value) the exact temperature stays in it.
    :meth:`check` refuses a field that leaves it by more than its width (a growing mode)."""

    def __init__(self, model, lo: float, hi: float):
        self.model, self.lo, self.hi = model, lo, hi

    @classmethod
    def of(cls, model, T: np.ndarray, t: float) -> "DataRange | None":
        """The range of ``model``'s data with initial field ``T`` at ``t``; None where no maximum
        principle bounds the solution (a source, or a flux wall that heats or cools)."""
        if model.source is not None:
            return None
        conds = model.boundaries.conditions.values()
        if any(isinstance(c, Flux) and (callable(c.value) or c.value != 0.0) for c in conds):
            return None
        lo, hi = model.temperature_range(T, t)
        if any(isinstance(c, Robin) for c in conds):
            lo, hi = min(lo, 0.0), max(hi, 0.0)
        return cls(model, lo, hi)

    def check(self, T: np.ndarray, t: float, scale: float, dt: float, dt_limit: float) -> None:
        """Raise :class:`NumericalError` when ``T`` (at ``t``) leaves the range (widened by the
        boundary values at ``t``) by more than its width (at least ``1e-9 scale``).

        Collective on a distributed model: the widening and the field's extremes are reductions
        (``model.temperature_range``, ``model.allreduce``), so every rank decides alike."""
        model = self.model
        # the range so far joined with the values the conditions impose at t (all ranks' walls)
        self.lo, self.hi = model.temperature_range(np.array([self.lo, self.hi]), t)
        lo, hi = self.lo, self.hi
        span = max(hi - lo, 1e-9 * scale)
        tmin, tmax = model.allreduce(float(np.min(T)), "min"), model.allreduce(float(np.max(T)), "max")
        if tmin < lo - span or tmax > hi + span:
            raise NumericalError(
                f"temperature left the range of the initial and boundary data [{lo:.6g}, {hi:.6g}] "
                f"(min {tmin:.6g}, max {tmax:.6g}) at t = {t:.6g}: the run is unstable (dt = "
                f"{dt:.6g} against the limit {dt_limit:.6g}, or growing modes of the "
                f"discretisation: see Simulation.growth_rate())"
            )


def check_field(model, T: np.ndarray, t: float, steps: int, dt: float, dt_limit: float, scale: float) -> None:
    """Raise :class:`NumericalError` when ``T`` (at ``t``, after ``steps`` steps) holds a non-finite
    value (naming the first such particle by its global index ``model.gid``) or exceeds
    ``1e10 scale`` in magnitude. Collective on a distributed model (``model.allreduce``)."""
    finite = np.isfinite(T)
    none = np.iinfo(np.int64).max
    first = int(model.gid[np.flatnonzero(~finite)[0]]) if not finite.all() else none
    first = model.allreduce(first, "min")
    if first < none:
        raise NumericalError(
            f"temperature became non-finite at t = {t:.6g} (step {steps}, particle {first}); "
            f"dt = {dt:.6g}, stable limit estimate {dt_limit:.6g}"
        )
    if model.allreduce(float(np.max(np.abs(T))), "max") > 1e10 * scale:
        raise NumericalError(f"temperature diverged (|T| > {1e10 * scale:.3g}) at t = {t:.6g}")
