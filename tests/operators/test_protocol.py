"""The conduction-operator protocol and the scheme registry (fossph.operators.protocol / .registry).

A scheme written here, outside the package -- the three-point Laplacian on a uniform 1D lattice,
Dirichlet walls only -- is registered with one call and then runs through ``HeatModel``,
``Simulation`` and a case file like the built-in ones; what its capabilities exclude is refused in
one line naming the scheme and the field.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from helpers import rod_case

import fossph as fs
from fossph.app.case import CaseFile
from fossph.app.stencils import stencil_lines
from fossph.errors import InputError
from fossph.operators import Capabilities, ConductionOperator, Option, SchemeSpec, get_scheme, scheme_names
from fossph.operators.output import GradientOutput, scale_rows
from fossph.operators.registry import register_scheme, unregister_scheme
from fossph.reference import exact


class ThreePoint(GradientOutput, ConductionOperator):
    """``k (T_{i-1} - 2 T_i + T_{i+1}) / d^2`` on a uniform 1D lattice; rows of held particles are zero."""

    name = "three-point"

    def __init__(self, particles, boundaries, conductivity, free, kernel="cubic", weight=1.0):
        self._output(particles, boundaries, kernel)
        self.n, self.dim = particles.n, particles.dim
        self.free = np.asarray(free, dtype=bool)
        order = np.argsort(particles.x[:, 0])
        d = float(particles.spacing[0])
        mid = order[1:-1]
        rows = np.repeat(mid, 3)
        cols = np.stack([order[:-2], mid, order[2:]], axis=1).ravel()
        vals = weight * np.tile([1.0, -2.0, 1.0], mid.size) / d**2
        keep = self.free[rows]
        self._L1 = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(self.n, self.n))
        self.stats = {"rows": int(np.count_nonzero(self.free))}

    @staticmethod
    def _k(k) -> float:
        return float(np.ravel(np.asarray(k, dtype=float))[0])

    def matrix(self, k, t=0.0, rowscale=None):
        return scale_rows(sp.csr_matrix(self._L1 * self._k(k)), rowscale)

    def apply(self, T, k, t=0.0, homogeneous=False):
        return self._k(k) * (self._L1 @ T)

    def jacobian(self, T, k, kp, t=0.0):
        return self.matrix(k)

    def describe(self):
        return [f"three-point: {self.stats['rows']} rows"]


class Shifted(ThreePoint):
    """The same scheme on the unknowns ``u = T - 1``, its Dirichlet walls declared weak: the hooks
    ``project`` / ``temperatures`` carry the state, no particle is held."""

    name = "three-point-shifted"

    def temperatures(self, state):
        return state + 1.0

    def project(self, T0):
        return T0 - 1.0


def _factory(cls):
    def factory(particles, boundaries, conductivity, free, kernel, options):
        return cls(particles, boundaries, conductivity, free, kernel, **options)
    return factory


CAPS = Capabilities(walls=frozenset({"dirichlet"}), nonlinear_k=False, anisotropic=False, kernel_support=False,
                    min_neighbours=lambda d: 2)


@pytest.fixture
def three_point():
    spec = register_scheme(SchemeSpec(
        "three-point", _factory(ThreePoint), "the three-point Laplacian on a uniform 1D lattice", CAPS,
        options=(Option("weight", float, 1.0, "a factor on the stencil (a test option)", positive=True),)))
    shifted = register_scheme(SchemeSpec(
        "three-point-shifted", _factory(Shifted), "the three-point Laplacian on T - 1, weak walls",
        Capabilities(walls=frozenset({"dirichlet"}), nonlinear_k=False, weak_dirichlet=True)))
    yield spec
    unregister_scheme(shifted.name)
    unregister_scheme(spec.name)


def case1(n, scheme="three-point", **kw):
    p = fs.interval(n)
    return fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                        scheme=scheme, **kw)


def test_a_registered_scheme_runs_through_heatmodel_and_simulation_at_second_order(three_point):
    assert "three-point" in scheme_names() and get_scheme("three-point") is three_point
    errors = []
    for n in (21, 41):
        model = case1(n)
        assert isinstance(model.conduction, ThreePoint) and model.linear is not None
        T = np.random.default_rng(0).standard_normal(n)
        assert np.abs(model.rate(0.0, T) - model.generic_rate(0.0, T)).max() <= 1e-9 * np.abs(model.rate(0.0, T)).max()
        res = fs.Simulation(model, initial=0.0).run([0.1])  # dt from the protocol's jacobian_radius
        x = model.particles.x[:, 0]
        errors.append(np.abs(res.at(0.1) - exact.linear_1d(x, 0.1)).max())
    order = np.log2(errors[0] / errors[1])
    assert errors[1] < 2e-4 and order > 1.9, (errors, order)  # measured 5.3e-5 / 1.3e-5: order 2.0


def test_capabilities_are_enforced_in_one_line_naming_the_scheme_and_the_field(three_point):
    p = fs.interval(11)
    with pytest.raises(InputError, match=r"^boundary\.xmax: scheme 'three-point' supports Dirichlet walls only; "
                                         r"wall 'xmax' is flux \(schemes with flux walls: fo-ssph, .*positive"):
        fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Flux(1.0)}, scheme="three-point")
    with pytest.raises(InputError, match="boundary.xmin: scheme 'three-point' supports Dirichlet walls only; "
                                         "wall 'xmin' is convective"):
        fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Convection(1.0, 0.0), "xmax": fs.Dirichlet(1.0)},
                     scheme="three-point")
    with pytest.raises(InputError, match="^material.k: scheme 'three-point' needs a conductivity that does not "
                                         "depend on T$"):
        fs.HeatModel(p, fs.Material(k=lambda T: 1 + T), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                     scheme="three-point")
    q = fs.rectangle(5)
    with pytest.raises(InputError, match="^material.k: scheme 'three-point' needs an isotropic conductivity$"):
        fs.HeatModel(q, fs.Material(k=[1.0, 2.0]), {w: fs.Dirichlet(0.0) for w in q.walls}, scheme="three-point")
    with pytest.raises(InputError, match="^options: 'radius' is an option of scheme 'positive', not of 'three-point'$"):
        case1(11, options={"radius": 3.0})
    with pytest.raises(InputError, match=r"^options: 'wieght' is not an option of scheme 'three-point' "
                                         r"\(its options: weight\)$"):
        case1(11, options={"wieght": 2.0})
    with pytest.raises(InputError, match="^scheme: unknown scheme 'three-pt'; choose one of fo-ssph, .*three-point"):
        case1(11, scheme="three-pt")
    with pytest.raises(InputError, match="'three-point' is registered already"):
        register_scheme(three_point)
    # a wall of the excluded kind whose particles are all held by Dirichlet walls is no wall of that kind
    r = fs.rectangle(7)
    assert get_scheme("msph").capabilities.walls == {"dirichlet"}
    model = fs.HeatModel(r, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0),
                                                 "ymin": fs.Dirichlet(0.0), "ymax": fs.Dirichlet(0.0)}, scheme="msph")
    assert isinstance(model.conduction, fs.operators.laplacian.MSPHConduction)


def test_options_reach_the_operator_and_describe_reaches_fossph_check(three_point):
    plain, doubled = case1(11), case1(11, options={"weight": 2.0})
    T = np.linspace(0.0, 1.0, 11) ** 2
    np.testing.assert_allclose(doubled.conduction.apply(T, 1.0), 2.0 * plain.conduction.apply(T, 1.0), rtol=1e-14)
    assert stencil_lines(plain, dt_bound=True) == ["three-point: 9 rows"]
    assert stencil_lines(case1(11, scheme="fo-ssph")) == []


def test_a_registered_scheme_and_its_options_from_a_case_file(three_point):
    base = rod_case(21, 0.01, tail='[scheme]\nname = "three-point"\n')
    case = CaseFile.from_text(base + "weight = 2.0\n")
    model = case.model()
    assert isinstance(model.conduction, ThreePoint) and case.options == {"weight": 2.0}
    with pytest.raises(InputError, match=r"^scheme\.weight: must be positive, got -1"):
        CaseFile.from_text(base + "weight = -1.0\n")
    with pytest.raises(InputError, match="^scheme.radius: is an option of scheme 'positive', not of 'three-point'$"):
        CaseFile.from_text(base + "radius = 3.0\n")
    with pytest.raises(InputError, match="^scheme.name: .*three-point"):
        CaseFile.from_text(base.replace('name = "three-point"', 'name = "three-pt"'))


def test_state_hooks_and_weak_dirichlet_walls(three_point):
    plain, shifted = case1(11), case1(11, scheme="three-point-shifted")
    assert plain.free.sum() == 9 and shifted.free.all()  # weak walls: no particle held
    x = plain.particles.x[:, 0]
    T0 = np.sin(3 * x)
    u = shifted.initial(T0)
    np.testing.assert_allclose(u, T0 - 1.0, rtol=0, atol=1e-15)  # the state: project(T0), no value imposed
    np.testing.assert_allclose(shifted.temperatures(u), T0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(plain.temperatures(T0), T0, rtol=0, atol=0)  # particle schemes: the identity
    # probes at particles read the temperatures, between them the scheme's interpolation of its state
    np.testing.assert_allclose(shifted.interpolate(u, plain.particles.x[3:5]), T0[3:5], rtol=0, atol=1e-15)
    T = T0.copy()
    shifted.constrain(0.0, T)
    assert np.array_equal(T, T0)


def test_every_built_in_scheme_implements_the_protocol_through_one_constructor():
    p = fs.rectangle(9, jitter=0.1, seed=3)
    bcs = {w: fs.Dirichlet(float(i)) for i, w in enumerate(p.walls)}
    for name in scheme_names():
        spec = get_scheme(name)
        model = fs.HeatModel(p, fs.Material(k=1.0), bcs, scheme=name)
        op = model.conduction
        assert isinstance(op, ConductionOperator) and op.free.shape == (p.n,)
        assert (op.mass is not None) == spec.capabilities.mass
        assert (op.diagonal_bound(np.ones(2)) is not None) == spec.capabilities.step_bound
        T = np.random.default_rng(1).standard_normal(p.n)
        L = op.matrix(np.ones(2))
        # the linear part and the constant are the rate's: apply(T) = L T + apply(0)
        full = op.apply(T, np.ones((p.n, 2)))
        np.testing.assert_allclose((L @ T + op.constant(np.ones(2)))[op.free], full[op.free],
                                   rtol=1e-9, atol=1e-9 * np.abs(full).max())
        assert op.flux(T, np.ones((p.n, 2))).shape == (p.n, 2)
        assert op.interpolate(T, p.x[:3] + 0.01).shape == (3,)
        assert isinstance(op.describe(), list) and isinstance(spec.description, str) and spec.description


def test_direct_laplacian_jacobians_with_k_of_T_match_finite_differences():
    p = fs.rectangle(9, jitter=0.2, seed=1)
    bcs = {w: fs.Dirichlet(float(i)) for i, w in enumerate(p.walls)}
    T = 0.5 + 0.2 * np.random.default_rng(0).standard_normal(p.n)
    for name in ("msph", "brookshaw"):
        model = fs.HeatModel(p, fs.Material(k=lambda T: 1 + 0.5 * T), bcs, scheme=name, source=lambda x, t, T: T**2)
        J = model.jacobian(0.0, T).toarray()
        fd = np.column_stack([(model.generic_rate(0.0, T + 1e-6 * e) - model.generic_rate(0.0, T - 1e-6 * e)) / 2e-6
                              for e in np.eye(p.n)])
        assert np.abs(J - fd).max() <= 1e-8 * np.abs(fd).max(), name  # measured 6e-11 (msph), 9e-11 (brookshaw)


def test_parallel_schemes_are_those_with_the_mpi_capability():
    from fossph.parallel import parallel_schemes

    assert parallel_schemes() == ("fo-ssph", "sph", "positive", "fourth-order", "efg")
