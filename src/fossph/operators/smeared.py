r"""Several materials smeared over the pair: the harmonic-mean pair conductivity of Cleary & Monaghan.

Where materials meet, the particle schemes that approximate the conduction term by pair sums (the
two-pass schemes of :mod:`fossph.operators.twopass`, the MSPH and Brookshaw Laplacians of
:mod:`fossph.operators.laplacian`) weight each pair ``(i, j)`` with the harmonic mean of the two
particles' conductivities, per axis (Cleary & Monaghan, "Conduction modelling using smoothed particle
hydrodynamics", J. Comput. Phys. 148, 1999):

.. math::

    k^H_{ij} = \frac{2 k_i k_j}{k_i + k_j}, \qquad
    y_i = \sum_j A_{ij}\, k^H_{ij}\, (T_j - T_i)

for a difference operator ``A`` (rows summing to zero: a gradient component, a Laplacian). Within one
material ``k^H_ij`` is the material's k and the scheme is unchanged; across an interface it is the
series conductance of the two sides, so the flux is continuous to first order in the spacing (the
known result for smeared interfaces, docs/method.md "materials and interfaces"). A shared
(perfect-contact) interface particle straddles both materials and takes the harmonic mean of its own
side's k and the far side's, read at the nearest particle of the far material that is on no interface
(:class:`PairConductivity`): for any conductivity field the scheme is given (``k(T)``, its maximum
over a temperature range), the far side's value comes from the same field.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..errors import InputError
from ..materials import MaterialConductivity, harmonic_mean
from ..particles import Particles

__all__ = ["PairConductivity", "pair_conductivity"]


def pair_conductivity(particles: Particles, conductivity) -> "PairConductivity | None":
    """The pair conductivity of several materials (a :class:`fossph.materials.MaterialConductivity`),
    None for one material (the scheme then runs unchanged)."""
    if isinstance(conductivity, MaterialConductivity):
        return PairConductivity(particles, conductivity)
    return None


def _dh_dx(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``d/dx (2 x y / (x + y)) = 2 y^2 / (x + y)^2``."""
    return 2.0 * y * y / (x + y) ** 2


