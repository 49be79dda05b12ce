"""Compiled assembly (fossph.operators.assembly): the same neighbours, gradients and composed rate as the
reference path, and the cheap dominant-eigenvalue estimate used above ARPACK_MAX particles."""

import numpy as np
import pytest
import scipy.sparse as sp

import fossph as fs
import fossph.model as fm
from fossph.kernels import get_kernel
from fossph.neighbors import find_pairs
from fossph.operators import assembly, gradient_operator
from fossph.stability import dominant_eigenvalue

pytestmark = pytest.mark.skipif(not assembly.HAVE_NUMBA, reason="numba not installed (pip install 'fossph[fast]')")


def wavy(s):
    return s + 0.3 / (2 * np.pi) * np.sin(2 * np.pi * s)


def particle_sets():
    yield "1d", fs.block(41, dim=1, smoothing=1.2)
    yield "2d-ties", fs.block(21, dim=2, smoothing=1.0)  # neighbours at exactly r = 2h
    yield "2d-jitter", fs.block(23, dim=2, smoothing=1.3, jitter=0.2, seed=4)
    yield "2d-graded", fs.block(19, dim=2, smoothing=1.2, grading=wavy)  # variable h
    yield "3d", fs.block(8, dim=3, smoothing=1.2)
    yield "rect", fs.block((30, 7), dim=2, lower=(0.0, 0.0), upper=(10.0, 0.5), smoothing=1.1)


SETS = dict(particle_sets())


def reference(monkeypatch, build):
    """``build()`` with the compiled assembly switched off."""
    with monkeypatch.context() as m:
        m.setattr(assembly, "HAVE_NUMBA", False)
        return build()


def rel(A, B):
    return abs(A - B).max() / abs(B).max()


@pytest.mark.parametrize("name", SETS)
def test_neighbours_match_kdtree(name):
    p = SETS[name]
    k = get_kernel("cubic", p.dim)
    indptr, indices = assembly.neighbour_csr(p, k.support)
    pairs = find_pairs(p, k.support)
    assert np.array_equal(np.repeat(np.arange(p.n), np.diff(indptr)), pairs.i)
    assert np.array_equal(indices, pairs.j)


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("scheme", ["fo-ssph", "sph"])
@pytest.mark.parametrize("kernel", ["cubic", "quintic", "wendland"])
def test_gradient_matches_reference(name, scheme, kernel):
    p = SETS[name]
    a = gradient_operator(p, scheme, kernel, compiled=False)
    b = gradient_operator(p, scheme, kernel, compiled=True)
    assert b.compiled and not a.compiled
    A, B = a.matrix(), b.matrix()
    assert A.shape == B.shape
    assert rel(B, A) < 1e-12  # (entries at the edge of the support may be exact zeros on one side only)
    assert np.array_equal(a.counts, b.counts)
    f = np.sin(3 * p.x).sum(axis=1)
    assert np.allclose(b.apply(f), a.apply(f), rtol=0, atol=1e-12 * np.abs(a.apply(f)).max())
    q = np.cos(p.x)
    assert np.allclose(b.divergence(q), a.divergence(q), rtol=0, atol=1e-12 * np.abs(a.divergence(q)).max())


def test_fo_ssph_exact_for_linear_fields():
    p = SETS["2d-jitter"]
    g = gradient_operator(p, "fo-ssph", compiled=True)
    f = 2.0 * p.x[:, 0] - 3.0 * p.x[:, 1] + 1.0
    assert np.allclose(g.apply(f), [2.0, -3.0], atol=1e-10)


