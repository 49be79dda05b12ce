"""Several materials in the smeared schemes (fo-ssph, sph, cspm, fpm, msph, brookshaw): the harmonic-mean
pair conductivity of Cleary & Monaghan against exact piecewise solutions, with the measured orders
(first order: the known result for smeared interfaces), the operator's linear part, its Jacobian
and what is refused."""

import numpy as np
import pytest

import fossph as fs
from fossph.boundary import Convection, Dirichlet
from fossph.errors import InputError
from fossph.materials import harmonic_mean, regions_from_boxes, split_interface
from fossph.stepping.implicit import steady_state

SMEARED = ("fo-ssph", "sph", "cspm", "fpm", "msph", "brookshaw")
XI = 0.5  # the straight interface x = XI of the 2D manufactured solution


def order(errors, spacings):
    """The observed order of the last refinement."""
    return float(np.log(errors[-2] / errors[-1]) / np.log(spacings[-2] / spacings[-1]))


# -- the three-layer wall (1D, steady, Dirichlet ends: piecewise linear) ---------------------------------------
def layered_wall(n, ks):
    p = regions_from_boxes(fs.interval(n), {"a": ([0.0], [0.3]), "b": ([0.3], [0.7])})
    mats = fs.Materials({f"m{i}": fs.Material(k=k) for i, k in enumerate(ks)},
                        regions={"m0": "a", "m1": "b", "m2": "rest"})
    widths = np.array([0.3, 0.4, 0.3])
    R = widths / np.asarray(ks)
    q = 1.0 / R.sum()
    x = p.x[:, 0]
    exact = np.where(x <= 0.3, q * x / ks[0],
                     np.where(x <= 0.7, q * (R[0] + (x - 0.3) / ks[1]), 1.0 - q * (1.0 - x) / ks[2]))
    return p, mats, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, exact


def wall_error(scheme, n, ratio):
    p, mats, walls, exact = layered_wall(n, (1.0, ratio, 1.0))
    model = fs.HeatModel(p, mats, walls, scheme=scheme)
    T = model.temperatures(steady_state(model, solver="direct"))
    return float(np.max(np.abs(T - exact)))


# measured order (n 81 -> 161) and max error at n = 161 (ratio 10, 1000)
WALL = {"fo-ssph": (1.00, 2.2e-3, 2.6e-3), "sph": (0.95, 9.5e-3, 1.0e-2), "cspm": (1.00, 2.2e-3, 2.6e-3),
        "fpm": (1.00, 2.2e-3, 2.6e-3), "msph": (1.00, 2.2e-3, 2.6e-3), "brookshaw": (1.00, 2.2e-3, 2.6e-3)}


@pytest.mark.parametrize("ratio", [10.0, 1000.0])
@pytest.mark.parametrize("scheme", SMEARED)
def test_three_layer_wall_converges_at_first_order(scheme, ratio):
    ns = (81, 161)
    errors = [wall_error(scheme, n, ratio) for n in ns]
    measured, e10, e1000 = WALL[scheme]
    assert order(errors, [1.0 / (n - 1) for n in ns]) >= min(0.8, measured - 0.2)
    assert errors[-1] <= 1.2 * (e10 if ratio == 10.0 else e1000)


# -- a straight interface in 2D: a manufactured solution ------------------------------------------------------
def manufactured(ratio):
    """``T = 1 + y/2 + ((x - XI) + (x - XI)^2) psi(y) / k(x)``, k = 1 left of XI and ``ratio`` right: T and
    the normal flux ``k dT/dx = (1 + 2 (x - XI)) psi`` continuous, the tangential flux ``k dT/dy`` not; the
    source ``-div(k grad T)`` does not depend on k."""
    def psi(y):
        return 1.0 + 0.5 * np.sin(np.pi * y)

    def exact(x, t=0.0):
        s = x[:, 0] - XI
        return 1.0 + 0.5 * x[:, 1] + (s + s * s) * psi(x[:, 1]) / np.where(s < 0.0, 1.0, ratio)

    def source(x):
        s, y = x[:, 0] - XI, x[:, 1]
        return -(2.0 * psi(y) - (s + s * s) * 0.5 * np.pi ** 2 * np.sin(np.pi * y))

    return exact, source


def interface_model(n, ratio, scheme, **kw):
    p = regions_from_boxes(fs.rectangle(n), {"left": ([0.0, 0.0], [XI, 1.0])})
    mats = fs.Materials({"left": fs.Material(k=1.0), "right": fs.Material(k=ratio)},
                        regions={"left": "left", "right": "rest"})
    exact, source = manufactured(ratio)
    walls = {w: Dirichlet(exact) for w in ("xmin", "xmax", "ymin", "ymax")}
    return fs.HeatModel(p, mats, walls, source=source(p.x), scheme=scheme, **kw), exact


