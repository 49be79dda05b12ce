"""3D: the fundamental decaying mode of the unit cube with T = 0 walls."""

import numpy as np

import fossph as fs
from fossph.reference.norms import observed_order


def test_cube_mode_converges_at_second_order():
    sizes = (9, 13, 17, 21)
    errors = []
    for n in sizes:
        p = fs.box(n, smoothing=1.1)
        model = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")
        res = fs.Simulation(model, lambda x: fs.exact.cube_mode(x, 0.0), dt=1e-4).run([0.05])
        errors.append(fs.exact.relative_l2(res.at(0.05), fs.exact.cube_mode(p.x, 0.05)))
    order = observed_order([1 / (n - 1) for n in sizes], errors)
    assert order >= 1.8, (errors, order)
    assert errors[-1] < 0.05


def test_anisotropic_box_with_mixed_walls():
    # k = (1, 2, 0.5); T = sin(pi x) cos(pi y / 2) sin(pi z) with dT/dy = 0 at y = 0 (insulated)
    k = np.array([1.0, 2.0, 0.5])
    rate = np.pi**2 * (k[0] + k[1] / 4 + k[2])

    def exact(x, t):
        return np.sin(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1] / 2) * np.sin(np.pi * x[:, 2]) * np.exp(-rate * t)

    errors = []
    sizes = (9, 13, 17)
    for n in sizes:
        p = fs.box(n, smoothing=1.1)
        bcs = {w: fs.Dirichlet(0.0) for w in p.walls}
        bcs["ymin"] = fs.Flux(0.0)
        model = fs.HeatModel(p, fs.Material(k=k.tolist()), bcs, scheme="fo-ssph")
        res = fs.Simulation(model, lambda x: exact(x, 0.0), dt=5e-5).run([0.03])
        errors.append(fs.exact.relative_l2(res.at(0.03), exact(p.x, 0.03)))
    assert observed_order([1 / (n - 1) for n in sizes], errors) >= 1.8, errors