def models():
    p = fs.block(31, dim=2, smoothing=1.1)
    plate = {w: fs.Dirichlet(100.0) for w in p.walls}
    plate["ymax"] = fs.Dirichlet(500.0)
    yield "plate", p, plate, fs.Material(k=10.0, rho=1.0, cp=10.0)
    pj = fs.block(25, dim=2, smoothing=1.3, jitter=0.1, seed=2)
    mixed = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(3.0, 2.0), "ymin": fs.Flux(0.5), "ymax": fs.Robin(0.7)}
    yield "mixed-anisotropic", pj, mixed, fs.Material(k=[1.0, 2.0], rho=2.0, cp=0.5)
    pb = fs.block(7, dim=3, smoothing=1.2)
    box = {w: fs.Dirichlet(0.0) for w in pb.walls}
    box["zmax"] = fs.Flux(2.0)
    yield "box", pb, box, fs.Material(k=1.0, rho=np.linspace(1, 2, pb.n), cp=1.0)


MODELS = {m[0]: m[1:] for m in models()}


@pytest.mark.parametrize("name", MODELS)
def test_model_matches_reference(monkeypatch, name):
    p, walls, mat = MODELS[name]
    fast = fs.HeatModel(p, mat, walls, scheme="fo-ssph")
    ref = reference(monkeypatch, lambda: fs.HeatModel(p, mat, walls, scheme="fo-ssph"))
    assert fast.gradient.compiled and not ref.gradient.compiled
    assert abs(fast.linear.nnz - ref.linear.nnz) <= 1e-3 * ref.linear.nnz
    assert rel(fast.linear, ref.linear) < 1e-12
    T = np.random.default_rng(1).standard_normal(p.n)
    for t in (0.0, 0.3):
        r0, r1 = ref.generic_rate(t, T), fast.generic_rate(t, T)
        assert abs(r1 - r0).max() <= 1e-12 * abs(r0).max()
    s0 = fs.Simulation(ref, 0.0, dt=None)
    s1 = fs.Simulation(fast, 0.0, dt=None)
    assert s1.dt == pytest.approx(s0.dt, rel=1e-9)
    s0.run([50 * s0.dt])
    s1.run([50 * s0.dt])
    assert abs(s1.T - s0.T).max() <= 1e-12 * abs(s0.T).max()


def test_released_gradient_is_rebuilt_identically(monkeypatch):
    p, walls, mat = MODELS["plate"]
    keep = fs.HeatModel(p, mat, walls, scheme="fo-ssph")
    monkeypatch.setattr(fm, "RELEASE_GRADIENT_ABOVE", 0)
    lean = fs.HeatModel(p, mat, walls, scheme="fo-ssph")
    assert lean.gradient._stacked is None and keep.gradient._stacked is not None
    T = np.linspace(0, 1, p.n)
    assert np.array_equal(lean.flux(0.0, T), keep.flux(0.0, T))  # rebuilt on use, same bits
    assert (lean.gradient.matrix() != keep.gradient.matrix()).nnz == 0


def test_reference_path_keeps_its_gradient(monkeypatch):
    p, walls, mat = MODELS["plate"]
    monkeypatch.setattr(fm, "RELEASE_GRADIENT_ABOVE", 0)
    ref = reference(monkeypatch, lambda: fs.HeatModel(p, mat, walls, scheme="fo-ssph"))
    assert not ref.gradient.release() and ref.gradient._stacked is not None


@pytest.mark.parametrize("name", MODELS)
def test_dominant_eigenvalue_matches_arpack(monkeypatch, name):
    p, walls, mat = MODELS[name]
    model = fs.HeatModel(p, mat, walls, scheme="fo-ssph")
    ref = model.jacobian_radius(model.k.values(np.zeros(1))[0])
    monkeypatch.setattr(fm, "ARPACK_MAX", 0)
    est = model.jacobian_radius(model.k.values(np.zeros(1))[0])
    assert abs(abs(est) / abs(ref) - 1) < 1e-3
    assert abs(est.imag) <= 1e-3 * abs(ref)


