"""Support membership at the edge (issue 13, item 17): at h = 1.0 d the lattice pairs at exactly 2 d sit
on the cubic spline's support edge, where the kernel and its derivative vanish; they must not be kept
or dropped by rounding."""

from __future__ import annotations

import numpy as np
import pytest

import fossph as fs
from fossph import neighbors
from fossph.operators import assembly


def _model(n, smoothing, monkeypatch=None, compiled=True):
    if monkeypatch is not None and not compiled:
        monkeypatch.setattr(assembly, "HAVE_NUMBA", False)  # the reference (pair array) path
    p = fs.rectangle(n, smoothing=smoothing)
    return p, fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")


def _interior_patterns(p, A, n, margin=6):
    d = 1.0 / (n - 1)
    inner = np.flatnonzero(np.all((p.x > margin * d) & (p.x < 1 - margin * d), axis=1))
    return {tuple(np.sort(A.indices[A.indptr[i]:A.indptr[i + 1]] - i)) for i in inner}


@pytest.mark.parametrize("compiled", [True, False])
def test_interior_rows_share_one_pattern_at_h_equal_d(monkeypatch, compiled):
    if compiled and not assembly.HAVE_NUMBA:
        pytest.skip("numba not installed")
    p, model = _model(81, 1.0, monkeypatch, compiled)
    L = model.linear.tocsr()
    assert len(_interior_patterns(p, L, 81)) == 1
    # nothing stored that is zero in exact arithmetic: no entries of the support's edge (there were
    # ~44 000 of ~1e-40 relative), no cancellations of the composition (~1e-32 relative)
    a = np.abs(L.data)
    assert np.count_nonzero(a < 1e-20 * a.max()) == 0


def test_pairs_on_the_edge_are_not_neighbours():
    p = fs.rectangle(21, smoothing=1.0)
    pairs = neighbors.find_pairs(p, 2.0)
    assert pairs.r.max() < 2.0 * pairs.h.min() * (1 - 0.5 * neighbors.EDGE_RTOL)
    counts = pairs.count(p.n).reshape(21, 21)
    assert np.all(counts[2:-2, 2:-2] == 8)  # the 3 x 3 block: the (2, 0) points are on the edge
    if assembly.HAVE_NUMBA:
        indptr, _ = assembly.neighbour_csr(p, 2.0)
        assert np.array_equal(np.diff(indptr), pairs.count(p.n))


def test_the_fast_paths_apply_at_h_equal_d():
    pytest.importorskip("numba")
    from fossph.stepping.compiled import LinearStepper

    _, model = _model(81, 1.0)
    st = LinearStepper(model, "compiled")
    assert st.split.stencil_rows / st.rows.size > 0.98  # was 0 % (16 interior patterns)
    sim = fs.Simulation(model, 0.0)
    assert sim.growth_rate(0.1) <= 0 and sim.growth_method == "screen"  # no fallback to a sparse LU
