import numpy as np
import pytest

import fossph as fs
from fossph.errors import ParticleError

CASES = [
    ("1d uniform", lambda: fs.interval(15, smoothing=1.0)),
    ("1d graded", lambda: fs.interval(15, smoothing=1.0, grading=fs.sine_grading(0.5))),
    ("2d uniform", lambda: fs.rectangle(9, smoothing=1.1)),
    ("2d graded jittered", lambda: fs.rectangle((9, 12), upper=(2.0, 1.0), smoothing=1.3,
                                                grading=[fs.sine_grading(0.4), None], jitter=0.3, seed=3)),
    ("3d uniform", lambda: fs.box(6, smoothing=1.2)),
    ("3d jittered", lambda: fs.box(6, smoothing=1.4, jitter=0.3, seed=1)),
]


@pytest.mark.parametrize("name,make", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("kernel", ["cubic", "quintic", "wendland"])
def test_fossph_gradient_is_exact_for_linear_fields_everywhere(name, make, kernel):
    p = make()
    G = fs.gradient_operator(p, "fo-ssph", kernel)
    rng = np.random.default_rng(0)
    c = rng.standard_normal(p.dim)
    f = 2.5 + p.x @ c
    assert np.abs(G.apply(f) - c).max() < 1e-10
    # divergence of a linear vector field q = B x is trace(B), at every particle
    B = rng.standard_normal((p.dim, p.dim))
    assert np.abs(G.divergence(p.x @ B.T) - np.trace(B)).max() < 1e-10


def test_matrix_and_apply_agree():
    p = fs.rectangle((7, 5), smoothing=1.2, jitter=0.2, seed=2)
    G = fs.gradient_operator(p)
    f = np.sin(p.x[:, 0]) * np.cos(p.x[:, 1])
    M = G.matrix()
    assert M.shape == (2 * p.n, p.n)
    assert np.allclose((M @ f).reshape(2, p.n).T, G.apply(f))
    q = np.column_stack([f, f**2])
    assert np.allclose(G.divergence_matrix() @ q.T.ravel(), G.divergence(q))


def test_sph_gradient_is_not_consistent_at_walls_but_fossph_is():
    p = fs.interval(21, smoothing=1.0)
    f = p.x[:, 0]
    sph = fs.gradient_operator(p, "sph").apply(f)[:, 0]
    assert abs(sph[0] - 0.5) < 1e-12  # truncated kernel: half the slope at the wall
    assert np.allclose(sph[1:-1], 1.0)
    assert np.allclose(fs.gradient_operator(p, "fo-ssph").apply(f)[:, 0], 1.0)


def test_gradient_order_symmetric_stencils_2_truncated_1():
    inner, near_wall = [], []
    for n in (21, 41, 81):
        p = fs.rectangle(n, smoothing=1.1)
        g = fs.gradient_operator(p).apply(np.sin(2 * p.x[:, 0]) * p.x[:, 1] ** 2)
        ex = np.column_stack([2 * np.cos(2 * p.x[:, 0]) * p.x[:, 1] ** 2, 2 * np.sin(2 * p.x[:, 0]) * p.x[:, 1]])
        wall_dist = np.minimum(p.x, 1 - p.x).min(axis=1)
        full = wall_dist > 2.2 * 1.1 / (n - 1)  # the whole support inside the domain
        inner.append(np.abs(g - ex)[full].max())
        near_wall.append(np.abs(g - ex)[~full].max())
    dx = np.log([1 / 20, 1 / 40, 1 / 80])
    assert np.polyfit(dx, np.log(inner), 1)[0] > 1.85
    assert np.polyfit(dx, np.log(near_wall), 1)[0] > 0.9


def test_too_few_neighbours_names_the_particle():
    p = fs.rectangle(6, smoothing=0.45)
    with pytest.raises(ParticleError, match=r"particle 0 at \(0, 0\) has 0 neighbours.*increase the smoothing"):
        fs.gradient_operator(p)


def test_singular_moment_matrix_is_reported():
    # particles on a line in 2D: the moment matrix has no y extent
    x = np.column_stack([np.linspace(0, 1, 8), np.zeros(8)])
    p = fs.Particles(x=x, volume=1 / 7, spacing=1 / 7, h=2 / 7)
    with pytest.raises(ParticleError, match=r"moment matrix of particle \d+ at .* singular or ill-conditioned.*neighbours"):
        fs.gradient_operator(p)


def test_unknown_scheme():
    with pytest.raises(ValueError, match="unknown scheme 'kgc'"):
        fs.gradient_operator(fs.interval(5), "kgc")
