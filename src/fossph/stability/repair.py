"""Repair of a growing mode: positive stencils on the rows that carry it (docs/method.md, "Growing modes").

A two-pass scheme chosen by name (FO-SSPH of Jiang, Ouyang et al., Acta Physica Sinica 60, 090206,
2011; SPH, CSPM, FPM) can have a growing mode on particles generated for curved domains (a hexagonal
lattice clipped to a circle) or jittered ones. The growing-mode rule (:mod:`fossph.stability.verdict`)
accepts such a mode while it gains at most :data:`~fossph.stability.verdict.GROWTH_LIMIT` on the answer,
which can still ruin it. Where an accepted mode would gain more than :data:`REPAIR_GAIN` over the run,
:class:`fossph.Simulation` gives the rows that carry it the positive (M-matrix) stencils of
:class:`fossph.operators.positive.PositiveConduction`, as the re-entrant-corner rule does
(:mod:`fossph.operators.corners`), and checks again; a run whose mode survives is refused (as one whose
mode gains more than the limit is, before any repair) with a pointer to ``scheme = "auto"`` / ``"positive"``.

The rows (:func:`growing_rows`): the rightmost eigenvectors of the linear rate on the free particles
(dense up to 300, shift-invert about the mode's rate above), the particles holding :data:`ENERGY` of the fastest growing
mode's energy, and every free particle within :data:`HALO` local spacings of them. Each round adds rows
until the mode gains at most :data:`REPAIR_GAIN` (at most :data:`MAX_ROUNDS` rounds and
:data:`MAX_FRACTION` of the free particles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

#: a growing mode that gains more than this factor on the answer over the run is repaired
REPAIR_GAIN = 2.0
#: rounds of row additions before the repair gives up
MAX_ROUNDS = 8
#: the repair gives up beyond this fraction of the free particles (the scheme is then the wrong one)
MAX_FRACTION = 0.5
#: the rows holding this fraction of the fastest growing mode's energy are its core
ENERGY = 0.8
#: free particles within this many local spacings of the core join it
HALO = 1.5
#: eigenpairs computed per round (the growing ones among them are used)
PAIRS = 4


@dataclass(frozen=True)
class Repair:
    """What the repair did (:attr:`fossph.Simulation.repair`)."""

    rows: int  #: rows given positive stencils (the re-entrant-corner rows included)
    rate_before: float  #: the mode's growth rate before [1/s]
    gain_before: float  #: what it would gain on the answer over the run, before
    rate_after: float | None  #: the largest growth rate after (None or <= 0: no growing mode left)
    gain_after: float  #: the gain after (1: none)
    ok: bool  #: whether the gain after is at most :data:`REPAIR_GAIN`

    @property
    def text(self) -> str:
        after = ("no growing mode left" if self.rate_after is None or self.rate_after <= 0 else
                 f"+{self.rate_after:.4g} 1/s, x{self.gain_after:.3g}")
        return (f"positive stencils on {self.rows} rows carrying a growing mode (eigenvalue real part "
                f"+{self.rate_before:.4g} 1/s, x{self.gain_before:.3g} on the answer over the run): {after}")


def growing_rows(model, rate: float) -> np.ndarray:
    """Indices of the free particles carrying the growing modes of ``model.linear`` near the growth
    rate ``rate`` [1/s] (the screen's; see the module docstring); empty when no eigenvector of a
    growing mode was found."""
    L, free = model.linear, model.free
    idx = np.flatnonzero(free)
    if L is None or idx.size < 3:
        return np.zeros(0, dtype=np.int64)
    Lf = sp.csr_matrix(L, copy=True)[idx][:, idx]
    if idx.size <= 300:
        ev, V = np.linalg.eig(Lf.toarray())
    else:  # shift-invert about the mode's rate: it and its neighbours converge in a few steps
        sigma = 1.01 * float(rate) + 1e-9 * float(abs(Lf).sum(axis=1).max())
        ev, V = spla.eigs(Lf, k=min(PAIRS, idx.size - 2), sigma=sigma, which="LM", tol=1e-8,
                          ncv=min(idx.size - 1, 20), v0=np.random.default_rng(0).standard_normal(idx.size))
    if not np.any(ev.real > 0):
        return np.zeros(0, dtype=np.int64)
    energy = np.abs(V[:, int(np.argmax(ev.real))]) ** 2  # the fastest growing mode: one per round
    order = np.argsort(-energy)
    cum = np.cumsum(energy[order])
    core = idx[order[:int(np.searchsorted(cum, ENERGY * cum[-1])) + 1]]
    x, d = model.particles.x, model.particles.spacing
    dist, near = cKDTree(x[core]).query(x)
    return np.flatnonzero((dist <= HALO * d[core][near] * (1 + 1e-9)) & free).astype(np.int64)


def gain(verdict) -> float:
    """What a verdict's mode gains on the answer over the run (1 without a growing mode)."""
    return 1.0 if verdict is None else math.exp(min(verdict.log_factor, 700.0))
