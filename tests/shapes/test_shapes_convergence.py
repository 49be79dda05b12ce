"""Curved domains against exact solutions: the disc's J0 mode and the cooling sphere's radial series."""

import numpy as np
import pytest
from scipy.special import j0

import fossph as fs
from fossph.reference.norms import observed_order

pytest.importorskip("shapely")
pytest.importorskip("trimesh")
from fossph import shapes  # noqa: E402

K0 = 2.404825557695773  # first zero of J0


def test_disc_j0_mode_decays_at_the_exact_rate_and_converges():
    # T = 0 on the rim of the unit disc (a 512-gon), T0 = J0(k0 r): T = J0(k0 r) exp(-k0^2 t)
    disc = shapes.Polygon(shapes.circle((0, 0), 1.0), names="rim")
    spacings = (0.1, 0.05, 0.025)
    errors = []
    for d in spacings:
        p = shapes.generate(disc, d)
        model = fs.HeatModel(p, fs.Material(k=1.0), {"rim": fs.Dirichlet(0.0)}, scheme="fo-ssph")
        res = fs.Simulation(model, lambda x: j0(K0 * np.linalg.norm(x, axis=1))).run([0.1, 0.3])
        shape = j0(K0 * np.linalg.norm(p.x, axis=1))
        errors.append(np.abs(res.at(0.1) - shape * np.exp(-K0**2 * 0.1)).max() / np.exp(-K0**2 * 0.1))
    order = observed_order(spacings, errors)
    # measured: errors 1.10e-2, 2.64e-3, 6.41e-4 (relative max), order 2.05
    assert order >= 1.5, (errors, order)
    assert errors[-1] < 1.5e-3, errors
    # decay rate from the centre amplitude between t = 0.1 and 0.3 (finest set)
    centre = res.probe([[0.0, 0.0]])[:, 0]
    rate = np.log(centre[0] / centre[1]) / 0.2
    assert abs(rate / K0**2 - 1) < 2e-3, rate


def sphere_series(r, t, terms=300):
    """Unit sphere, T0 = 1, T = 0 on r = 1: ``T = sum 2 (-1)^(n+1) sin(n pi r) / (n pi r) exp(-(n pi)^2 t)``."""
    n = np.arange(1, terms + 1)
    k = n * np.pi
    r = np.maximum(np.asarray(r, dtype=float), 1e-12)[:, None]
    return np.sum(2 * (-1.0) ** (n + 1) * np.sin(k * r) / (k * r) * np.exp(-(k**2) * t), axis=1)


def test_sphere_from_a_closed_surface_cools_as_the_radial_series(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    stl = tmp_path / "sphere.stl"
    trimesh.creation.icosphere(subdivisions=4).export(stl)   # 5120 triangles, radius 1
    surf = shapes.read_surface(stl)
    # three coarse sets (643, 1745, 4693 particles) measure the order in ~5 s; the former finest set
    # d = 0.07 (13 054 particles, 0.0064) took ~50 s of the suite's time alone
    spacings = (0.2, 0.14, 0.1)
    l2, worst, inner = [], [], []
    for d in spacings:
        p = shapes.generate(surf, d)
        model = fs.HeatModel(p, fs.Material(k=1.0), {"surface": fs.Dirichlet(0.0)}, scheme="fo-ssph")
        res = fs.Simulation(model, 1.0, dt=1e-3).run([0.05, 0.1])
        r = np.linalg.norm(p.x, axis=1)
        ex = sphere_series(r, 0.1)
        l2.append(fs.exact.relative_l2(res.at(0.1), ex))
        worst.append(np.abs(res.at(0.1) - ex).max())
        inner.append(np.abs(res.at(0.05) - sphere_series(r, 0.05))[r < 0.8].max())
    # measured: relative L2 at t = 0.1: 0.086, 0.035, 0.015 (order 2.5); max 0.080, 0.038, 0.024;
    # max over r < 0.8 at t = 0.05: 0.071, 0.054, 0.030
    assert observed_order(spacings, l2) >= 1.5, l2
    assert l2[-1] < 0.02 and worst[-1] < 0.03 and inner[-1] < 0.04, (l2, worst, inner)