class PairConductivity:
    """The harmonic-mean pair weights of several materials on one particle set (module docstring).

    :attr:`index` are the shared interface particles, :attr:`proxy` the particle whose conductivity
    stands for the far side of each (the nearest particle of the far material on no interface).
    """

    def __init__(self, particles: Particles, conductivity: MaterialConductivity):
        self.n, self.dim = particles.n, particles.dim
        self.conductivity = conductivity
        mid = conductivity.material_id
        shared = np.zeros(self.n, dtype=bool)
        faces = [f for f in conductivity.interfaces if f.face.twin is None and f.a != f.b]
        for f in faces:
            shared[f.face.index] = True
        index, proxy = [], []
        seen = np.zeros(self.n, dtype=bool)
        for f in faces:
            idx = f.face.index[~seen[f.face.index]]  # a particle on two interfaces keeps its first
            seen[idx] = True
            pool = np.flatnonzero((mid == f.b) & ~shared)
            if pool.size == 0:
                pool = np.flatnonzero(mid == f.b)
            if pool.size == 0:
                raise InputError(f"interfaces.{f.name}: material {conductivity.names[f.b]!r} on its side "
                                 "has no particle of its own (only interface particles)")
            _, near = cKDTree(particles.x[pool]).query(particles.x[idx])
            index.append(idx)
            proxy.append(pool[np.atleast_1d(near)])
        cat = (lambda parts: np.concatenate(parts).astype(np.int64)) if index else (
            lambda parts: np.zeros(0, np.int64))
        #: the shared interface particles and the far-side particle of each
        self.index, self.proxy = cat(index), cat(proxy)

    # -- the conductivity of each particle ---------------------------------------------------
    def effective(self, k) -> np.ndarray:
        """(n, dim) per-particle conductivity from the materials' field ``k`` (n, dim): shared interface
        particles take the harmonic mean of their two sides."""
        out = np.array(np.broadcast_to(np.asarray(k, dtype=float), (self.n, self.dim)))
        if self.index.size:
            out[self.index] = harmonic_mean(out[self.index], out[self.proxy])
        return out

    def slopes(self, k, kp) -> list[sp.csr_matrix]:
        """Per axis, ``d k_eff / dT`` (n, n) of :meth:`effective` for ``k(T)``, ``k'(T)`` (n, dim)."""
        k = np.broadcast_to(np.asarray(k, dtype=float), (self.n, self.dim))
        kp = np.broadcast_to(np.asarray(kp, dtype=float), (self.n, self.dim))
        i, p = self.index, self.proxy
        out = []
        for a in range(self.dim):
            diag = kp[:, a].copy()
            diag[i] = _dh_dx(k[i, a], k[p, a]) * kp[i, a]
            S = sp.csr_matrix((np.concatenate([diag, _dh_dx(k[p, a], k[i, a]) * kp[p, a]]),
                               (np.concatenate([np.arange(self.n), i]), np.concatenate([np.arange(self.n), p]))),
                              shape=(self.n, self.n))
            out.append(S)
        return out

    # -- pair-weighted difference operators ------------------------------------------------------
    def _pairs(self, A: sp.csr_matrix):
        A = sp.csr_matrix(A)
        n = A.shape[1]
        rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
        i, a, j = rows % n, rows // n, A.indices
        return A, rows, i, a, j, j != i

    def weighted(self, A: sp.csr_matrix, keff: np.ndarray) -> sp.csr_matrix:
        """The difference operator ``A`` (``dim_A n`` rows, row ``r`` of particle ``r % n`` and axis
        ``r // n``; rows summing to zero) with each pair weighted by ``k^H_ij`` of its axis:
        off-diagonal ``A_rj k^H_ij``, diagonal minus their sum (rows still summing to zero)."""
        A, rows, i, a, j, off = self._pairs(A)
        data = np.where(off, A.data * harmonic_mean(keff[i, a], keff[j, a]), 0.0)
        diag = -np.bincount(rows, weights=data, minlength=A.shape[0])
        out = sp.csr_matrix((np.concatenate([data[off], diag]),
                             (np.concatenate([rows[off], np.arange(A.shape[0])]),
                              np.concatenate([j[off], np.arange(A.shape[0]) % A.shape[1]]))), shape=A.shape)
        out.sum_duplicates()
        out.eliminate_zeros()
        return out

    def weighted_jacobian(self, A: sp.csr_matrix, T: np.ndarray, k, kp) -> sp.csr_matrix:
        """``d/dT`` of ``y = weighted(A, k_eff(T)) @ T`` (exact for the pair formula): the weighted
        operator plus ``(U + V) dk_eff/dT`` per axis, ``U_ri = sum_j A_rj (T_j - T_i) dk^H/dk_i``,
        ``V_rj = A_rj (T_j - T_i) dk^H/dk_j``."""
        keff = self.effective(k)
        A, rows, i, a, j, off = self._pairs(A)
        c = np.where(off, A.data * (T[j] - T[i]), 0.0)
        ki, kj = keff[i, a], keff[j, a]
        u = np.bincount(rows, weights=c * _dh_dx(ki, kj), minlength=A.shape[0])
        P = sp.csr_matrix((np.concatenate([(c * _dh_dx(kj, ki))[off], u]),
                           (np.concatenate([rows[off], np.arange(A.shape[0])]),
                            np.concatenate([j[off], np.arange(A.shape[0]) % A.shape[1]]))), shape=A.shape)
        n = A.shape[1]
        S = self.slopes(k, kp)
        blocks = [P[b * n:(b + 1) * n] @ S[b] for b in range(A.shape[0] // n)]
        return sp.csr_matrix(self.weighted(A, keff) + sp.vstack(blocks, format="csr"))
