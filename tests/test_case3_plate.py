"""Case 3 of the paper (Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011), Table 2: the
dimensional plate at 81 x 81, h = 1.1 d0, dt = 1e-4."""

import numpy as np
import pytest

import fossph as fs
from fossph.validate import paper

PAPER = {t: paper.TABLE2["FO-SSPH"][t] for t in (0.05, 0.1, 0.5, 1.0)}  # the paper's FO-SSPH centre values


@pytest.fixture(scope="module")
def result():
    case = fs.cases.plate()
    return case.run()


@pytest.mark.parametrize("t", sorted(PAPER))
def test_centre_matches_exact_transient_and_paper(result, t):
    centre = result.probe([[0.5, 0.5]], t)[0]
    exact = fs.exact.plate(0.5, 0.5, t)
    assert abs(centre - exact) < 0.1
    assert abs(centre - PAPER[t]) < 0.1


def test_early_times(result):
    assert abs(result.probe([[0.5, 0.5]], 0.001)[0]) < 1e-6
    assert abs(result.probe([[0.5, 0.5]], 0.01)[0] - fs.exact.plate(0.5, 0.5, 0.01)) < 0.1


def test_whole_field_close_to_exact_away_from_the_hot_corners(result):
    x = result.particles.x
    corner_dist = np.minimum(np.hypot(x[:, 0], 1 - x[:, 1]), np.hypot(1 - x[:, 0], 1 - x[:, 1]))
    sel = (corner_dist > 0.2) & (x[:, 1] < 0.999)
    err = np.abs(result.at(0.1) - fs.exact.plate(x[:, 0], x[:, 1], 0.1))[sel]
    assert err.max() < 1.0


def test_checkerboard_mode_exists_but_is_not_excited(result):
    """The two-pass first-derivative Laplacian has a spurious odd-even mode (docs/method.md): it decays
    far slower than the slowest physical mode 2 pi^2 = 19.7 1/s. It must exist in the operator (a
    property of the method, checked so a change to the operators is noticed) and stay negligible in
    the plate solution."""
    import scipy.sparse.linalg as spla

    small = fs.cases.plate(n=41).model
    L = small.linear[small.free][:, small.free].tocsc()
    vals, vecs = spla.eigs(L, k=3, sigma=0, which="LM")
    slowest = int(np.argmin(np.abs(vals.real)))
    assert abs(vals[slowest].real) < 2 * np.pi**2 / 10
    # its eigenvector is the odd-even pattern times a one-signed envelope (the mode the central
    # first difference cannot see), so the decay rate is not a physical one
    v = vecs[:, slowest].real
    xf = small.particles.x[small.free]
    checker41 = (-1.0) ** np.rint(xf * 40).astype(int).sum(axis=1)
    assert abs(np.sum(v * checker41)) > 0.999 * np.sum(np.abs(v))
    # the physical slowest mode is there too: sin(pi x) sin(pi y), -2 pi^2 to second order in d = 1/40
    physical = spla.eigs(L, k=1, sigma=-2 * np.pi**2, return_eigenvectors=False)[0]
    assert abs(physical.real / (-2 * np.pi**2) - 1) < 0.02
    x = result.particles.x
    checker = (-1.0) ** np.rint(x * 80).astype(int).sum(axis=1)
    inner = ~result.particles.boundary_mask()
    for t in (0.05, 0.1, 0.5, 1.0):
        err = result.at(t) - fs.exact.plate(x[:, 0], x[:, 1], t)
        assert abs(np.mean((err * checker)[inner])) < 1e-3  # measured 1.5e-4 C at t = 0.05
