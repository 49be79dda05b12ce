r"""Element-free Galerkin (EFG) method for transient heat conduction, on fossph's particle sets.

The meshless Galerkin method the paper compares FO-SSPH with (its Tables 2 and 3):
Belytschko, Lu & Gu, "Element-free Galerkin methods", Int. J. Numer. Meth. Eng. 37 (1994)
229-256. It solves the problem of :class:`fossph.model.HeatModel` -- same
:class:`~fossph.particles.Particles`, :class:`~fossph.material.Material` (k(T) polynomials,
per-axis anisotropy), :mod:`fossph.boundary` conditions and sources -- by a Galerkin method on
moving least-squares (MLS) shape functions instead of particle collocation.

**Approximation** (:mod:`fossph.efg.mls`). ``T_h(x) = sum_I phi_I(x) a_I`` with
``phi_I(x) = p(x)^T A(x)^-1 w_I(x) p(x_I)``, ``A = sum_I w_I p(x_I) p(x_I)^T``, a linear
(default) or quadratic basis ``p`` and the cubic spline weight ``w_I = w(|x - x_I| / R_I)``
with support radius ``R_I = support * d_I`` (default 2.5 for the linear basis, 3.0 quadratic).
MLS reproduces the basis exactly (linear fields for the linear basis) but does not
interpolate: ``a_I`` are parameters, not the temperature at particle I, and
:attr:`EFGResult.temperatures` are ``T_h(x_I)``.

**Weak form** (:mod:`fossph.efg.problem`). With c = rho c_p, K = diag(k_a(T)), flux-type walls
written as the outward normal flux ``q.n = alpha + beta T`` (:class:`~fossph.boundary.Flux`,
:class:`~fossph.boundary.Robin`, :class:`~fossph.boundary.Convection`: boundary integrals) and
Dirichlet walls ``T = g`` imposed by **Nitsche's method**::

    int c T_t v + int grad v . K grad T + int_Gq (alpha + beta T) v
      - int_GD [(n.K grad T) v + (n.K grad v)(T - g) - (a_N k_ref / h)(T - g) v] = int G v

i.e. ``M da/dt + R(t, a) = 0``; for a linear problem ``R = K a - f(t)`` with the consistent mass
``M_IJ = int c phi_I phi_J`` and stiffness ``K`` assembled once (sparse, vectorised over the
background cells). ``a_N`` (``nitsche``, default 20), ``k_ref`` the largest conductivity on the
boundary temperature range, ``h`` the cell width across the wall.

*Why Nitsche.* MLS functions are not interpolating, so ``a_I = g`` at wall particles is not
``T = g``. Lagrange multipliers give a saddle-point system whose multiplier block has no mass
(a differential-algebraic system for CN/BDF2) and need a multiplier space compatible with the
MLS space; the full transformation method (``a = S^-1 T``) couples every wall row with the
whole support and turns the discontinuous corner data of the paper's plate (500 C top, 100 C
sides) into nodal values that must be chosen at the corner. Nitsche keeps the unknowns and the
symmetric positive-definite structure of M and K, is consistent (the exact solution satisfies
the discrete equations, so the order is not lost as with a pure penalty), and imposes any
g(x, t) -- discontinuous at corners, time-dependent -- through wall integrals at the Gauss
points only. Its one parameter must be large enough for coercivity; the default is checked by
the tests (positive-definite K, second order).

**Quadrature** (:mod:`fossph.efg.quadrature`): on boxes, Gauss-Legendre, ``order`` points per axis
on a background grid of cells (the lattice cells by default), wall segments likewise; on any other
2D domain (polygons with holes, :mod:`fossph.shapes`), the Delaunay triangles of the particles
clipped to the domain (:mod:`fossph.efg.triangulation`) with symmetric triangle rules and the
wall segments between wall particles (second order measured on the disc and the square with a
hole, ``benchmarks/bench_efg_shapes.py``).

**Time** (:mod:`fossph.efg.stepping`): BDF2 (default), Crank-Nicolson, backward Euler with the
mass matrix, one factorisation per distinct step for linear problems, Newton's method for
k(T) or T-dependent sources. 1D, 2D and 3D boxes, 2D domains of any shape.

**As a scheme** (:mod:`fossph.efg.scheme`): :class:`~fossph.efg.scheme.EFGConduction` is the
same discretisation as a conduction operator of :mod:`fossph.operators.protocol` (state: the MLS
coefficients; mass: the consistent mass; Dirichlet walls: Nitsche).

Example::

    from fossph import geometry, Material
    from fossph.boundary import Dirichlet
    from fossph.efg import EFGProblem
    p = geometry.rectangle(41)
    efg = EFGProblem(p, Material(k=10.0, rho=1.0, cp=10.0),
                     {"xmin": Dirichlet(100.0), "xmax": Dirichlet(100.0),
                      "ymin": Dirichlet(100.0), "ymax": Dirichlet(500.0)})
    res = efg.run(0.0, [0.05, 0.1], dt=1e-3, dt_min=1e-6)
    res.probe([[0.5, 0.5]], 0.1)

or, for any particle-scheme model or case: ``EFGProblem.from_model(fossph.cases.plate(41).model)``.
"""

from __future__ import annotations

from .mls import BASES, cubic_weight, shape_functions
from .problem import DEFAULT_NITSCHE, DEFAULT_ORDER, DEFAULT_SUPPORT, EFGProblem
from .stepping import METHODS, EFGResult, integrate, steady_state

__all__ = ["EFGProblem", "EFGResult", "integrate", "steady_state", "shape_functions", "cubic_weight",
           "BASES", "METHODS", "DEFAULT_SUPPORT", "DEFAULT_ORDER", "DEFAULT_NITSCHE"]
