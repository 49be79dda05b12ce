"""Fourth-order meshless stencils (issue 16, scattered particles): exactness, data contract,
truncation and solution orders, spectra, refusals."""

import numpy as np
import pytest
import scipy.sparse.linalg as spl

import fossph as fs
from fossph.boundary import BoundarySet
from fossph.errors import InputError, ParticleError
from fossph.material import Material
from fossph.operators.positive import PositiveConduction
from fossph.operators.rbffd import RBFFDLaplacian, exponents, growing_modes

# -- a smooth manufactured field: a product of exp * sin per axis -----------------------------------
C = np.array([0.7, -0.5, 0.4])
OM = np.array([2.1, 1.7, 1.3])
PH = np.array([0.3, 0.5, 0.2])


def _g(t, a, d=0):
    e, s, c = np.exp(C[a] * t), np.sin(OM[a] * t + PH[a]), np.cos(OM[a] * t + PH[a])
    if d == 0:
        return e * s
    if d == 1:
        return e * (C[a] * s + OM[a] * c)
    return e * ((C[a] ** 2 - OM[a] ** 2) * s + 2 * C[a] * OM[a] * c)


def u(x):
    return np.prod([_g(x[:, a], a) for a in range(x.shape[1])], axis=0)


def grad(x):
    dim = x.shape[1]
    return np.stack([np.prod([_g(x[:, b], b, int(b == a)) for b in range(dim)], axis=0) for a in range(dim)], 1)


def lap(x, kh):
    dim = x.shape[1]
    return sum(kh[a] * np.prod([_g(x[:, b], b, 2 if b == a else 0) for b in range(dim)], axis=0) for a in range(dim))


def _walls(p, kind):
    if kind == "dirichlet":
        return {w: fs.Dirichlet(0.0) for w in p.walls}
    if kind == "insulated":
        return {w: fs.Flux(0.0) for w in p.walls}
    cond = fs.Flux(0.0) if kind == "flux" else fs.Robin(b=2.0)
    if kind == "robin-all":
        return {w: cond for w in p.walls}
    return {w: (fs.Dirichlet(0.0) if w == "xmin" else cond) for w in p.walls}


def _normals(b, dim):
    """Wall normals in the group-major order of BoundarySet.coefficients."""
    return np.concatenate([N.reshape(-1, dim) for _, N, _, _ in b.groups]) if b.groups else np.zeros((0, dim))


def _operator(p, kind, kh, **kw):
    b = BoundarySet(p, _walls(p, kind))
    return b, RBFFDLaplacian(p, b, kh, ~b.dirichlet_mask, **kw)


def _steady_error(n, dim, jitter, kind, kh=None, seed=3, **kw):
    """Max error of the steady solution of L Phi = f with the exact Dirichlet values, the exact
    conormal flux (flux walls) or Robin data (q.n = alpha + 2 Phi, alpha from the exact field)."""
    p = fs.block(n, dim=dim, jitter=jitter, seed=seed)
    kh = np.ones(dim) if kh is None else np.asarray(kh, dtype=float)
    b, op = _operator(p, kind, kh, **kw)
    ue, rhs = u(p.x), lap(p.x, kh)
    L = op.matrix()
    if op.wall_w.size:
        r = op.wall_rows
        gs = np.einsum("qd,qd->q", grad(p.x[r]) * kh, _normals(b, dim))  # Khat n . grad u
        beta = np.concatenate([bb.ravel() for _, bb in b.coefficients(0.0)])
        alpha = -gs - beta * ue[r]  # -(Khat n . grad u) = alpha + beta u
        L = op.robin_matrix(beta)
        rhs = rhs + np.bincount(r, weights=op.wall_w * alpha, minlength=p.n)
    f, d = np.flatnonzero(op.free), np.flatnonzero(~op.free)
    L = L.tocsr()
    sol = ue.copy()
    sol[f] = spl.spsolve(L[f][:, f].tocsc(), rhs[f] - L[f][:, d] @ ue[d])
    return float(np.abs(sol - ue).max()), op


def _order(e1, e2, n1, n2):
    return float(np.log(e1 / e2) / np.log((n2 - 1) / (n1 - 1)))


