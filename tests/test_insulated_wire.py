"""The insulated wire of the materials issue on generated particles: a heated core (radius a, k_w,
source q) inside insulation (radius b, k_i), convection h to T_inf = 0 outside. Centre temperature
q a^2 / (4 k_w) [1 + 2 (k_w / k_i) ln(b / a) + 2 k_w / (b h)]."""

import numpy as np
import pytest

import fossph as fs

shapes = pytest.importorskip("fossph.shapes")

A, B, Q, H, KW, KI = 2.0, 3.0, 5.0, 7.0, 101.0, 11.0
CENTRE = Q * A**2 / (4 * KW) * (1 + 2 * (KW / KI) * np.log(B / A) + 2 * KW / (B * H))


def wire_model(spacing, scheme, lattice="square"):
    asm = shapes.Assembly({"core": shapes.Polygon(shapes.circle((0, 0), A)),
                           "insulation": shapes.Polygon(shapes.circle((0, 0), B), holes=[shapes.circle((0, 0), A)],
                                                        names="outer")})
    p = shapes.generate(asm, spacing, lattice=lattice, smoothing=1.1)
    mats = fs.Materials({"wire": fs.Material(k=KW), "insulation": fs.Material(k=KI)},
                        regions={"wire": "core", "insulation": "insulation"})
    return fs.HeatModel(p, mats, {"outer": fs.Convection(H, 0.0)}, scheme=scheme,
                        source=lambda x, t, T: np.where(np.einsum("ij,ij->i", x, x) < A * A, Q, 0.0))


@pytest.mark.parametrize("lattice, bound", [("square", 1e-3), ("hexagonal", 1.3e-3)])
def test_wire_centre_temperature_at_a_tenth_of_the_core_radius_positive(lattice, bound):
    """Measured: 8.5e-4 (square lattice), 1.24e-3 (hexagonal) relative at a/10; 2.3e-4, 2.1e-4 at a/20."""
    model = wire_model(A / 10, "positive", lattice)
    T = fs.steady_state(model)
    centre = model.interpolate(T, [[0.0, 0.0]])[0]
    assert abs(centre - CENTRE) / CENTRE < bound
    # the radial profile: parabolic in the core, logarithmic in the insulation
    r = np.linalg.norm(model.particles.x, axis=1)
    exact = np.where(r <= A, CENTRE - Q * r**2 / (4 * KW),
                     Q * A**2 / (2 * KI) * np.log(B / np.maximum(r, 1e-12)) + Q * A**2 / (2 * B * H))
    assert np.abs(T - exact).max() < 2e-3 * CENTRE


@pytest.mark.parametrize("lattice", ["square", "hexagonal"])
def test_wire_centre_temperature_fourth_order_and_the_default(lattice):
    """Measured (relative, centre): 1.7e-4 / 1.1e-4 (square / hexagonal) at a/10, 1.2e-5 / 1.5e-5 at a/20."""
    model = wire_model(A / 10, "fourth-order", lattice)
    centre = model.interpolate(fs.steady_state(model), [[0.0, 0.0]])[0]
    assert abs(centre - CENTRE) / CENTRE < 3e-4
    # the source is G(x, t, T) here (positive stencils by default); as G(x) the default is fourth order
    default = wire_model(A / 10, "auto", lattice)
    assert default.scheme == "positive"
    space = fs.HeatModel(default.particles, default.materials, {"outer": fs.Convection(H, 0.0)},
                         source=fs.model.SpaceSource(lambda x: np.where(np.einsum("ij,ij->i", x, x) < A * A, Q, 0.0)))
    assert space.scheme == "fourth-order"
    np.testing.assert_allclose(fs.steady_state(space), fs.steady_state(model), rtol=0, atol=1e-12)


def space_model(spacing):
    model = wire_model(spacing, "positive")
    return fs.HeatModel(model.particles, model.materials, {"outer": fs.Convection(H, 0.0)}, scheme="fourth-order",
                        source=fs.model.SpaceSource(lambda x: np.where(np.einsum("ij,ij->i", x, x) < A * A, Q, 0.0)))


def test_fourth_order_wire_transient_is_screened_for_growing_modes():
    """At a/5 the generated set gives the fourth-order rows an eigenvalue +20 1/s: refused before the
    run; at a/10 none (largest real part -3.3 1/s) and the run reaches the steady state."""
    with pytest.raises(fs.NumericalError, match="growing mode .*fourth-order"):
        fs.Simulation(space_model(A / 5), initial=0.0, integrator="bdf2").run([3.0])
    result = fs.Simulation(space_model(A / 10), initial=0.0, integrator="bdf2").run([3.0])
    centre = result.probe([[0.0, 0.0]], 3.0)[0]
    assert abs(centre - CENTRE) / CENTRE < 1e-3  # steady by t = 3 (the slowest mode decays in ~0.3)
