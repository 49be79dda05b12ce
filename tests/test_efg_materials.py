"""EFG with several materials: k per integration cell (interfaces along the cells' edges), the order
measured across an interface (first: the MLS field is smooth across the kink of T), the problem and
the scheme paths agreeing, the Jacobian of per-material k(T), contact refused."""

import numpy as np
import pytest

import fossph as fs
from fossph.boundary import Dirichlet
from fossph.efg import EFGProblem
from fossph.errors import InputError
from fossph.materials import regions_from_boxes, split_interface
from fossph.stepping.implicit import steady_state

XI = 0.5


def order(errors, ns):
    return float(np.log(errors[-2] / errors[-1]) / np.log((ns[-1] - 1) / (ns[-2] - 1)))


def steady_error(model, exact):
    T = model.temperatures(steady_state(model, solver="direct"))
    return float(np.max(np.abs(T - exact(model.particles.x))))


def three_layers(n, ratio):
    p = regions_from_boxes(fs.interval(n), {"a": ([0.0], [0.3]), "b": ([0.3], [0.7])})
    ks = np.array([1.0, ratio, 1.0])
    mats = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=ratio), "c": fs.Material(k=1.0)},
                        regions={"a": "a", "b": "b", "c": "rest"})
    R = np.array([0.3, 0.4, 0.3]) / ks
    q = 1.0 / R.sum()

    def exact(x):
        x = x[:, 0]
        return np.where(x <= 0.3, q * x, np.where(x <= 0.7, q * (R[0] + (x - 0.3) / ratio), 1.0 - q * (1.0 - x)))

    return fs.HeatModel(p, mats, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, scheme="efg"), exact


# measured (n 81 -> 161): order 0.98 / 0.99, max error 2.5e-3 / 6.9e-3 at n = 161 (ratio 10 / 1000)
@pytest.mark.parametrize("ratio, measured, finest", [(10.0, 0.98, 2.5e-3), (1000.0, 0.99, 6.9e-3)])
def test_three_layer_wall_order(ratio, measured, finest):
    ns = (81, 161)
    errors = [steady_error(*three_layers(n, ratio)) for n in ns]
    assert order(errors, ns) >= min(0.8, measured - 0.2)
    assert errors[-1] <= 1.2 * finest


def straight_interface(n, ratio):
    """The manufactured solution of tests/operators/test_smeared_materials.py: T and k dT/dx continuous at x = XI."""
    p = regions_from_boxes(fs.rectangle(n), {"left": ([0.0, 0.0], [XI, 1.0])})
    mats = fs.Materials({"left": fs.Material(k=1.0), "right": fs.Material(k=ratio)},
                        regions={"left": "left", "right": "rest"})

    def psi(y):
        return 1.0 + 0.5 * np.sin(np.pi * y)

    def exact(x, t=0.0):
        s = x[:, 0] - XI
        return 1.0 + 0.5 * x[:, 1] + (s + s * s) * psi(x[:, 1]) / np.where(s < 0.0, 1.0, ratio)

    s, y = p.x[:, 0] - XI, p.x[:, 1]
    source = -(2.0 * psi(y) - (s + s * s) * 0.5 * np.pi ** 2 * np.sin(np.pi * y))
    walls = {w: Dirichlet(exact) for w in ("xmin", "xmax", "ymin", "ymax")}
    return fs.HeatModel(p, mats, walls, source=source, scheme="efg"), exact


# measured (n 21 -> 41): order 0.94 / 0.96, max error 9.2e-3 / 2.3e-2 at n = 41 (0.97 / 0.98 at n 41 -> 81)
@pytest.mark.parametrize("ratio, measured, finest", [(10.0, 0.94, 9.2e-3), (1000.0, 0.96, 2.3e-2)])
def test_straight_interface_order(ratio, measured, finest):
    ns = (21, 41)
    errors = [steady_error(*straight_interface(n, ratio)) for n in ns]
    assert order(errors, ns) >= min(0.8, measured - 0.2)
    assert errors[-1] <= 1.2 * finest


def test_cells_take_the_material_of_their_side_of_the_interface():
    model, _ = straight_interface(9, 10.0)
    P = model.conduction.problem
    centre = P.domain.groups.centre
    np.testing.assert_array_equal(P.cell_material, (centre[:, 0] > XI).astype(int))
    wall_centre = P.wall.groups.centre
    np.testing.assert_array_equal(P.wall_material, (wall_centre[:, 0] > XI).astype(int))
    # the Gauss points of a cell take its material's k
    k = P._k_constant(P.domain.weights.shape)
    np.testing.assert_array_equal(k[..., 0], np.where(centre[:, 0] > XI, 10.0, 1.0)[:, None] + 0 * k[..., 0])


def test_problem_from_the_model_and_the_scheme_agree():
    model, exact = three_layers(41, 10.0)
    T_scheme = model.temperatures(steady_state(model, solver="direct"))
    P = EFGProblem.from_model(model)
    assert P.materials is not None
    np.testing.assert_allclose(P.steady_state(), T_scheme, atol=1e-10)


def test_residual_jacobian_of_per_material_k_of_T():
    p = regions_from_boxes(fs.rectangle(7), {"left": ([0.0, 0.0], [XI, 1.0])})
    mats = fs.Materials({"left": fs.Material(k=fs.material.Conductivity.polynomial(2.0, 0.5, 0.1)),
                         "right": fs.Material(k=fs.material.Conductivity.polynomial(20.0, -3.0))},
                        regions={"left": "left", "right": "rest"})
    walls = {"xmin": Dirichlet(1.0), "xmax": Dirichlet(0.0), "ymin": Dirichlet(0.5), "ymax": Dirichlet(0.5)}
    P = EFGProblem(p, mats.resolve(p), walls)
    assert not P.linear
    a = 0.5 + 0.4 * np.random.default_rng(3).random(p.n)
    _, J = P.residual(0.0, a)
    h = 1e-6
    fd = np.column_stack([(P.residual(0.0, a + h * e, jacobian=False)[0] - P.residual(0.0, a - h * e, jacobian=False)[0])
                          / (2 * h) for e in np.eye(p.n)])
    assert np.max(np.abs(J.toarray() - fd)) <= 1e-6 * np.max(np.abs(fd))


def test_contact_conductance_is_refused():
    p = split_interface(regions_from_boxes(fs.interval(9), {"left": ([0.0], [XI])}), "left|rest")
    mats = fs.Materials({"left": fs.Material(k=1.0), "right": fs.Material(k=5.0)},
                        regions={"left": "left", "right": "rest"}, contact={"left|rest": 10.0})
    with pytest.raises(InputError, match=r"interfaces\.left\|rest: scheme 'efg' has no contact conductance"):
        fs.HeatModel(p, mats, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, scheme="efg")


if __name__ == "__main__":  # the measured orders: PYTHONPATH=src python tests/test_efg_materials.py
    for title, case, ns in (("three-layer wall (1D)", three_layers, (41, 81, 161)),
                            ("straight interface (2D)", straight_interface, (21, 41, 81))):
        cells = []
        for ratio in (10.0, 1000.0):
            e = [steady_error(*case(n, ratio)) for n in ns]
            orders = [order(e[i:i + 2], ns[i:i + 2]) for i in range(len(ns) - 1)]
            cells.append(f"ratio {ratio:g}: {e[-1]:.2e} " + " ".join(f"{o:.2f}" for o in orders))
        print(f"efg, {title}, max error at n = {ns[-1]} and observed orders {ns}: " + " | ".join(cells))
