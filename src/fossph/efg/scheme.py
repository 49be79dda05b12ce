"""The element-free Galerkin method as a scheme of the conduction protocol (:mod:`fossph.operators.protocol`).

EFG (Belytschko, Lu & Gu, Int. J. Numer. Meth. Eng. 37, 1994; the method the paper of Jiang,
Ouyang et al., Acta Physica Sinica 60, 090206, 2011, compares FO-SSPH with, docs/method.md) is
a Galerkin method on MLS shape functions (:class:`fossph.efg.problem.EFGProblem`). Its unknowns
are the MLS coefficients ``a`` (the scheme's *state*), not the particle temperatures, and its
semi-discrete system with unit heat capacity is ``M_g da/dt = -R(t, a)`` with the consistent
mass ``M_g = int phi_I phi_J`` and the conduction residual ``R`` (stiffness, flux walls and
Nitsche's Dirichlet walls). In the protocol's form ``M C_p da/dt = apply(a) + M G`` the rows are
divided by ``m_I = int phi_I`` (the row sums of ``M_g``, as ``sum_J phi_J = 1``):

    mass = diag(1/m) M_g   (rows summing to one),      apply(a) = -diag(1/m) R(t, a),

so ``M G`` with the particle values of G is the Galerkin load ``int phi_I G`` up to the MLS
approximation of G (second order), and ``M^-1 L = -M_g^-1 K`` keeps the real negative spectrum
of the symmetric positive-definite pair: no growing modes, no explicit step bound (EFG runs with
the implicit integrators that take a mass operator). Dirichlet walls are weak (Nitsche), so no
particle is held (``Capabilities.weak_dirichlet``).

:meth:`EFGConduction.temperatures` is ``S a`` with ``S`` the shape functions at the particles,
:meth:`EFGConduction.project` solves ``S a = T0``; :meth:`EFGConduction.interpolate` (probes) and
:meth:`EFGConduction.flux` read the state, as :class:`fossph.HeatModel` passes it.
The options are those of ``[scheme] name = "efg"`` in case files (``basis``, ``support``,
``quadrature``, ``nitsche``; :data:`OPTIONS`, :data:`SPEC`).

Several materials (a :class:`fossph.materials.MaterialConductivity`): each integration cell takes its
material's ``k(T)`` (:mod:`fossph.efg.cells`), the heat capacity stays the model's per particle (so one
``rho c_p`` for all materials: a capacity jump is refused);
interfaces in perfect contact only (``Capabilities.materials = "smeared"``: the MLS field is smooth
across the interface, whose kink it cannot follow; the order measured is in docs/method.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError
from ..material import Material
from ..materials import MaterialConductivity, MaterialMap
from ..operators.protocol import Capabilities, Option, SchemeSpec
from ..operators.smeared import pair_conductivity
from .mls import BASES
from .problem import DEFAULT_NITSCHE, EFGProblem

NAME = "efg"


class ShapeGradient:
    """The gradient at the particles of the EFG field of a state, ``dT/dx_a = components[a] @ a``
    (what :attr:`fossph.HeatModel.gradient` reads: ``counts`` are the nodes in each particle's
    supports, for ``fossph check``)."""

    kept_pairs = None

    def __init__(self, problem: EFGProblem):
        self.components = problem.gradient_matrices(problem.nodes)
        self.counts = np.diff(problem.shape_matrix(problem.nodes).indptr)

    def matrix(self) -> sp.csr_matrix:
        """The stacked components (dim n, n)."""
        return sp.csr_matrix(sp.vstack(self.components))


class EFGConduction:
    """The EFG conduction operator on the MLS coefficients (module docstring); it implements
    :class:`fossph.operators.protocol.ConductionOperator` structurally.

    ``particles`` are the nodes, ``boundaries`` their :class:`~fossph.boundary.BoundarySet`,
    ``conductivity`` a :class:`~fossph.material.Conductivity`; ``options``: ``basis``, ``support``,
    ``quadrature``, ``nitsche`` (missing ones take their defaults).

    On an MPI rank (:mod:`fossph.parallel.efg`) ``particles`` are the rank's wide local nodes, ``points``
    the Gauss points of the cells that touch its owned nodes' supports, ``rows`` those owned nodes (the
    rows that are complete: the others are scaled by 0), ``value_range`` and ``scale`` the global ones
    (:class:`~fossph.efg.problem.EFGProblem`).
    """

    name = NAME
    definite = False  # M = diag(1/m) M_g is not symmetric (M_g is; the spectrum of M^-1 L is real negative)

    def __init__(self, particles, boundaries, conductivity, free=None, kernel=None,
                 options: Mapping[str, Any] | None = None, *, points=None, rows: np.ndarray | None = None,
                 value_range: tuple[float, float] | None = None, scale: float | None = None):
        opts = {"basis": "linear", "support": None, "quadrature": None, "nitsche": DEFAULT_NITSCHE}
        opts.update(options or {})
        mm = getattr(conductivity, "materials", None)
        if mm is not None and np.unique(np.concatenate([np.ravel(m.rho * m.cp) for m in mm.parts])).size > 1:
            # the model scales the mass per particle, M diag(C): with C jumping between materials the pair
            # (K, M diag(C)) is no longer symmetric-definite and growing modes appear (+1.7e6 1/s at a ratio
            # of 1000); rho c_p per integration cell would need the source's load apart from the mass
            raise InputError("materials: scheme 'efg' needs one heat capacity rho c_p for all materials (its "
                             "consistent mass takes the capacity per particle); use scheme 'positive'")
        self.problem = P = EFGProblem(particles, _unit_capacity(particles, conductivity), boundaries.conditions,
                                      basis=opts["basis"], support=opts["support"], order=opts["quadrature"],
                                      nitsche=opts["nitsche"], points=points, value_range=value_range,
                                      scale=scale)
        self.n, self.dim = P.n, P.dim
        self.free = np.ones(self.n, dtype=bool)  # Nitsche: no particle is held
        row = np.asarray(P.M.sum(axis=1)).ravel()
        complete = slice(None) if rows is None else np.asarray(rows, dtype=np.int64)
        if not np.all(row[complete] > 0):
            raise InputError("EFG: a shape function has a non-positive integral (the support is too small for "
                             "the integration cells); increase scheme.support")
        self._scale = np.zeros(self.n)
        self._scale[complete] = 1.0 / row[complete]
        self.mass = sp.csr_matrix(sp.diags(self._scale) @ P.M)
        self.mass.sort_indices()
        self._S: sp.csr_matrix | None = None
        self._beta_t = bool(P.boundaries.time_dependent()[1])
        self._matrices: dict[tuple, sp.csr_matrix] = {}
        self._gradient: ShapeGradient | None = None
        self._lu: Any = None
        #: several materials: the harmonic mean at shared interface particles of the flux output
        self._pair = pair_conductivity(particles, conductivity)
        self.stats = {"nodes": self.n, "basis": P.basis, "support": P.support, "quadrature": P.order,
                      "quadrature_points": P.quadrature_points, "cells": int(P.domain.weights.shape[0]),
                      "mass_nonzeros": int(P.M.nnz), "nonzeros_per_row": float(P.M.nnz / max(self.n, 1))}

    # -- the rate ----------------------------------------------------------------------------
    def _rows(self, A):
        return sp.csr_matrix(sp.diags(-self._scale) @ A)

    def apply(self, T, k=None, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``-diag(1/m) R(t, a)`` for the coefficients ``a`` (``T``): the state, not temperatures."""
        r, _ = self.problem.residual(t, np.asarray(T, dtype=float), jacobian=False, homogeneous=homogeneous)
        return -self._scale * r

    def matrix(self, k=None, t: float = 0.0, rowscale: np.ndarray | None = None) -> sp.csr_matrix:
        """``-diag(1/m) K`` for the constant conductivity ``k`` (dim,) (the material's when None); kept
        per ``k`` while the wall coefficients do not depend on time (models ask once per step)."""
        kk = np.asarray(self.problem.k.constant if k is None else k, dtype=float)
        kk = np.ascontiguousarray(kk if kk.ndim == 2 else np.broadcast_to(kk, (self.dim,)))
        key = None if self._beta_t else (kk.shape, kk.tobytes())
        if key is not None and key in self._matrices:
            L = self._matrices[key]
        else:
            L = self._rows(self.problem.stiffness(t, k))
            if key is not None:
                self._matrices = {key: L}
        if rowscale is not None:
            L = sp.csr_matrix(sp.diags(np.asarray(rowscale, dtype=float)) @ L)
        else:
            L = L.copy()
        L.sum_duplicates()
        L.sort_indices()
        return L

    def constant(self, k=None, t: float = 0.0) -> np.ndarray:
        return self.apply(np.zeros(self.n), k, t)

    def jacobian(self, T, k=None, kp=None, t: float = 0.0) -> sp.csr_matrix:
        """``d apply / da``: the analytic Jacobian of the residual (k(T) at the Gauss points)."""
        if self.problem.linear:
            return self.matrix(None, t)
        _, J = self.problem.residual(t, np.asarray(T, dtype=float), jacobian=True)
        return self._rows(J)

    # -- state and fields --------------------------------------------------------------------------
    @property
    def shapes(self) -> sp.csr_matrix:
        """The shape functions at the particles, ``T = S a`` (n, n)."""
        if self._S is None:
            self._S = self.problem.shape_matrix(self.problem.nodes)
        return self._S

    def temperatures(self, state: np.ndarray) -> np.ndarray:
        return self.shapes @ np.asarray(state, dtype=float)

    def project(self, T0: np.ndarray) -> np.ndarray:
        """The coefficients whose field takes the values ``T0`` at the particles: ``S a = T0``."""
        if self._lu is None:
            self._lu = spla.splu(sp.csc_matrix(self.shapes))
        return self._lu.solve(np.broadcast_to(np.asarray(T0, dtype=float), (self.n,)).copy())

    def interpolate(self, T: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The EFG field ``sum_I phi_I(x) a_I`` at ``points`` (m, dim) of the state ``T`` (the coefficients
        a, as the model holds them)."""
        return self.problem.shape_matrix(points) @ np.asarray(T, dtype=float)

    @property
    def gradient(self) -> ShapeGradient:
        """The shape-function gradient at the particles (:class:`ShapeGradient`), built on first use."""
        if self._gradient is None:
            self._gradient = ShapeGradient(self.problem)
        return self._gradient

    def probe_matrix(self, points: np.ndarray) -> sp.csr_matrix:
        """The shape functions at ``points`` (m, n): probe values ``= probe_matrix @ state``."""
        return self.problem.shape_matrix(points)

    def flux(self, T, k=None, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``q = -K grad T_h`` (n, dim) at the particles of the state ``T`` (k(T) from the particle
        temperatures of the field; Nitsche walls: the field's own gradient there)."""
        a = np.asarray(T, dtype=float)
        P = self.problem
        grad = np.column_stack([G @ a for G in self.gradient.components])
        kk = (np.broadcast_to(P.k.constant, (self.n, self.dim)) if P.k.is_constant
              else P.k.values(self.temperatures(a)))
        if self._pair is not None:
            kk = self._pair.effective(kk)
        return -kk * grad

    def diagonal_bound(self, k=None, t: float = 0.0) -> None:
        """No Gershgorin step bound (EFG steps implicitly)."""
        return None

    def release(self) -> None:
        """Nothing to free: the shape functions serve the rate, the probes and the flux alike."""

    def capacity(self, C: np.ndarray) -> np.ndarray:
        """The heat capacity per particle (its rows are the particles' own)."""
        return C

    def describe(self) -> list[str]:
        s = self.stats
        return [f"EFG: {s['nodes']} nodes, {s['basis']} basis, support {s['support']:g} d, {s['cells']} integration "
                f"cells ({s['quadrature_points']} Gauss points), Nitsche walls, consistent mass "
                f"({s['nonzeros_per_row']:.1f} nonzeros per row)"]


def _unit_capacity(particles, conductivity) -> Material | MaterialMap:
    """The material(s) of the operator with unit heat capacity (the model applies its own per particle)."""
    if not isinstance(conductivity, MaterialConductivity):
        return Material(k=conductivity)
    resolved = conductivity.materials
    assert resolved is not None  # set by the MaterialMap the conductivity came from
    return MaterialMap(particles, resolved.names, [Material(k=part) for part in conductivity.parts],
                       resolved.material_id, resolved.interfaces)


def efg_conduction(particles, boundaries, conductivity, free, kernel, options) -> EFGConduction:
    """The registry factory of ``efg`` (:data:`fossph.operators.protocol.SchemeFactory`)."""
    return EFGConduction(particles, boundaries, conductivity, free, kernel, options)


#: the ``[scheme]`` options of ``name = "efg"`` (the former ``[efg]`` keys)
OPTIONS = (
    Option("basis", str, "linear", "MLS polynomial basis", choices=tuple(BASES)),
    Option("support", float, None, "support radius over the local spacing, R_I = support d_I "
                                   "(default 2.5 for the linear basis, 3.0 quadratic)", positive=True),
    Option("quadrature", int, None, "Gauss points per axis per box cell; triangles: a rule exact to degree "
                                    "2 quadrature (default 3 in 2D/3D, 6 in 1D; 4 and 8 quadratic)", positive=True),
    Option("nitsche", float, DEFAULT_NITSCHE, "Nitsche stabilisation factor a_N of the Dirichlet walls",
           positive=True),
)

#: the registry entry of ``efg`` (:func:`fossph.operators.registry.register_scheme` adds it)
SPEC = SchemeSpec(
    NAME, efg_conduction,
    "element-free Galerkin (Belytschko, Lu & Gu 1994): MLS shape functions, consistent mass, Nitsche walls; "
    "the implicit integrators with a mass operator",
    Capabilities(nonlinear_k=True, anisotropic=True, mpi=True, min_neighbours=lambda d: d + 1,
                 growing_modes="absent", mass=True, step_bound=False, weak_dirichlet=True, kernel_support=False,
                 materials="smeared"),
    OPTIONS, integrator="bdf2")
