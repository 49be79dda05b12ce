"""The enthalpy curve H(T) (fossph.enthalpy): c_p tables and expressions, latent heat, the exact inverse,
and the one-line errors for bad enthalpy data."""

import numpy as np
import pytest

import fossph as fs
from fossph.enthalpy import EnthalpyCurve


def test_table_with_isothermal_latent_heat_integrates_and_inverts_exactly():
    c = EnthalpyCurve(2.0, ([0.0, 100.0, 200.0], [1.0, 2.0, 1.5]), latent_heat=10.0, melting=150.0)
    # int_0^150 rho cp dT = 2 (150 + 50) + 2 (50 (2 + 1.75) / 2)
    assert c.enthalpy(150.0) == pytest.approx(487.5)
    assert c.temperature(487.5 + 5.0) == 150.0  # on the jump: T_m
    assert c.liquid_fraction(487.5 + 5.0) == pytest.approx(0.25)
    T = np.linspace(-50.0, 300.0, 1001)
    H = c.enthalpy(T)
    assert np.all(np.diff(H) > 0)
    np.testing.assert_allclose(c.temperature(H), T, atol=1e-11)
    assert c.min_capacity == pytest.approx(2.0)


def test_alloy_range_releases_latent_heat_linearly():
    c = EnthalpyCurve(2.0, 3.0, latent_heat=10.0, solidus=100.0, liquidus=120.0)
    np.testing.assert_allclose(c.enthalpy([100.0, 110.0, 120.0]), [600.0, 670.0, 740.0])
    assert c.liquid_fraction(c.enthalpy(110.0)) == pytest.approx(0.5)
    assert c.capacity(110.0) == pytest.approx(6.0 + 2.0 * 10.0 / 20.0)
    T = np.linspace(0.0, 300.0, 777)
    np.testing.assert_allclose(c.temperature(c.enthalpy(T)), T, atol=1e-11)


def test_expression_is_sampled_into_a_table():
    c = EnthalpyCurve(1.0, lambda T: 1.0 + T**2 / 1e4, cp_range=(0.0, 300.0))
    assert c.enthalpy(300.0) == pytest.approx(300.0 + 300.0**3 / 3e4, rel=2e-4)


@pytest.mark.parametrize("kw, text", [
    (dict(cp=([0.0, 100.0, 50.0], [1.0, 1.0, 1.0])), "cp: table temperatures must increase"),
    (dict(cp=([0.0, 100.0], [1.0, -1.0])), "heat capacity must be positive"),
    (dict(latent_heat=-1.0, melting_temperature=0.0), "latent_heat must be >= 0"),
    (dict(latent_heat=1.0, solidus=10.0, liquidus=5.0), "liquidus (5) must be above the solidus (10)"),
    (dict(latent_heat=1.0), "latent_heat needs a melting_temperature"),
    (dict(latent_heat=1.0, melting_temperature=0.0, solidus=1.0, liquidus=2.0), "not both"),
])
def test_bad_enthalpy_data_one_line_errors(kw, text):
    with pytest.raises(fs.InputError) as err:
        fs.Material(**kw)
    assert text in str(err.value) and "\n" not in str(err.value)
