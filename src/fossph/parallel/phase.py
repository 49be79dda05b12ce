"""Phase change on MPI ranks: :class:`DistributedPhaseModel`, the enthalpy model of
:class:`fossph.PhaseChangeModel` with its rows spread over the ranks.

The state is each rank's owned volumetric enthalpies ``H``; ``T(H)`` is the exact pointwise inverse of
the material's enthalpy curve (:class:`fossph.enthalpy.EnthalpyCurve`), so the rate
``dH/dt = A T(H) + b`` is the distributed model's rate at unit capacity evaluated at the owned
temperatures: the same halo exchange and compiled per-rank operator as a run without phase change. The
explicit step is the unit-capacity bound divided by the smallest apparent capacity ``dH/dT``, as
serially. Implicit steps (backward Euler, Crank-Nicolson, BDF2, SDIRK4, adaptive) take Newton's
iteration on ``H`` with the Jacobian ``J_T diag(dT/dH)`` (:mod:`fossph.parallel.implicit`), PETSc
solving its systems. What runs serially only, refused in one line: several materials, a
phase-dependent conductivity (``k_liquid``), a scheme with a mass operator (fourth-order).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from ..enthalpy import curve_of
from ..errors import InputError
from ..material import Material
from ..materials import MaterialMap, Materials
from ..phase import _unit
from .model import DistributedModel

__all__ = ["DistributedPhaseModel"]


class DistributedPhaseModel(DistributedModel):
    """:class:`fossph.PhaseChangeModel` on the ranks of ``comm``: the arguments of
    :class:`~fossph.parallel.model.DistributedModel` (and its :meth:`~DistributedModel.from_lattice`),
    one :class:`fossph.Material` with a cp table or expression, rho(T) or a latent heat."""

    #: the state is an enthalpy: no maximum-principle range check on it (the temperatures obey one)
    bounded_state = False
    #: inside the distributed model's own methods, which take temperatures (:meth:`_on_temperatures`)
    _in_rate = False

    @contextmanager
    def _on_temperatures(self):
        """The distributed model's methods called with temperatures: :meth:`temperatures` and
        :meth:`constrain` act on temperatures meanwhile."""
        was, self._in_rate = self._in_rate, True
        try:
            yield
        finally:
            self._in_rate = was

    def model_material(self, material) -> Material:
        if isinstance(material, (Materials, MaterialMap)):
            raise InputError("materials: phase change on ranks takes one fossph.Material; several materials run "
                             "serially (fossph.PhaseChangeModel)")
        if not isinstance(material, Material):
            raise InputError("material must be a fossph Material")
        if material.k_liquid is not None:
            raise InputError("material.k_liquid: a phase-dependent conductivity runs serially (fossph.PhaseChangeModel); "
                             "parallel runs take one k or k(T)")
        self.curve = curve_of(material)
        #: the enthalpy curves and the particles of each (one material), as :class:`fossph.PhaseChangeModel`
        self.curves = [self.curve]
        return super().model_material(_unit(material))

    def _setup_local(self, local, owned, material, boundaries, source, owned_arrays: bool = False):
        if self.mass_scheme:
            raise InputError(f"scheme: phase change on ranks does not take {self.scheme!r} (its mass operator); "
                             "use 'positive' or 'fo-ssph', or run serially")
        super()._setup_local(local, owned, material, boundaries, source, owned_arrays)
        self.members = [np.arange(self.n)]
        #: the smallest apparent capacity dH/dT (what limits an explicit step)
        self.min_capacity = np.full(self.n, self.curve.min_capacity)

    # -- the state ------------------------------------------------------------------------------
    def enthalpy(self, T: np.ndarray) -> np.ndarray:
        """``H(T)`` (n,) [J/m^3] at the owned particles."""
        return self.curve.enthalpy(np.asarray(T, dtype=float))

    def temperatures(self, state: np.ndarray) -> np.ndarray:
        """``T(H)`` (n,): the exact inverse of the enthalpy at the owned particles."""
        return state if self._in_rate else self.curve.temperature(state)

    def liquid_fraction(self, state: np.ndarray) -> np.ndarray:
        """``f_l`` (n,) in [0, 1] of the owned enthalpies."""
        return self.curve.liquid_fraction(state)

    def initial(self, value) -> np.ndarray:
        """The owned enthalpies of initial temperatures (collective; a number, a global array or ``T0(x)``)."""
        with self._on_temperatures():
            T = super().initial(value)
        return self.enthalpy(T)

    def constrain(self, t: float, state: np.ndarray) -> None:
        """Set the enthalpy of the owned Dirichlet particles (in place) to that of their temperatures at t."""
        if self._in_rate:
            super().constrain(t, state)
        elif self._dirichlet.size:
            def set_values():
                state[self._dirichlet] = self.enthalpy(self.boundaries.dirichlet_values(t))
            self._safe(set_values, 0)

    def temperature_range(self, state: np.ndarray, t: float = 0.0) -> tuple[float, float]:
        T = self.temperatures(state) if np.shape(state) == (self.n,) else state
        return super().temperature_range(T, t)

    # -- the rate -------------------------------------------------------------------------------
    def rate(self, t: float, state: np.ndarray) -> np.ndarray:
        """``dH/dt`` (n,) of the owned enthalpies (collective): the unit-capacity rate at ``T(H)``."""
        T = self.curve.temperature(state)
        with self._on_temperatures():
            return super().rate(t, T)

    def flux(self, t: float, state: np.ndarray, k: np.ndarray | None = None, homogeneous: bool = False) -> np.ndarray:
        """Heat flux ``-k grad T(H)`` (n, dim) on owned particles (collective)."""
        T = state if self._in_rate else self.curve.temperature(state)
        with self._on_temperatures():
            return super().flux(t, T, k, homogeneous)

    def interpolate(self, state: np.ndarray, points) -> np.ndarray:
        """Temperatures at points (m, dim) on every rank (collective): the interpolation of ``T(H)``."""
        with self._on_temperatures():
            return super().interpolate(self.curve.temperature(state), points)

    def jacobian_radius(self, k: np.ndarray, t: float = 0.0, matvec=None) -> complex:
        """The unit-capacity operator's eigenvalue of largest modulus over the smallest apparent capacity."""
        return super().jacobian_radius(k, t, matvec) / self.curve.min_capacity

    @property
    def linear_in_state(self) -> bool:
        """Never: ``T(H)`` is nonlinear whatever k (implicit steps take Newton's iteration on H)."""
        return False

    def state_temperatures(self, state: np.ndarray) -> np.ndarray:
        return self.curve.temperature(state)

    def state_slope(self, state: np.ndarray) -> np.ndarray:
        """``dT/dH`` (0 across a pure substance's jump): Newton's Jacobian ``J_T diag(dT/dH)``, as serially."""
        return self.curve.inverse_slope(state)

    def linear_stepper(self, backend: str = "auto"):
        """None: the compiled stepper advances temperatures, the state here is the enthalpy."""
        return None