# -- exactness and the data contract -------------------------------------------------------------
@pytest.mark.parametrize("method", ["gfd", "phs"])
@pytest.mark.parametrize("dim,n,jitter", [(1, 15, 0.6), (2, 11, 0.6), (3, 7, 0.4)])
def test_exact_for_quartics_with_flux_walls_and_anisotropy(method, dim, n, jitter):
    """W Phi - rowsum Phi + sum_s w_s (Khat n_s . grad Phi) equals div(Khat grad Phi) for every
    polynomial of degree 4, at interior and (one-sided, Hermite) wall rows alike."""
    if method == "phs" and dim == 3:
        pytest.skip("the PHS path is measured in 1D and 2D (3D: dense (m + npoly)^2 solves)")
    rng = np.random.default_rng(dim)
    p = fs.block(n, dim=dim, jitter=jitter, seed=5)
    kh = np.array([1.0, 4.0, 0.5][:dim])
    ex = exponents(dim, 4)
    coef = rng.standard_normal(ex.shape[0])
    b, op = _operator(p, "insulated", kh, method=method)
    x = p.x - 0.3

    def mono(z, e, da=None):  # monomial, or its derivative along axis da
        out = np.ones(z.shape[0])
        for a in range(dim):
            k = e[a] - (1 if a == da else 0)
            if k < 0:
                return np.zeros(z.shape[0])
            out *= (e[a] if a == da else 1) * z[:, a] ** k
        return out

    def second(z, e, a):
        ee = e.copy()
        if ee[a] < 2:
            return np.zeros(z.shape[0])
        c = ee[a] * (ee[a] - 1)
        ee[a] -= 2
        return c * mono(z, ee)

    P = sum(c * mono(x, e) for c, e in zip(coef, ex))
    G = np.stack([sum(c * mono(x, e, a) for c, e in zip(coef, ex)) for a in range(dim)], axis=1)
    LP = sum(kh[a] * sum(c * second(x, e, a) for c, e in zip(coef, ex)) for a in range(dim))
    r = op.wall_rows
    gs = np.einsum("qd,qd->q", G[r] * kh, _normals(b, dim))
    got = op.apply(P, gs)
    scale = np.abs(LP).max()
    assert np.abs(got - LP).max() <= 1e-7 * scale
    # without the conormal data the wall rows are wrong: the Hermite column carries the flux
    assert np.abs(op.apply(P) - LP)[r].max() > 1e-3 * scale


def test_data_contract_matches_positive():
    p = fs.rectangle(13, jitter=0.6, seed=2)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=3.0, t_inf=0.5), "ymin": fs.Flux(0.0),
             "ymax": fs.Robin(b=2.0)}
    b = BoundarySet(p, walls)
    free = ~b.dirichlet_mask
    op = RBFFDLaplacian(p, b, (1.0, 4.0), free)
    pos = PositiveConduction(p, b, Material(k=1.0).k.for_dim(2), free)
    W = op.W
    assert W.has_sorted_indices and W.shape == (p.n, p.n)
    assert np.all(W.diagonal() == 0.0)
    assert np.all(np.diff(W.indptr)[~free] == 0)  # Dirichlet rows are empty
    assert np.allclose(op.rowsum, np.asarray(W.sum(axis=1)).ravel(), rtol=1e-14, atol=0)
    assert np.array_equal(op.wall_rows, pos._wall_rows) and op.wall_w.shape == pos._wall_w.shape
    L = op.matrix()
    assert np.abs(L @ np.ones(p.n)).max() <= 1e-9 * np.abs(L).max()  # exact for constants
    Phi = np.random.default_rng(0).standard_normal(p.n)
    g = np.random.default_rng(1).standard_normal(op.wall_w.size)
    assert np.allclose(op.apply(Phi, g), L @ Phi + op.wall_matrix() @ g, rtol=1e-12, atol=1e-9)
    st = op.stats
    assert st["rows"] == free.sum() and st["degree"] == 4 and st["stencil"] == 29 and st["method"] == "gfd"
    assert st["hyperviscosity"] == 0.0 and st["hermite_rows"] == np.count_nonzero(np.bincount(op.wall_rows))
    assert 29 <= st["nnz_per_row"] <= st["nnz_max"] <= 37


def test_lattice_stencils_are_symmetric_and_classes_once():
    """Ties at the stencil's edge are kept: on a lattice the interior stencil is the full 29-point
    disc, mirror-symmetric; the PHS path solves it once per class of equal neighbourhoods."""
    p = fs.rectangle(21)
    b, op = _operator(p, "dirichlet", np.ones(2), method="phs")
    i = 10 * 21 + 10
    row = op.W.getrow(i)
    off = np.rint((p.x[row.indices] - p.x[i]) * 20).astype(int)
    w = dict(zip(map(tuple, off), row.data))
    assert len(w) == 28 and all(np.isclose(w[(a, c)], w[(-a, c)]) and np.isclose(w[(a, c)], w[(c, a)])
                                for a, c in w)
    assert op.stats["classes"] <= 60


# -- orders ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("jitter", [0.0, 0.4])
def test_truncation_error_order(jitter):
    """max |L u - div(Khat grad u)| over the rows three spacings inside: order 4 on lattices
    (symmetric stencils), >= 3 on +-0.2 d jitter (degree 4: h^3 in general)."""
    kh = np.array([1.0, 4.0])
    errs = []
    for n in (21, 41):
        p = fs.rectangle(n, jitter=jitter, seed=7)
        b, op = _operator(p, "dirichlet", kh)
        inner = np.all((p.x > 0.15) & (p.x < 0.85), axis=1)
        errs.append(np.abs(op.apply(u(p.x)) - lap(p.x, kh))[inner].max())
    assert _order(*errs, 21, 41) >= (3.8 if jitter == 0.0 else 2.8)


