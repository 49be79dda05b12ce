"""Fast explicit path (fossph.stepping.compiled): same temperatures as the reference path, safe automatic dt."""

import numpy as np
import pytest
from helpers import StopAfter

import fossph as fs
from fossph.stepping import compiled as fast

needs_numba = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed (pip install 'fossph[fast]')")
BACKENDS = [pytest.param("compiled", marks=needs_numba), "sparse"]


def plate(n=31, **kw):
    return fs.cases.plate(n=n, **kw).model


def mixed_walls(p):
    return {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(3.0, 2.0), "ymin": fs.Flux(0.5), "ymax": fs.Robin(0.7)}


def models():
    """Lattices (stencil classes form), a jittered lattice (none form), 3D, flux walls and a source."""
    p = fs.rectangle(25, smoothing=1.2)
    yield "plate", plate(41)
    yield "mixed", fs.HeatModel(p, fs.Material(k=[1.0, 2.0], rho=2.0, cp=0.5), mixed_walls(p),
                                source=np.linspace(0, 1, p.n), scheme="fo-ssph")
    pj = fs.rectangle(25, smoothing=1.3, jitter=0.1, seed=2)  # stronger jitter has growing modes
    yield "jitter", fs.HeatModel(pj, fs.Material(1.0), mixed_walls(pj), scheme="fo-ssph")
    pb = fs.box(9, smoothing=1.2)
    yield "box", fs.HeatModel(pb, fs.Material(1.0), {w: (fs.Dirichlet(0.0) if w != "zmax" else fs.Flux(1.0))
                                                     for w in pb.walls}, scheme="fo-ssph")


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_rate_equals_model_rate(backend):
    for name, model in models():
        st = fast.LinearStepper(model, backend)
        T = np.random.default_rng(3).standard_normal(model.n)
        model.constrain(0.0, T)
        ref = model.rate(0.0, T)
        assert np.abs(st.rate(T) - ref).max() <= 1e-12 * np.abs(ref).max(), name
        v = np.random.default_rng(4).standard_normal(model.n)
        assert np.abs(st.matvec(v) - model.linear @ v).max() <= 1e-12 * np.abs(model.linear @ v).max(), name


@needs_numba
def test_stencil_split_finds_the_lattice_stencil_and_none_on_jittered_particles():
    st = fast.LinearStepper(plate(41), "compiled")
    assert st.split.stencil_rows >= 0.75 * st.rows.size and st.split.n_classes >= 1
    pj = fs.rectangle(25, smoothing=1.3, jitter=0.1, seed=2)  # stronger jitter has growing modes
    stj = fast.LinearStepper(fs.HeatModel(pj, fs.Material(1.0), mixed_walls(pj), scheme="fo-ssph"), "compiled")
    assert stj.split.n_classes == 0 and stj.split.exc_rows.size == stj.rows.size


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("integrator", ["pc", "euler", "rk4"])
def test_fast_runs_agree_with_reference_path(backend, integrator):
    for name, model in models():
        kw = dict(initial=0.0, integrator=integrator)
        ref_sim = fs.Simulation(model, backend="reference", **kw)
        dt = ref_sim.dt
        times = [37 * dt, 120.5 * dt]
        ref = ref_sim.run(times)
        res = fs.Simulation(model, dt=dt, backend=backend, **kw).run(times)
        assert res.info["backend"] == backend
        scale = np.abs(ref.temperatures).max()
        assert np.abs(res.temperatures - ref.temperatures).max() <= 1e-12 * scale, name
        assert res.steps == ref.steps


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_restart_is_bit_identical_and_step_hooks_do_not_change_results(backend):
    model = plate(21)
    times = [0.01, 0.02, 0.03]
    full = fs.Simulation(model, 0.0, dt=7e-4, backend=backend).run(times)

    stopper = StopAfter(20)
    with pytest.raises(KeyboardInterrupt):
        fs.Simulation(model, 0.0, dt=7e-4, backend=backend).run(times, [stopper])
    resumed = fs.Simulation(model, 0.0, dt=7e-4, backend=backend)
    resumed.restore(stopper.saved)
    res = resumed.run([t for t in times if t > resumed.t])
    assert np.array_equal(res.temperatures[-1], full.temperatures[-1])
    assert resumed.steps == full.steps


def test_fast_path_is_not_used_for_time_dependent_or_nonlinear_data():
    p = fs.interval(21)
    m = fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Dirichlet(lambda x, t: t), "xmax": fs.Dirichlet(1.0)}, scheme="fo-ssph")
    assert "Dirichlet" in fast.fast_path_reason(m)
    res = fs.Simulation(m, 0.0, dt=1e-4).run([0.01])
    assert "backend" not in res.info
    assert fast.fast_path_reason(fs.cases.nonlinear_1d(1.0, 1.0).model) is not None


def test_unknown_backend_is_refused():
    with pytest.raises(fs.InputError, match="backend"):
        fs.Simulation(plate(9), 0.0, backend="gpu")


@pytest.mark.parametrize("integrator", ["pc", "rk4"])
def test_automatic_dt_is_at_the_true_stable_limit(integrator):
    # the true limit from all eigenvalues of the assembled operator (dense), n > 400 so that
    # the runner uses the iterative (ARPACK) estimate
    model = fs.HeatModel(fs.rectangle(23, smoothing=1.1), fs.Material(1.0), mixed_walls(fs.rectangle(23)), scheme="fo-ssph")
    ev = np.linalg.eigvals(model.linear.toarray())
    integ = fs.get_integrator(integrator)
    true = min(integ.stable_dt(complex(lam)) for lam in ev if abs(lam) > 1e-9 * np.abs(ev).max())
    sim = fs.Simulation(model, 0.0, integrator=integrator)
    assert true * (1 - 1e-3) <= sim.dt_limit <= true * (1 + 1e-6)
    with pytest.raises(fs.StabilityError):
        fs.Simulation(model, 0.0, dt=true * 1.001, integrator=integrator)