def interface_error(scheme, n, ratio):
    model, exact = interface_model(n, ratio, scheme)
    T = model.temperatures(steady_state(model, solver="direct"))
    return float(np.max(np.abs(T - exact(model.particles.x))))


# measured order (n 41 -> 81) and max error at n = 81, ratio 10 and 1000
INTERFACE = {"fo-ssph": ((1.00, 4.2e-3), (1.00, 3.4e-2)), "sph": ((1.04, 1.5e-2), (0.83, 1.08)),
             "cspm": ((1.00, 4.2e-3), (1.00, 5.9e-2)), "fpm": ((0.99, 4.2e-3), (1.00, 5.2e-2)),
             "msph": ((1.01, 4.2e-3), (1.02, 4.7e-3)), "brookshaw": ((1.04, 4.1e-3), (1.02, 4.7e-3))}


@pytest.mark.parametrize("ratio", [10.0, 1000.0])
@pytest.mark.parametrize("scheme", SMEARED)
def test_straight_interface_manufactured_solution_order(scheme, ratio):
    ns = (41, 81)
    errors = [interface_error(scheme, n, ratio) for n in ns]
    measured, finest = INTERFACE[scheme][0 if ratio == 10.0 else 1]
    assert order(errors, [1.0 / (n - 1) for n in ns]) >= min(0.8, measured - 0.2)
    assert errors[-1] <= 1.2 * finest


# -- the operator ---------------------------------------------------------------------------------------------
def two_materials(n=9, k=(2.0, 30.0), dim=2):
    p = fs.rectangle(n) if dim == 2 else fs.interval(n)
    lo, hi = ([0.0, 0.0], [0.5, 1.0]) if dim == 2 else ([0.0], [0.5])
    p = regions_from_boxes(p, {"left": (lo, hi)})
    mats = fs.Materials({"left": fs.Material(k=k[0]), "right": fs.Material(k=k[1])},
                        regions={"left": "left", "right": "rest"})
    return p, mats


@pytest.mark.parametrize("scheme", SMEARED)
def test_interface_particles_take_the_harmonic_mean_of_their_two_sides(scheme):
    p, mats = two_materials()
    model = fs.HeatModel(p, mats, {w: Dirichlet(0.0) for w in p.walls}, scheme=scheme)
    pair = model.conduction.pair
    face = p.interfaces["left|rest"]
    keff = pair.effective(model.k.constant)
    np.testing.assert_allclose(keff[face.index], harmonic_mean(2.0, 30.0))
    rest = np.setdiff1d(np.arange(p.n), face.index)
    np.testing.assert_array_equal(keff[rest], model.k.constant[rest])


@pytest.mark.parametrize("scheme", SMEARED)
def test_one_conductivity_in_two_materials_is_the_plain_operator(scheme):
    p, mats = two_materials(k=(3.0, 3.0))
    walls = {w: Dirichlet(0.0) for w in p.walls}
    several = fs.HeatModel(p, mats, walls, scheme=scheme)
    one = fs.HeatModel(p, fs.Material(k=3.0), walls, scheme=scheme)
    assert several.conduction.pair is not None and getattr(one.conduction, "pair", None) is None
    A = several.conduction.matrix(several.k.constant).toarray()
    B = one.conduction.matrix(np.array([3.0, 3.0])).toarray()
    assert np.max(np.abs(A - B)) <= 1e-12 * np.max(np.abs(B))


@pytest.mark.parametrize("scheme", ["fo-ssph", "sph", "cspm", "fpm"])
def test_two_pass_linear_part_and_flux_walls(scheme):
    # apply(T) = L T + apply(0) with a convective wall, per-particle k
    p, mats = two_materials(11)
    walls = {"xmin": Dirichlet(1.0), "xmax": Convection(5.0, 0.2), "ymin": Dirichlet(0.0), "ymax": Dirichlet(0.5)}
    model = fs.HeatModel(p, mats, walls, scheme=scheme)
    op, k = model.conduction, model.k.constant
    T = np.random.default_rng(1).random(p.n)
    np.testing.assert_allclose(op.apply(T, k), op.matrix(k) @ T + op.apply(np.zeros(p.n), k), atol=1e-9 * 30.0 * p.n)


def nonlinear_materials(p):
    # k(T) per material, different in each
    return fs.Materials({"left": fs.Material(k=fs.material.Conductivity.polynomial(2.0, 0.5, 0.1)),
                         "right": fs.Material(k=fs.material.Conductivity.polynomial(20.0, -3.0))},
                        regions={"left": "left", "right": "rest"})


