"""Spectral checks (fossph.spectrum): the iterative resolvent gives the LU's eigenvalues."""

import numpy as np
import pytest
import scipy.sparse as sp

import fossph as fs
from fossph import fast, spectrum

needs_numba = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed (pip install 'fossph[fast]')")


def plate_model(n=41):
    return fs.cases.plate(n=n).model


def wavy(s):
    return s + 0.5 / (2 * np.pi) * np.sin(2 * np.pi * s)


def free_part(model):
    idx = np.flatnonzero(model.free)
    return sp.csr_matrix(model.linear, copy=True)[idx][:, idx]


def radius(model):
    return float(abs(model.linear).sum(axis=1).max())


@needs_numba
def test_lattice_growth_rate_by_products_matches_shift_invert(monkeypatch):
    m = plate_model(41)
    st = fast.LinearStepper(m, "compiled", explicit=False)
    used = []
    orig = spectrum.rightmost_by_products

    def spy(*a, **k):
        used.append(True)
        return orig(*a, **k)

    monkeypatch.setattr(spectrum, "rightmost_by_products", spy)
    g_products = spectrum.growth_rate(m.linear, m.free, radius(m), stepper=st)
    g_lu = spectrum.growth_rate(m.linear, m.free, radius(m))
    assert used == [True]
    # the plate's slowest mode is the odd-even mode (decay 1.40 at 41^2, docs/method.md)
    assert g_products == pytest.approx(-1.396, abs=2e-3)
    assert g_products == pytest.approx(g_lu, rel=1e-4)


def test_symmetric_lattice_modes_are_not_missed():
    # a symmetric start vector cannot see the antisymmetric odd-even mode; the seeded random one does
    m = plate_model(41)
    lf = free_part(m)
    ev = spectrum.rightmost_eigenvalues(lf, radius(m))
    assert ev[0].real == pytest.approx(-1.396, abs=2e-3)


@needs_numba
def test_products_give_up_and_lu_takes_over(monkeypatch):
    m = plate_model(31)
    st = fast.LinearStepper(m, "compiled", explicit=False)
    with pytest.raises(spectrum.TooManyProducts):
        spectrum.rightmost_by_products(st, np.flatnonzero(m.free), max_products=5)
    monkeypatch.setattr(spectrum.rightmost_by_products, "__defaults__", (2, 5))
    g = spectrum.growth_rate(m.linear, m.free, radius(m), stepper=st)
    assert g == pytest.approx(spectrum.growth_rate(m.linear, m.free, radius(m)), rel=1e-9)


@needs_numba
def test_growing_mode_found_on_graded_particles_with_either_path():
    p = fs.block(21, dim=2, smoothing=1.2, grading=wavy)
    m = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in p.walls})
    sim = fs.Simulation(m, 0.0)
    g = sim.growth_rate()
    assert g > 5.0
    assert g == pytest.approx(spectrum.growth_rate(m.linear, m.free, radius(m)), rel=1e-3)


def test_dominant_eigenvalue_from_below_on_a_uniformly_dense_spectrum():
    # the hard case for power steps: eigenvalues evenly spaced up to the extreme one
    d = -np.linspace(1.0, 100.0, 500)
    lam = spectrum.dominant_eigenvalue(lambda v: d * v, d.size)
    assert -100.0 <= lam.real <= -99.8 and lam.imag == 0
