"""Independent checks of the multi-material exact solutions (:mod:`fossph.reference.materials`).

Each solution is checked against what defines it (the ODE / PDE residual by finite differences, the
flux balance and the contact jump at each interface, the end conditions, energy balances by
quadrature, limits), never against itself.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy import integrate

from fossph.errors import InputError
from fossph.reference.materials import InsulatedWire, LayeredWall, SemiInfiniteContact

# -- the layered wall ---------------------------------------------------------------------------
K3 = (1.0, 100.0, 0.1)
L3 = (0.3, 0.4, 0.3)


def finite_volume_wall(k, thickness, left, right, contact, cells_per_layer=7):
    """An independent solution: cell-centred finite volumes with faces on the layer faces (exact for
    piecewise linear T), contacts as a face resistance 1 / h_c, convection ends as one more resistance."""
    dx = np.concatenate([np.full(cells_per_layer, L / cells_per_layer) for L in thickness])
    kc = np.concatenate([np.full(cells_per_layer, kk) for kk in k])
    n = dx.size
    # resistance between neighbouring cell centres: half cells either side (+ a contact on a layer face)
    r = dx[:-1] / (2 * kc[:-1]) + dx[1:] / (2 * kc[1:])
    for j, hc in enumerate(contact):
        if hc is not None:
            r[(j + 1) * cells_per_layer - 1] += 1.0 / hc
    g = 1.0 / r
    A = sp.diags([np.concatenate(([0.0], g)) + np.concatenate((g, [0.0])), -g, -g], [0, 1, -1], format="lil")
    b = np.zeros(n)
    for end, cell in ((left, 0), (right, n - 1)):
        t_ref, h = (end, np.inf) if not isinstance(end, tuple) else (end[1], end[0])
        ge = 1.0 / (dx[cell] / (2 * kc[cell]) + 1.0 / h)
        A[cell, cell] += ge
        b[cell] += ge * t_ref
    Tc = spla.spsolve(A.tocsc(), b)
    xc = np.cumsum(dx) - dx / 2
    return xc, Tc


@pytest.mark.parametrize("left, right, contact", [
    (1.0, 0.0, (None, None)),
    (1.0, 0.0, (50.0, 2.0)),
    ((10.0, 5.0), (3.0, -1.0), (None, 20.0)),
])
def test_layered_wall_against_finite_volumes(left, right, contact):
    wall = LayeredWall(K3, L3, left, right, contact)
    xc, Tc = finite_volume_wall(K3, L3, left, right, contact)
    np.testing.assert_allclose(wall.temperature(xc), Tc, rtol=0, atol=1e-11)


def test_layered_wall_flux_balance_contact_jumps_and_ends():
    hc = (50.0, 2.0)
    wall = LayeredWall(K3, L3, (10.0, 5.0), (3.0, -1.0), hc, origin=-0.2)
    q = wall.flux
    eps = 1e-6
    faces = wall.faces
    # -k dT/dx = q in every layer (a one-sided difference inside each layer: linear there)
    for i, kk in enumerate(K3):
        mid = 0.5 * (faces[i] + faces[i + 1])
        dT = (wall.temperature(mid + eps) - wall.temperature(mid - eps)) / (2 * eps)
        assert -kk * dT == pytest.approx(q, rel=1e-7)
        assert wall.temperature(mid + eps) - 2 * wall.temperature(mid) + wall.temperature(mid - eps) == pytest.approx(
            0.0, abs=1e-12)
    # each contact: T jumps by q / h_c from the left layer's face value to the right layer's
    for j, h in enumerate(hc):
        x = faces[j + 1]
        jump = wall.temperature(x) - wall.temperature(x, right_side=True)
        assert jump == pytest.approx(q / h, rel=1e-12)
        assert wall.temperature(x - eps) == pytest.approx(wall.temperature(x), abs=1e-4)
        assert wall.temperature(x + eps) == pytest.approx(wall.temperature(x, right_side=True), abs=1e-4)
    # convection ends: q = h (t_inf - T) into the left end, q = h (T - t_inf) out of the right one
    assert q == pytest.approx(10.0 * (5.0 - wall.temperature(faces[0])), rel=1e-12)
    assert q == pytest.approx(3.0 * (wall.temperature(faces[-1]) + 1.0), rel=1e-12)
    np.testing.assert_allclose(wall.gradient(faces[:-1] + 1e-3), -q / np.array(K3))


def test_layered_wall_limits():
    # fixed end temperatures, one layer: the straight line
    one = LayeredWall([2.0], [0.5], 3.0, 1.0)
    np.testing.assert_allclose(one.temperature([0.0, 0.25, 0.5]), [3.0, 2.0, 1.0])
    assert one.flux == pytest.approx(2.0 * 2.0 / 0.5)
    # a huge contact conductance is perfect contact; perfect contact is continuous
    perfect = LayeredWall(K3, L3, 1.0, 0.0)
    near = LayeredWall(K3, L3, 1.0, 0.0, (1e12, 1e12))
    x = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(near.temperature(x), perfect.temperature(x), atol=1e-9)
    np.testing.assert_allclose(perfect.t_right[:-1], perfect.t_left[1:])
    # the flux is the temperature difference over the series resistance
    assert perfect.flux == pytest.approx(1.0 / (0.3 / 1.0 + 0.4 / 100.0 + 0.3 / 0.1))
    # an infinite h at an end is a fixed temperature there
    fixed = LayeredWall(K3, L3, (np.inf, 1.0), 0.0)
    np.testing.assert_allclose(fixed.temperature(x), perfect.temperature(x), atol=1e-14)


@pytest.mark.parametrize("kwargs, message", [
    ({"k": (1.0, -2.0)}, "k[1] must be positive"),
    ({"thickness": (0.5,)}, "thickness: 1 layers given for 2 conductivities"),
    ({"contact": (0.0,)}, "contact[0] must be positive"),
    ({"contact": (1.0, 2.0)}, "contact: one entry per inner face (1), got 2"),
    ({"left": (1.0, 2.0, 3.0)}, "left: convection is (h, t_inf)"),
    ({"right": (-1.0, 0.0)}, "right.h must be positive"),
])
def test_layered_wall_bad_input(kwargs, message):
    args = {"k": (1.0, 2.0), "thickness": (0.5, 0.5), "left": 1.0, "right": 0.0, **kwargs}
    with pytest.raises(InputError) as err:
        LayeredWall(**args)
    assert message in str(err.value)
    with pytest.raises(InputError, match=r"x must lie in \[0, 1\]"):
        LayeredWall((1.0, 2.0), (0.5, 0.5), 1.0, 0.0).temperature(1.5)


# -- the insulated wire -------------------------------------------------------------------------
WIRE = {"a": 2.0, "b": 3.0, "source": 5.0, "h": 7.0, "k_wire": 101.0, "k_insulation": 11.0}


def test_wire_centre_is_the_issue_formula():
    w = InsulatedWire(**WIRE)
    a, b, q, h, kw, ki = 2.0, 3.0, 5.0, 7.0, 101.0, 11.0
    assert w.centre == pytest.approx(q * a**2 / (4 * kw) * (1 + 2 * (kw / ki) * np.log(b / a) + 2 * kw / (b * h)),
                                     rel=1e-14)
    assert w.centre == pytest.approx(0.8943001, rel=1e-6)  # the number itself, worked by hand
    assert w.temperature(0.0) == pytest.approx(w.centre, rel=1e-15)
    hot = InsulatedWire(**WIRE, t_inf=20.0, contact=40.0)
    assert hot.centre == pytest.approx(20.0 + w.centre + q * a**2 / (4 * kw) * 2 * kw / (a * 40.0), rel=1e-14)


@pytest.mark.parametrize("contact", [None, 40.0])
def test_wire_ode_fluxes_and_outer_wall(contact):
    w = InsulatedWire(**WIRE, t_inf=1.5, contact=contact)
    eps = 1e-4

    def T(r, wire=None):
        return w.temperature(np.asarray(r, dtype=float), wire)

    def residual(r, k, q):  # (1/r) d/dr (r k dT/dr) + q by central differences
        flux_out = (r + eps / 2) * k * (T(r + eps) - T(r)) / eps
        flux_in = (r - eps / 2) * k * (T(r) - T(r - eps)) / eps
        return (flux_out - flux_in) / (r * eps) + q

    core = np.linspace(0.2, 1.8, 9)
    shell = np.linspace(2.1, 2.9, 9)
    np.testing.assert_allclose(residual(core, 101.0, 5.0), 0.0, atol=1e-5)
    np.testing.assert_allclose(residual(shell, 11.0, 0.0), 0.0, atol=1e-5)
    # radial flux from both sides of r = a: q a / 2; the jump is that flux over h_c
    e = 1e-6
    inner = -101.0 * (T(2.0, True) - T(2.0 - e)) / e
    outer = -11.0 * (T(2.0 + e) - T(2.0, False)) / e
    assert inner == pytest.approx(5.0 * 2.0 / 2, rel=1e-5) and outer == pytest.approx(5.0, rel=1e-5)
    jump = T(2.0, True) - T(2.0, False)
    assert jump == pytest.approx(0.0 if contact is None else 5.0 / contact, abs=1e-14)
    np.testing.assert_allclose(w.radial_flux([1.0, 2.5]), [2.5, 5.0 * 4 / 5.0])
    # convection at r = b: -k_i dT/dr = h (T - t_inf); energy: the wire's heat leaves through r = b
    slope = (T(3.0) - T(3.0 - e)) / e
    assert -11.0 * slope == pytest.approx(7.0 * (T(3.0) - 1.5), rel=1e-5)
    assert 2 * np.pi * 3.0 * w.flux_b == pytest.approx(np.pi * 2.0**2 * 5.0, rel=1e-14)


def test_wire_points_and_limits():
    w = InsulatedWire(**WIRE)
    ang = np.linspace(0.0, 2 * np.pi, 7)
    pts = 2.5 * np.column_stack([np.cos(ang), np.sin(ang)])
    np.testing.assert_allclose(w.at(pts), w.temperature(2.5))
    # h -> inf: the outer surface at t_inf; an equal-k insulation: one parabola-and-log profile
    fixed = InsulatedWire(**{**WIRE, "h": np.inf})
    assert fixed.temperature(3.0) == 0.0
    assert InsulatedWire(**WIRE, contact=1e14).centre == pytest.approx(w.centre, rel=1e-12)
    with pytest.raises(InputError, match="b must exceed a"):
        InsulatedWire(**{**WIRE, "b": 1.0})
    with pytest.raises(InputError, match="k_insulation must be positive"):
        InsulatedWire(**{**WIRE, "k_insulation": 0.0})
    with pytest.raises(InputError, match=r"r must lie in \[0, 3\]"):
        w.temperature(3.5)


# -- two semi-infinite bodies in contact --------------------------------------------------------
@pytest.mark.parametrize("contact", [None, 3.0])
@pytest.mark.parametrize("k2, rho_cp2", [(10.0, 10.0), (1000.0, 1.0), (0.2, 5.0)])
def test_contact_pde_flux_and_jump(contact, k2, rho_cp2):
    body = SemiInfiniteContact(1.0, 2.0, 1.0, k2, rho_cp2, -0.5, contact)
    t, et = 0.05, 1e-7
    for sign, k, c in ((-1.0, 1.0, 2.0), (1.0, k2, rho_cp2)):
        width = np.sqrt(k / c * t)  # the body's diffusion length: the profile's scale
        x = sign * width * np.linspace(0.1, 4.0, 7)
        ex = 1e-3 * width
        T_t = (body.temperature(x, t + et) - body.temperature(x, t - et)) / (2 * et)
        T_xx = (body.temperature(x + ex, t) - 2 * body.temperature(x, t) + body.temperature(x - ex, t)) / ex**2
        np.testing.assert_allclose(c * T_t - k * T_xx, 0.0, atol=1e-5 * c * np.abs(T_t).max())
    # the fluxes from both sides at x = 0 agree, and are the flux across
    e = 1e-7
    T1, T2 = body.interface_temperatures(t)
    left = -1.0 * (T1 - body.temperature(-e, t)) / e
    right = -k2 * (body.temperature(e, t) - T2) / e
    q = body.flux(t)
    assert left == pytest.approx(q, rel=1e-4) and right == pytest.approx(q, rel=1e-4)
    if contact is None:
        assert T1 == pytest.approx(T2, abs=1e-14)
        e1, e2 = np.sqrt(2.0), np.sqrt(k2 * rho_cp2)
        assert T1 == pytest.approx((e1 * 1.0 - e2 * 0.5) / (e1 + e2), rel=1e-14)
    else:
        assert q == pytest.approx(contact * (T1 - T2), rel=1e-12)
    # far from the interface the bodies keep their initial temperatures
    assert body.temperature(-50.0, t) == pytest.approx(1.0, abs=1e-14)
    assert body.temperature(50.0 * np.sqrt(body.alpha2), t) == pytest.approx(-0.5, abs=1e-14)


@pytest.mark.parametrize("contact", [None, 3.0])
def test_contact_energy_balance(contact):
    """The heat body 2 gains by time t is the flux across integrated over time (quadrature)."""
    body = SemiInfiniteContact(1.0, 1.0, 1.0, 10.0, 10.0, 0.0, contact)
    t = 0.3
    gained, _ = integrate.quad(lambda x: 10.0 * (body.temperature(x, t) - 0.0), 0.0, 20.0, limit=200)
    lost, _ = integrate.quad(lambda x: 1.0 * (1.0 - body.temperature(x, t)), -20.0, 0.0, limit=200)
    crossed, _ = integrate.quad(lambda s: float(body.flux(s)), 0.0, t, limit=200)
    assert gained == pytest.approx(crossed, rel=1e-7) and lost == pytest.approx(crossed, rel=1e-7)
    if contact is None:
        e1, e2 = 1.0, 10.0  # sqrt(k rho c_p) of either body
        assert crossed == pytest.approx(2 * e1 * e2 / (e1 + e2) * np.sqrt(t / np.pi), rel=1e-7)


def test_contact_limits():
    perfect = SemiInfiniteContact(1.0, 1.0, 1.0, 1000.0, 1000.0, 0.0)
    assert perfect.contact_temperature == pytest.approx(1.0 / 1001.0)
    x = np.linspace(-0.5, 0.5, 41)
    near = SemiInfiniteContact(1.0, 1.0, 1.0, 1000.0, 1000.0, 0.0, contact=1e9)
    np.testing.assert_allclose(near.temperature(x, 0.01), perfect.temperature(x, 0.01), atol=1e-6)
    # a small conductance: the faces barely move; at early times the flux is h_c (T_1 - T_2)
    weak = SemiInfiniteContact(1.0, 1.0, 1.0, 1000.0, 1000.0, 0.0, contact=1e-3)
    T1, T2 = weak.interface_temperatures(0.01)
    assert T1 == pytest.approx(1.0, abs=1e-3) and T2 == pytest.approx(0.0, abs=1e-5)
    assert weak.flux(1e-8) == pytest.approx(1e-3, rel=1e-6)
    # large times: the contact resistance fades, the faces approach the contact temperature
    late = SemiInfiniteContact(1.0, 1.0, 1.0, 10.0, 10.0, 0.0, contact=3.0).interface_temperatures(1e6)
    c = SemiInfiniteContact(1.0, 1.0, 1.0, 10.0, 10.0, 0.0).contact_temperature
    assert late[0] == pytest.approx(c, abs=1e-3) and late[1] == pytest.approx(c, abs=1e-3)
    # no overflow of exp(.) erfc(.) far out and at long times
    assert np.all(np.isfinite(near.temperature(np.linspace(-30, 30, 7), 1e4)))
    with pytest.raises(InputError, match="t must be > 0"):
        perfect.temperature(0.0, 0.0)
    with pytest.raises(InputError, match="rho_cp2 must be positive"):
        SemiInfiniteContact(1.0, 1.0, 1.0, 1.0, -1.0, 0.0)