@pytest.mark.parametrize("scheme", SMEARED)
def test_jacobian_of_per_material_k_of_T_is_exact(scheme):
    p, _ = two_materials(7)
    walls = ({"xmin": Dirichlet(1.0), "xmax": Convection(4.0, 0.0), "ymin": Dirichlet(0.5), "ymax": Dirichlet(0.0)}
             if scheme not in ("msph", "brookshaw") else {w: Dirichlet(0.5) for w in p.walls})
    model = fs.HeatModel(p, nonlinear_materials(p), walls, scheme=scheme)
    T = 0.5 + 0.4 * np.random.default_rng(2).random(p.n)
    J = model.jacobian(0.0, T).toarray()
    h = 1e-6
    fd = np.column_stack([(model.generic_rate(0.0, T + h * e) - model.generic_rate(0.0, T - h * e)) / (2 * h)
                          for e in np.eye(p.n)])
    assert np.max(np.abs(J - fd)) <= 1e-6 * np.max(np.abs(fd))


def kirchhoff_wall(n, scheme):
    """k = 1 + T in the outer layers, 10 in the middle (Kirchhoff u = T + T^2/2 outside): the steady wall by
    Newton, and its exact field from the heat flux q through the three layers in series."""
    from scipy.optimize import brentq

    p, _, walls, _ = layered_wall(n, (1.0, 1.0, 1.0))
    ka = fs.material.Conductivity.polynomial(1.0, 1.0)
    mats = fs.Materials({"a": fs.Material(k=ka), "b": fs.Material(k=10.0), "c": fs.Material(k=ka)},
                        regions={"a": "a", "b": "b", "c": "rest"})
    model = fs.HeatModel(p, mats, walls, scheme=scheme)
    T = steady_state(model)

    def temperature(u):  # the inverse of u = T + T^2 / 2
        return np.sqrt(1.0 + 2.0 * u) - 1.0

    # u(T1) = 0.3 q, T2 = T1 + 0.4 q / 10, u(1) - u(T2) = 0.3 q
    q = brentq(lambda q: 1.5 - 0.5 * (temperature(0.3 * q) + 0.04 * q) ** 2 - temperature(0.3 * q) - 0.04 * q
               - 0.3 * q, 0.1, 10.0)
    T1 = temperature(0.3 * q)
    x = p.x[:, 0]
    outer = temperature(np.where(x <= 0.3, q * x, 1.5 - q * (1.0 - np.maximum(x, 0.7))))
    exact = np.where((x <= 0.3) | (x >= 0.7), outer, T1 + q * (x - 0.3) / 10.0)
    return float(np.max(np.abs(T - exact)))


@pytest.mark.parametrize("scheme", SMEARED)
def test_three_layer_wall_with_k_of_T_by_newton_converges_at_first_order(scheme):
    # measured (n 41 -> 81): order 0.98 (sph 0.86), max error 3.8e-3 (sph 2.6e-2) at n = 81
    ns = (41, 81)
    errors = [kirchhoff_wall(n, scheme) for n in ns]
    measured, finest = (0.86, 2.6e-2) if scheme == "sph" else (0.98, 3.8e-3)
    assert order(errors, [1.0 / (n - 1) for n in ns]) >= min(0.8, measured - 0.2)
    assert errors[-1] <= 1.2 * finest


def test_contact_conductance_is_refused_naming_the_schemes_with_one():
    p, _ = two_materials(9, dim=1)
    p = split_interface(p, "left|rest")
    mats = fs.Materials({"left": fs.Material(k=1.0), "right": fs.Material(k=5.0)},
                        regions={"left": "left", "right": "rest"}, contact={"left|rest": 10.0})
    for scheme in SMEARED:
        with pytest.raises(InputError, match=rf"interfaces\.left\|rest: scheme '{scheme}' has no contact conductance"):
            fs.HeatModel(p, mats, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, scheme=scheme)


if __name__ == "__main__":  # the table of measured orders: PYTHONPATH=src python tests/operators/test_smeared_materials.py
    for title, error, ns in (("three-layer wall (1D)", wall_error, (41, 81, 161)),
                             ("straight interface (2D)", interface_error, (21, 41, 81))):
        print(f"{title}: max error at n = {ns[-1]} and observed orders {ns}")
        for scheme in SMEARED:
            cells = []
            for ratio in (10.0, 1000.0):
                e = [error(scheme, n, ratio) for n in ns]
                orders = [order(e[i:i + 2], [1.0 / (n - 1) for n in ns[i:i + 2]]) for i in range(len(ns) - 1)]
                cells.append(f"ratio {ratio:g}: {e[-1]:.2e} " + " ".join(f"{o:.2f}" for o in orders))
            print(f"  {scheme:10s} " + " | ".join(cells))
