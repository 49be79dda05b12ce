"""Shared test helpers (importable from test modules: pytest puts tests/ on sys.path)."""

import numpy as np

import fossph as fs


class StopAfter(fs.Observer):
    """Save the simulation state after ``n`` steps, then interrupt the run as Ctrl-C would."""

    def __init__(self, n: int):
        self.n, self.saved = n, None

    def on_step(self, sim):
        if sim.steps == self.n:
            self.saved = sim.state()
            raise KeyboardInterrupt


def dense_free_rate_matrix(model) -> np.ndarray:
    """The rate's matrix on the free (non-Dirichlet) particles, built column by column through the
    public ``model.rate`` (an independent route to the eigenvalues fossph's screens estimate).

    Valid for a model whose rate is affine in T (constant conductivity, no source): column j is
    ``rate(e_j) - rate(0)``. Dense, so for small models only (a few thousand particles at most).
    """
    n = model.particles.n
    idx = np.flatnonzero(model.free)
    base = model.rate(0.0, np.zeros(n))
    cols = np.empty((n, idx.size))
    e = np.zeros(n)
    for c, j in enumerate(idx):
        e[j] = 1.0
        cols[:, c] = model.rate(0.0, e) - base
        e[j] = 0.0
    return cols[idx]


def dense_eigenvalues(model) -> np.ndarray:
    """All eigenvalues of :func:`dense_free_rate_matrix` (numpy's dense solver), rightmost first."""
    ev = np.linalg.eigvals(dense_free_rate_matrix(model))
    return ev[np.argsort(-ev.real)]