def test_dominant_eigenvalue_of_a_complex_pair():
    # block diagonal: a rotation-scaling block with eigenvalues -3 +- 4i (modulus 5) and a
    # real spectrum in [-4.5, -0.1]; a random orthogonal similarity hides the structure
    rng = np.random.default_rng(0)
    n = 60
    A = np.diag(-np.linspace(0.1, 4.5, n))
    A[:2, :2] = [[-3.0, 4.0], [-4.0, -3.0]]
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    M = Q @ A @ Q.T
    lam = dominant_eigenvalue(lambda v: M @ v, n)
    assert abs(lam.real + 3.0) < 1e-6 and abs(abs(lam.imag) - 4.0) < 1e-6


def test_dominant_eigenvalue_of_zero_operator():
    assert dominant_eigenvalue(lambda v: np.zeros_like(v), 10) == 0


def test_compiled_assembly_refuses_given_pairs():
    p = SETS["1d"]
    with pytest.raises(fs.InputError, match="compiled assembly"):
        gradient_operator(p, "fo-ssph", pairs=find_pairs(p, 2.0), compiled=True)
    with pytest.raises(fs.InputError, match="compiled assembly"):
        gradient_operator(p, "cspm", compiled=True)


def test_divergence_product_matches_scipy():
    p = SETS["2d-jitter"]
    G = gradient_operator(p, "fo-ssph", compiled=True).matrix()
    n = p.n
    k = np.array([1.5, 0.5])
    c = np.where(np.arange(n) % 7 == 0, 0.0, 2.0)
    L = assembly.divergence_product(G, G, k, c)
    side = sp.hstack([G[:n], G[n:]], format="csr")
    ref = sp.diags(c) @ (side @ (sp.diags(np.repeat(k, n)) @ G))
    ref.eliminate_zeros()
    assert rel(L, ref) < 1e-13 and L.nnz == ref.nnz  # same inputs: the same pattern
    assert L[np.flatnonzero(c == 0)].nnz == 0


@pytest.mark.parametrize("name", ["1d", "2d-jitter", "3d"])
@pytest.mark.parametrize("kernel", ["cubic", "quintic", "wendland"])
@pytest.mark.parametrize("derivative", [False, True])
def test_compiled_kernel_values_match_the_kernel_objects(monkeypatch, name, kernel, derivative):
    p = SETS[name]
    k = get_kernel(kernel, p.dim)
    indptr, indices = assembly.neighbour_csr(p, k.support)
    fused = assembly.pair_kernel_values(p, k, indptr, indices, derivative)
    monkeypatch.setattr(assembly, "_BUILTIN", {})  # force the numpy path of the kernel object
    numpy_path = assembly.pair_kernel_values(p, k, indptr, indices, derivative)
    assert np.abs(fused - numpy_path).max() <= 1e-14 * np.abs(numpy_path).max()


@pytest.mark.parametrize("kernel", ["cubic", "quintic", "wendland"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compiled_shape_functions_are_the_kernel_formulas(kernel, dim):
    """numba compiles the shape functions of fossph.kernels themselves: the same values, to the
    rounding of the integer powers (products in numba, pow in numpy) and of the sums."""
    from fossph.operators import _numba_assembly as K

    cls = fs.kernels.KERNELS[kernel]
    q = np.concatenate([np.linspace(0.0, cls.support + 0.5, 2001), [1.0, 2.0, 3.0]])
    fused = np.array([K._shape(assembly._BUILTIN[cls], dim, v) for v in q])
    for got, want in zip(fused.T, (cls.f(q, dim), cls.df(q, dim)), strict=True):
        assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()
        assert np.array_equal(got[q >= cls.support], want[q >= cls.support])  # exact zeros


def test_custom_kernel_goes_through_its_own_methods():
    class Flat(fs.kernels.CubicSpline):  # a subclass is not a built-in: its own W is used
        def W(self, r, h):
            return np.where(np.asarray(r) / np.asarray(h) < self.support, 1.0, 0.0)

    p = SETS["2d-jitter"]
    k = Flat(2)
    indptr, indices = assembly.neighbour_csr(p, k.support)
    assert np.all(assembly.pair_kernel_values(p, k, indptr, indices) == 1.0)
