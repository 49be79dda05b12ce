r"""The paper's two-pass form of the conduction term: ``fo-ssph``, ``sph``, ``cspm``, ``fpm``.

Jiang, Ouyang et al. (Acta Physica Sinica 60, 090206, 2011) write the conduction term in two
passes with one particle gradient ``G`` (eqs. 12 and 19):

.. math::

    q = -k(T)\, G T \quad (\text{wall conditions imposed: } q = M_q q + M_t T + a), \qquad
    C(T) = -D q,

``D`` being the divergence with the same pair vectors. At re-entrant flux-type corners the rows
of :mod:`fossph.operators.corners` (positive stencils) replace the two-pass rows (docs/method.md,
"Flux walls at re-entrant corners"). The linear part ``L = D B`` (``q = -B T + ...``) is composed
once by the compiled product :func:`fossph.operators.assembly.divergence_product` when the
gradient came from the compiled assembly.

**Several materials** (a :class:`fossph.materials.MaterialConductivity`): the flux pass takes the
harmonic-mean pair conductivity of Cleary & Monaghan (J. Comput. Phys. 148, 1999),
``q_i^a = -sum_j k^H_ij,a G^a_ij (T_j - T_i)`` instead of ``-k_i^a (G^a T)_i``
(:mod:`fossph.operators.smeared`); the wall conditions are imposed on it as before. One material
runs the paper's form unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..kernels import Kernel
from ..material import Conductivity
from ..particles import Particles
from .assembly import divergence_product
from .corners import CornerRows, corner_conduction
from .gradient import gradient_operator
from .output import GradientOutput
from .protocol import ConductionOperator
from .smeared import pair_conductivity

__all__ = ["TwoPassConduction"]


class TwoPassConduction(GradientOutput, ConductionOperator):
    """The two-pass conduction term of gradient scheme ``gradient`` (see the module docstring).

    Parameters
    ----------
    particles, boundaries, conductivity, free, kernel : as for every scheme
        (:class:`fossph.operators.protocol.ConductionOperator`).
    gradient : the gradient scheme (:data:`fossph.operators.gradient.SCHEMES`), chosen by the
        registry entry.
    """

    def __init__(self, particles: Particles, boundaries: BoundarySet, conductivity: Conductivity,
                 free: np.ndarray | None = None, kernel: str | Kernel = "cubic", *, gradient: str = "fo-ssph"):
        self.name = gradient
        self.n, self.dim = particles.n, particles.dim
        self.free = np.ones(self.n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
        self._particles, self._boundaries, self._conductivity = particles, boundaries, conductivity
        self._output(particles, boundaries, kernel, gradient)
        self._gradient = gradient_operator(particles, gradient, kernel)
        #: direct rows at re-entrant flux corners (:class:`fossph.operators.corners.CornerRows`), or None
        self.corner = corner_conduction(particles, boundaries, conductivity, self.free)
        self._E: sp.csr_matrix | None = None
        #: several materials: the harmonic-mean pair conductivity (:mod:`fossph.operators.smeared`), else None
        self.pair = pair_conductivity(particles, conductivity)
        self.stats: dict = {"gradient": gradient,
                            "corner_rows": 0 if self.corner is None else int(self.corner.rows.size)}

    def use_direct_rows(self, rows: np.ndarray) -> None:
        """Positive stencils on the free particles ``rows`` (they replace the corner rows: pass those
        too to keep them), e.g. the rows that carry a growing mode (:mod:`fossph.stability.repair`)."""
        self.corner = CornerRows(self._particles, self._boundaries, self._conductivity, self.free,
                                 np.asarray(rows, dtype=np.int64))
        self.stats["corner_rows"] = int(self.corner.rows.size)

    def _weighted_gradient(self, k: Any) -> sp.csr_matrix:
        """Several materials: the stacked gradient with each pair weighted by ``k^H_ij`` of its axis
        (``q = -(this) T`` before the walls); ``k`` the materials' conductivity (n, dim)."""
        assert self.pair is not None
        return self.pair.weighted(self.gradient.matrix(), self.pair.effective(k))

    def flux(self, T: np.ndarray, k: Any, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """Heat flux (n, dim) with the wall conditions imposed: ``-k grad T``, or for several materials
        the harmonic-mean pair flux (module docstring)."""
        if self.pair is None:
            return super().flux(T, k, t, homogeneous)
        q = -(self._weighted_gradient(k) @ T).reshape(self.dim, self.n).T
        if self.boundaries.has_flux:
            self.boundaries.apply_flux(t, T, q, homogeneous)
        return q

    def apply(self, T: np.ndarray, k: Any, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``-D q`` with ``q`` from :meth:`flux`; the corner rows replaced."""
        q = self.flux(T, k, t, homogeneous)
        out = -self.gradient.divergence_flat(q.T.ravel())
        if self.corner is not None:
            self.corner.replace(out, T, k, t, 1.0, homogeneous)
        return out

    def _divergence_product(self, B, bscale, rowscale):
        """``diag(rowscale) D diag(bscale) B`` with the divergence D of the gradient (compiled
        when the gradient came from the compiled assembly, else scipy products); ``bscale``
        (dim,): one factor per axis."""
        G = self.gradient
        if G.compiled:  # compiled assembly: numba is there
            B = B if B.has_sorted_indices else B.sorted_indices()
            return divergence_product(G.matrix(), B, bscale, rowscale)
        return sp.diags(rowscale) @ (G.divergence_matrix() @ (sp.diags(np.repeat(bscale, self.n)) @ B))

    def matrix(self, k: Any, t: float = 0.0, rowscale: np.ndarray | None = None) -> sp.csr_matrix:
        """``diag(rowscale) D B`` (n, n) for a constant conductivity ``k``: the flux operator ``B``
        (``q = -B T`` + known parts) with the wall projection, the corner rows replaced."""
        self.gradient.release_divergence()  # the composition does not need the cached views (memory)
        rowscale = np.ones(self.n) if rowscale is None else rowscale
        if self.pair is not None:  # several materials: per-particle k, the pair weights in the flux pass
            Gk = self._weighted_gradient(k)
            if self.boundaries.has_flux:
                Mq, Mt, _ = self.boundaries.flux_matrices(t)
                Gk = sp.csr_matrix(Mq @ Gk - Mt)
            L = self._divergence_product(Gk, np.ones(self.dim), rowscale)
            return self._finish(L, k, rowscale, t)
        kaxis = np.broadcast_to(np.asarray(k, dtype=float), (self.dim,))
        G = self.gradient.matrix()
        if self.boundaries.has_flux:
            Mq, Mt, _ = self.boundaries.flux_matrices(t)
            B = sp.csr_matrix(Mq @ sp.diags(np.repeat(kaxis, self.n)) @ G - Mt)
            bscale = np.ones(self.dim)
        else:
            B, bscale = G, kaxis
        return self._finish(self._divergence_product(B, bscale, rowscale), k, rowscale, t)

    def _finish(self, L, k: Any, rowscale: np.ndarray, t: float) -> sp.csr_matrix:
        """The composed ``L`` with the corner rows replaced, in canonical form."""
        if self.corner is not None:
            L = self.corner.replace_matrix(L, k, rowscale, t)
        L = sp.csr_matrix(L)
        if not self.gradient.compiled:  # the compiled product is canonical
            L.sum_duplicates()  # canonical form: later scipy calls (abs, indexing) would do it in place
            L.eliminate_zeros()
        return L

    def jacobian(self, T: np.ndarray, k: Any, kp: Any, t: float = 0.0) -> sp.csr_matrix:
        """``dC/dT`` (n, n): ``q = Mq (-k(T) (G T)) + Mt T + a`` gives
        ``dq/dT = -Mq (diag(k) G + diag(k' (G T)) E) + Mt`` (E stacks ``dim`` identities), ``dC/dT = -D dq/dT``."""
        n, dim = self.n, self.dim
        G, D = self.gradient.matrix(), self.gradient.divergence_matrix()
        if self.pair is not None:  # several materials: the exact derivative of the pair flux
            Jq = -self.pair.weighted_jacobian(G, T, k, kp)
            return self._finish_jacobian(Jq, D, T, k, kp, t)
        gT = G @ T
        kvec = np.asarray(k).T.ravel()
        if self._E is None:
            self._E = sp.vstack([sp.identity(n, format="csr")] * dim, format="csr")
        Jq = -(sp.diags(kvec) @ G + sp.diags(np.asarray(kp).T.ravel() * gT) @ self._E)
        return self._finish_jacobian(Jq, D, T, k, kp, t)

    def _finish_jacobian(self, Jq, D, T: np.ndarray, k: Any, kp: Any, t: float) -> sp.csr_matrix:
        """``dC/dT = -D dq/dT`` from the flux pass's ``dq/dT`` before the walls, corner rows replaced."""
        if self.boundaries.has_flux:
            Mq, Mt, _ = self.boundaries.flux_matrices(t, T)  # a nonlinear wall: its slope at T
            Jq = Mq @ Jq + Mt
        J = -(D @ Jq)
        if self.corner is not None:
            J = self.corner.replace_jacobian(J, T, k, kp, t)
        return sp.csr_matrix(J)