CASES = [  # dim, (n1, n2), jitter, walls, khat
    (1, (41, 81), 0.0, "dirichlet", None),
    (1, (41, 81), 0.0, "flux", None),
    (1, (41, 81), 0.0, "robin", None),
    (1, (41, 81), 0.4, "flux", None),
    (1, (41, 81), 0.4, "robin", None),
    (2, (33, 65), 0.0, "dirichlet", None),
    (2, (33, 65), 0.0, "flux", None),
    (2, (33, 65), 0.4, "dirichlet", None),
    (2, (33, 65), 0.4, "flux", None),
    (2, (33, 65), 0.4, "robin", None),
    (2, (33, 65), 0.4, "dirichlet", (1.0, 4.0)),
    (2, (33, 65), 0.4, "robin", (1.0, 4.0)),
    (3, (15, 19), 0.4, "dirichlet", None),  # 3D is pre-asymptotic below ~15^3 (11 -> 15: 2.7)
    (3, (15, 19), 0.4, "flux", None),
    (3, (15, 19), 0.0, "robin", None),
]


@pytest.mark.parametrize("dim,ns,jitter,kind,kh", CASES)
def test_observed_order_of_steady_solutions(dim, ns, jitter, kind, kh):
    e1, _ = _steady_error(ns[0], dim, jitter, kind, kh)
    e2, op = _steady_error(ns[1], dim, jitter, kind, kh)
    assert _order(e1, e2, *ns) >= 3.8, (e1, e2)
    assert e2 < 1e-4


def test_phs_method_reaches_fourth_order_in_2d():
    e1, _ = _steady_error(33, 2, 0.4, "robin", method="phs")
    e2, op = _steady_error(65, 2, 0.4, "robin", method="phs")
    assert _order(e1, e2, 33, 65) >= 3.8 and op.stats["method"] == "phs"


# -- spectra --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["dirichlet", "insulated", "flux", "robin-all"])
@pytest.mark.parametrize("jitter", [0.0, 0.4, 0.6])
def test_no_growing_mode_on_lattice_and_jittered_sets(kind, jitter):
    p = fs.rectangle(17, jitter=jitter, seed=1)
    b, op = _operator(p, kind, np.ones(2))
    beta = np.concatenate([bb.ravel() for _, bb in b.coefficients(0.0)]) if b.groups else np.zeros(0)
    L = op.robin_matrix(beta) if beta.size else op.matrix()
    A = L.toarray()[np.ix_(op.free, op.free)]
    ev = np.linalg.eigvals(A)
    radius = np.abs(ev).max()
    if kind == "insulated":  # the constant mode: eigenvalue 0, exactly up to rounding
        assert np.abs(ev).min() <= 1e-9 * radius
        ev = np.delete(ev, np.argmin(np.abs(ev)))
    assert ev.real.max() < -1e-3 * radius / 17**2  # strictly decaying, independent dense solve
    assert growing_modes(L, op.free) <= 1e-9 * radius


def test_hyperviscosity_is_reported_keeps_constants_and_order():
    e1, _ = _steady_error(33, 2, 0.4, "robin", hyperviscosity=0.05)
    e2, op = _steady_error(65, 2, 0.4, "robin", hyperviscosity=0.05)
    assert op.stats["hyperviscosity"] == 0.05 and op.stats["hyper_order"] == 2
    assert np.abs(op.matrix() @ np.ones(op.n)).max() <= 1e-9 * np.abs(op.matrix()).max()
    assert _order(e1, e2, 33, 65) >= 3.8
    # it damps: the grid-scale end of the spectrum moves left
    p = fs.rectangle(13, jitter=0.6, seed=1)
    _, plain = _operator(p, "dirichlet", np.ones(2))
    _, damped = _operator(p, "dirichlet", np.ones(2), hyperviscosity=0.5)
    f = plain.free
    ev0 = np.linalg.eigvals(plain.matrix().toarray()[np.ix_(f, f)]).real
    ev1 = np.linalg.eigvals(damped.matrix().toarray()[np.ix_(f, f)]).real
    assert ev1.min() < ev0.min() and ev1.max() < 0


# -- refusals -------------------------------------------------------------------------------------
def test_refusals():
    x = np.column_stack([np.linspace(0, 1, 40), np.zeros(40)])
    line = fs.Particles(x, volume=1.0, spacing=1 / 39, h=1 / 39)
    with pytest.raises(ParticleError, match="do not determine a degree-4 fit"):
        RBFFDLaplacian(line, BoundarySet(line, {}), 1.0)
    p = fs.rectangle(9)
    b = BoundarySet(p, _walls(p, "dirichlet"))
    with pytest.raises(InputError, match="method"):
        RBFFDLaplacian(p, b, 1.0, method="fem")
    with pytest.raises(InputError, match="khat"):
        RBFFDLaplacian(p, b, (1.0, -1.0))
    with pytest.raises(ParticleError, match="fewer than"):
        RBFFDLaplacian(fs.rectangle(4), BoundarySet(fs.rectangle(4), {w: fs.Dirichlet(0.0) for w in p.walls}), 1.0)
