"""Spectral checks (fossph.stability): the iterative resolvent gives the LU's eigenvalues."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from helpers import dense_eigenvalues

import fossph as fs
from fossph import stability as spectrum
from fossph.stepping import compiled as fast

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
def test_stable_lattice_screens_clean_and_uses_no_factorisation(monkeypatch):
    m = plate_model(41)
    st = fast.LinearStepper(m, "compiled", explicit=False)
    monkeypatch.setattr(spectrum, "rightmost_eigenvalues", None)  # would fail if called
    assert spectrum.growth_rate(m.linear, m.free, radius(m), stepper=st) < 0
    assert spectrum.growth_rate(m.linear, m.free, radius(m), stepper=st, detect=0.5) < 0


def test_symmetric_lattice_modes_are_not_missed():
    # a symmetric start vector cannot see the antisymmetric odd-even mode; the random one (fixed RNG seed) does
    m = plate_model(41)
    lf = free_part(m)
    ev = spectrum.rightmost_eigenvalues(lf, radius(m))
    # independent source: ARPACK in shift-invert mode about 0 (the odd-even mode is the slowest, -1.396)
    slowest = spla.eigs(lf.tocsc(), k=3, sigma=0, which="LM", return_eigenvectors=False)
    assert ev[0].real == pytest.approx(slowest.real.max(), abs=1e-6)


def nonnormal_with_growth(n=400, growth=0.8, seed=1):
    """A dissipative-looking operator (spectrum in [-1000, -1] plus one real eigenvalue +growth),
    hidden by a random, well-conditioned similarity."""
    rng = np.random.default_rng(seed)
    lam = -np.geomspace(1.0, 1000.0, n)
    lam[n // 3] = growth
    S = np.eye(n) + 0.1 * rng.standard_normal((n, n)) / np.sqrt(n)
    return S @ np.diag(lam) @ np.linalg.inv(S)


@pytest.mark.parametrize("growth", [0.8, 30.0])
def test_screen_finds_a_hidden_growing_mode(growth):
    A = nonnormal_with_growth(growth=growth)
    rad = float(np.abs(A).sum(axis=1).max())
    g = spectrum.screen_growth(lambda v: A @ v, A.shape[0], rad, detect=0.5)
    assert g.real == pytest.approx(growth, rel=1e-3)


def test_screen_of_a_stable_operator_is_negative():
    A = nonnormal_with_growth(growth=-2.0)
    rad = float(np.abs(A).sum(axis=1).max())
    assert spectrum.screen_growth(lambda v: A @ v, A.shape[0], rad, detect=0.5).real < 0


@needs_numba
def test_simulation_refuses_with_the_screen_on_a_lattice(monkeypatch):
    m = plate_model(31)
    sim = fs.Simulation(m, 0.0)
    # a lattice operator with a growing mode: shift the free block of L by +3 (rate +3 - 1.4)
    import fossph.stability as spc

    calls = []
    orig = spc.screen_growth

    def shifted_screen(matvec, n, rad, detect, **kw):
        calls.append(detect)
        return orig(lambda v: matvec(v) + 3.0 * v, n, rad + 3.0, detect, **kw)

    monkeypatch.setattr(spc, "screen_growth", shifted_screen)
    with pytest.raises(fs.NumericalError, match="growing mode"):
        sim.run([10.0])
    assert calls and calls[0] == pytest.approx(np.log(100.0) / 10.0)
    # the unshifted operator's rightmost eigenvalue from a dense eigen-solve (-1.405 on 31 x 31), shifted by +3
    assert sim.growth_rate(10.0) == pytest.approx(3.0 + dense_eigenvalues(m)[0].real, abs=0.02)


@needs_numba
def test_growing_mode_found_on_graded_particles_with_either_path():
    p = fs.block(21, dim=2, smoothing=1.2, grading=wavy)
    m = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")
    sim = fs.Simulation(m, 0.0)
    g = sim.growth_rate()
    assert g > 5.0
    assert g == pytest.approx(spectrum.growth_rate(m.linear, m.free, radius(m)), rel=1e-3)


def test_dominant_eigenvalue_from_below_on_a_uniformly_dense_spectrum():
    # the hard case for power steps: eigenvalues evenly spaced up to the extreme one
    d = -np.linspace(1.0, 100.0, 500)
    lam = spectrum.dominant_eigenvalue(lambda v: d * v, d.size)
    assert -100.0 <= lam.real <= -99.8 and lam.imag == 0


# --------------------------------------------------------------------------- the stable explicit step
def rod(n=41, k=1.0):
    p = fs.interval(n)
    return fs.HeatModel(p, fs.Material(k=k), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="fo-ssph")


def euler_growth(model, dt):
    """Spectral radius of one explicit Euler step ``I + dt L`` on the free particles (dense)."""
    L = free_part(model).toarray()
    return float(np.max(np.abs(np.linalg.eigvals(np.eye(L.shape[0]) + dt * L))))


def test_stable_euler_step_on_a_1d_lattice_is_two_over_the_largest_eigenvalue():
    model = rod()
    step = spectrum.StableStep.of(model, fs.get_integrator("euler"), 0.0, 1.0)
    lam_max = np.abs(np.linalg.eigvals(free_part(model).toarray())).max()  # a dense eigen-solve
    assert step.dt_limit == pytest.approx(2.0 / lam_max, rel=1e-6)
    # the fact behind it: Euler's amplification I + dt L stays in the unit disc up to that dt, not beyond
    assert euler_growth(model, 0.999 * step.dt_limit) <= 1.0
    assert euler_growth(model, 1.01 * step.dt_limit) > 1.0 + 1e-3
    step.require(step.dt_limit)
    with pytest.raises(fs.StabilityError, match="exceeds the stable limit"):
        step.require(1.01 * step.dt_limit)


def test_stable_step_follows_the_conductivity_like_a_dense_solve_at_the_new_k():
    # k(T) = 1 + 0.5 T: on [0, 1] the step assumes k = 1.5; a run reaching T = 3 sees k = 2.5
    model = rod(k=fs.Conductivity.polynomial(1.0, 0.5))
    step = spectrum.StableStep.of(model, fs.get_integrator("euler"), 0.0, 1.0)
    assert step.k_assumed.tolist() == [1.5] and not step.follow(model, 0.0, 1.0)
    assert step.follow(model, 0.0, 3.0) and step.k_assumed.tolist() == [2.5]
    lam_max = np.abs(np.linalg.eigvals(free_part(rod(k=2.5)).toarray())).max()
    assert step.dt_limit == pytest.approx(2.0 / lam_max, rel=1e-6)


def test_implicit_integrators_have_no_step_limit():
    step = spectrum.StableStep.of(rod(), fs.get_integrator("backward-euler"), 0.0, 1.0)
    assert step.dt_limit == np.inf and step.lam == 0
    step.require(1e6)


# --------------------------------------------------------------------------- the package's names
def test_every_name_of_the_package_is_its_modules():
    from fossph.stability import eigen, step, verdict

    homes = {name: mod for mod in (eigen, step, verdict) for name in vars(mod)
             if not name.startswith("_") and getattr(getattr(mod, name), "__module__", None) == mod.__name__}
    for name in spectrum.__all__:
        assert hasattr(spectrum, name), name
        if name in homes:
            assert getattr(spectrum, name) is getattr(homes[name], name), name


def test_the_screen_calls_the_estimates_by_the_packages_names(monkeypatch):
    # replacing fossph.stability.rightmost_eigenvalues replaces it for growth_rate (and so for GrowthCheck)
    m = plate_model(21)

    def refuse(*args, **kw):
        raise RuntimeError("called through the package")

    monkeypatch.setattr(spectrum, "rightmost_eigenvalues", refuse)
    with pytest.raises(RuntimeError, match="through the package"):
        spectrum.growth_rate(m.linear, m.free, radius(m))
    with pytest.raises(RuntimeError, match="through the package"):
        spectrum.GrowthCheck(m).rate()
