"""Radiation walls (:class:`fossph.Radiation`, :class:`fossph.ConvectionRadiation`) against closed
forms (:mod:`fossph.reference.radiation`): the flux and its exact derivative, the explicit step
bound by the linearised radiation coefficient, a slab held at one face and radiating at the other
(steady: the root of a quartic) in every scheme, explicit and implicit, lumped radiative cooling
(the closed-form t(T)), an implicit run at 100x the explicit bound, the refusal of a temperature
below absolute zero, and the case files' temperature unit and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import fossph as fs
from fossph.app.case import CaseFile
from fossph.conditions import STEFAN_BOLTZMANN as SIGMA
from fossph.conditions import WallTemperatureError
from fossph.reference.radiation import lumped_cooling_time, lumped_temperature, slab_wall_temperature
from fossph.stepping import steady_state

# -- the slab: T(0) = T0, radiation at x = 1 (a case in C) -------------------------------------------
T0, TSUR, EPS, K = 400.0, 20.0, 0.8, 1.0
KELVIN = 273.15


def slab_ts() -> float:
    """The steady wall temperature [C] of the slab (closed form, in K, converted)."""
    return slab_wall_temperature(T0 + KELVIN, 1.0, K, EPS, TSUR + KELVIN) - KELVIN


def slab_model(scheme: str, n: int = 11) -> fs.HeatModel:
    return fs.HeatModel(fs.interval(n), fs.Material(k=K),
                        {"xmin": fs.Dirichlet(T0), "xmax": fs.Radiation(EPS, TSUR, unit="C")}, scheme=scheme)


def slab_error(model, T: np.ndarray) -> float:
    """|Ts_run - Ts| relative to the temperature drop across the slab, T0 - Ts (about 326 K; the
    error relative to the absolute Ts, 347 K, is a little smaller)."""
    wall = int(np.argmax(model.particles.x[:, 0]))
    return abs(T[wall] - slab_ts()) / (T0 - slab_ts())


def test_closed_forms_solve_their_equations():
    ts = slab_ts() + KELVIN
    assert abs(K * (T0 + KELVIN - ts) - EPS * SIGMA * (ts ** 4 - (TSUR + KELVIN) ** 4)) < 1e-9
    assert TSUR + KELVIN < ts < T0 + KELVIN
    # lumped cooling: t(T) differentiates to -1 / (a (T^4 - S^4)), and lumped_temperature inverts it
    args = (1000.0, 300.0, 0.8, 4e6, 0.01, 2.0)
    a = 0.8 * SIGMA * 2.0 / (4e6 * 0.01)
    for T in (900.0, 500.0, 301.0):
        dT = 1e-6 * T
        slope = (lumped_cooling_time(T + dT, *args) - lumped_cooling_time(T - dT, *args)) / (2 * dT)
        assert slope == pytest.approx(-1.0 / (a * (T ** 4 - 300.0 ** 4)), rel=1e-6)
        assert lumped_temperature(lumped_cooling_time(T, *args), *args) == pytest.approx(T, rel=1e-12)
    assert lumped_cooling_time(1000.0, *args) == 0.0
    # heating towards warmer surroundings, and surroundings at absolute zero (t = (T^-3 - Ti^-3) / 3a)
    assert lumped_temperature(50.0, 250.0, 300.0, 0.8, 4e6, 0.01, 2.0) > 250.0
    assert lumped_cooling_time(500.0, 1000.0, 0.0, 0.8, 4e6, 0.01, 2.0) == pytest.approx(
        (500.0 ** -3 - 1000.0 ** -3) / (3 * a), rel=1e-14)


@pytest.mark.parametrize("unit,offset", [("K", 0.0), ("C", KELVIN)])
def test_flux_and_its_exact_derivative(unit, offset):
    cond = fs.Radiation(EPS, 300.0 - offset, unit=unit)
    x = np.zeros((4, 2))
    T = np.array([250.0, 300.0, 650.0, 1200.0]) - offset  # the same absolute temperatures in either unit
    g, dg = cond.flux(x, 0.0, T)
    Ta = T + offset
    np.testing.assert_allclose(g, EPS * SIGMA * (Ta ** 4 - 300.0 ** 4), rtol=1e-14)
    np.testing.assert_allclose(dg, 4 * EPS * SIGMA * Ta ** 3, rtol=1e-14)
    h = 1e-3
    fd = (cond.flux(x, 0.0, T + h)[0] - cond.flux(x, 0.0, T - h)[0]) / (2 * h)
    np.testing.assert_allclose(dg, fd, rtol=1e-8)
    alpha, beta = cond.coefficients(x, 0.0, T)
    np.testing.assert_allclose(alpha + beta * T, g, rtol=1e-12, atol=1e-9)
    assert g[1] == 0.0 and not cond.linear
    # combined with convection: the sum of the two walls; the surroundings default to t_inf
    both = fs.ConvectionRadiation(7.0, 300.0 - offset, EPS, unit=unit)
    gc, dgc = both.flux(x, 0.0, T)
    gv, dgv = fs.Convection(7.0, 300.0 - offset).flux(x, 0.0, T)
    np.testing.assert_allclose(gc, g + gv, rtol=1e-14)
    np.testing.assert_allclose(dgc, dg + dgv, rtol=1e-14)
    assert both.t_surroundings == both.t_inf


def test_emissivity_and_surroundings_may_depend_on_time():
    cond = fs.Radiation(lambda t: 0.5 + 0.1 * t, lambda t: 300.0 + 10 * t)
    x, T = np.zeros((1, 1)), np.array([600.0])
    g, dg = cond.flux(x, 2.0, T)
    assert g[0] == pytest.approx(0.7 * SIGMA * (600.0 ** 4 - 320.0 ** 4), rel=1e-14)
    assert dg[0] == pytest.approx(4 * 0.7 * SIGMA * 600.0 ** 3, rel=1e-14)
    assert cond.time_dependent() == (True, True)
    assert fs.Radiation(0.5, lambda t: 300.0).time_dependent() == (True, False)
    assert cond.ambient(2.0)[0] == cond.imposed(x, 2.0)[0] == 320.0
    with pytest.raises(fs.InputError, match=r"emissivity\(6\) = 1.1 is outside \[0, 1\]"):
        cond.flux(x, 6.0, T)
    with pytest.raises(fs.InputError, match="below absolute zero"):
        fs.Radiation(0.5, lambda t: 300.0 - t).flux(x, 301.0, T)


def test_slope_bound_is_the_hot_end_and_bounds_the_explicit_step():
    cond = fs.ConvectionRadiation(5.0, TSUR, EPS, unit="C")
    x = np.zeros((3, 1))
    bound = cond.slope_bound(x, 0.0, 20.0, 400.0)
    np.testing.assert_allclose(bound, 5.0 + 4 * EPS * SIGMA * (400.0 + KELVIN) ** 3, rtol=1e-15)
    sampled = cond.flux(np.zeros((101, 1)), 0.0, np.linspace(20.0, 400.0, 101))[1]
    assert sampled.max() == pytest.approx(bound[0], rel=1e-15) and np.all(sampled <= bound[0])
    # the explicit stable step over the data range [20, 400] C is that of a linear convective wall
    # whose coefficient is the radiation slope at 400 C, 4 eps sigma (673.15 K)^3 = 55.3 W/(m^2 K);
    # the slope at 20 C (4.6 W/(m^2 K)) would allow a step more than twice as long
    p = fs.interval(11)
    steep = 4 * EPS * SIGMA * (T0 + KELVIN) ** 3
    limits = {}
    for name, wall in {"radiation": fs.Radiation(EPS, TSUR, unit="C"), "hot": fs.Convection(steep, 0.0),
                       "cold": fs.Convection(4 * EPS * SIGMA * (TSUR + KELVIN) ** 3, 0.0)}.items():
        m = fs.HeatModel(p, fs.Material(k=K), {"xmin": fs.Dirichlet(T0), "xmax": wall}, scheme="fo-ssph")
        limits[name] = fs.Simulation(m, TSUR).dt_limit
    assert limits["radiation"] == pytest.approx(limits["hot"], rel=1e-9)
    assert limits["radiation"] < 0.5 * limits["cold"]


@pytest.mark.parametrize("scheme", ["fo-ssph", "sph", "cspm", "fpm", "positive", "fourth-order", "efg"])
def test_slab_steady_state_is_the_root_of_the_quartic(scheme):
    # T is linear in the slab, so every scheme meets the quartic's root up to its error on linear
    # fields; measured relative errors (drop T0 - Ts) of the steady Newton solve: fo-ssph, sph, cspm,
    # fpm, fourth-order <= 2e-16, positive 3.6e-14; efg 2.2e-9 at the wall (1.4e-6 at worst over the
    # particles: its first-order quadrature / Nitsche error on linear fields)
    model = slab_model(scheme)
    assert slab_error(model, steady_state(model)) < (1e-6 if scheme == "efg" else 1e-10)
    # from 20 C to the steady state, dt = 2 (15 steps; measured at most 7.4e-13)
    for integrator in ("bdf2",) if scheme == "efg" else ("backward-euler", "bdf2"):
        res = fs.Simulation(model, TSUR, integrator=integrator, dt=2.0).run([30.0])
        assert slab_error(model, res.temperatures[-1]) < 1e-4, integrator
    if scheme == "efg":
        from fossph.efg.problem import EFGProblem

        errors = []
        for n in (11, 21):
            p = fs.interval(n)
            P = EFGProblem(p, fs.Material(k=K), {"xmin": fs.Dirichlet(T0), "xmax": fs.Radiation(EPS, TSUR, unit="C")})
            exact = T0 + (slab_ts() - T0) * p.x[:, 0]
            errors.append(float(np.abs(P.steady_state() - exact).max() / (T0 - slab_ts())))
        assert errors[0] < 5e-6 and errors[1] < 0.6 * errors[0], errors  # measured 1.4e-6, 7.2e-7


@pytest.mark.parametrize("scheme", ["fo-ssph", "positive"])
def test_slab_explicit_run_reaches_the_root_of_the_quartic(scheme):
    # the automatic explicit step (bounded by the radiation slope at 400 C) from 20 C to t = 2:
    # measured 5.9e-8 (fo-ssph, 674 steps), 5.1e-8 (positive, 2769 steps)
    model = slab_model(scheme)
    res = fs.Simulation(model, TSUR).run([2.0])
    assert slab_error(model, res.temperatures[-1]) < 1e-4


def test_schemes_without_flux_walls_refuse_radiation_in_one_line():
    for scheme in ("msph", "brookshaw"):
        with pytest.raises(fs.InputError) as info:
            slab_model(scheme)
        assert str(info.value) == (f"boundary.xmax: scheme '{scheme}' supports Dirichlet walls only; wall 'xmax' is "
                                   "radiation (schemes with radiation walls: fo-ssph, sph, cspm, fpm, positive, "
                                   "fourth-order, efg)")


# -- lumped cooling: a thin, highly conducting slab radiating from both faces --------------------
TI, TS_LUMP, L, RHO_C = 1000.0, 300.0, 0.01, 4e6


def lumped_model(scheme: str, k: float, n: int = 5) -> fs.HeatModel:
    p = fs.interval(n, 0.0, L)
    walls = {"xmin": fs.Radiation(EPS, TS_LUMP), "xmax": fs.Radiation(EPS, TS_LUMP)}
    return fs.HeatModel(p, fs.Material(k=k, rho=RHO_C, cp=1.0), walls, scheme=scheme)


def lumped_time_error(model, T: np.ndarray, t: float) -> float:
    """|t(T_mean) - t| / t: the closed-form time at which the lumped body reaches the run's mean
    temperature, against the run's time (A / V = 2 / L per unit cross-section)."""
    p = model.particles
    mean = float(np.sum(p.volume * T) / np.sum(p.volume))
    return abs(lumped_cooling_time(mean, TI, TS_LUMP, EPS, RHO_C, L, 2.0) - t) / t


@pytest.mark.parametrize("scheme", ["fo-ssph", "positive"])
def test_lumped_radiative_cooling_explicit(scheme):
    # k = 4000 W/(m K): Biot number 4 eps sigma Ti^3 L / k = 4.5e-4; to t = 10 s the body cools by
    # 22 K; measured |t(T) - t| / t = 7.0e-5 (fo-ssph, 889 steps), 7.8e-5 (positive, 3476 steps): the
    # lumped model's own error, O(Bi) (measured with k = 8000: 3.5e-5, 3.9e-5)
    model = lumped_model(scheme, 4000.0)
    res = fs.Simulation(model, TI).run([10.0])
    assert lumped_time_error(model, res.temperatures[-1], 10.0) < 1e-4


@pytest.mark.parametrize("scheme,n,integrator", [("fo-ssph", 5, "sdirk4"), ("positive", 5, "bdf2"),
                                                  ("fourth-order", 9, "bdf2")])
def test_implicit_steps_100x_the_explicit_bound_keep_the_accuracy(scheme, n, integrator):
    # the same body, implicit steps of 100 x the explicit stable limit (set by the conduction across
    # a spacing): the error stays the lumped model's, as explicitly (measured |t(T) - t| / t:
    # fo-ssph sdirk4 7.0e-5 in 9 steps (bdf2: 7.2e-4, its time error at dt = 1.1 s); positive bdf2
    # 1.6e-5 in 32 steps (sdirk4 7.8e-5); fourth-order bdf2 3.0e-5 in 203 steps (sdirk4 3.1e-5))
    model = lumped_model(scheme, 4000.0, n)
    dt = 100.0 * fs.Simulation(model, TI).dt_limit
    res = fs.Simulation(model, TI, integrator=integrator, dt=dt).run([10.0])
    assert res.steps <= 10.0 / dt + 1
    assert lumped_time_error(model, res.temperatures[-1], 10.0) < 1e-4


def test_lumped_cooling_in_2d_with_radiation_at_the_corners():
    # a square radiating from all four walls (corners carry two radiation walls): A / V = 4 / L
    p = fs.rectangle(5, (0.0, 0.0), (L, L))
    model = fs.HeatModel(p, fs.Material(k=4000.0, rho=RHO_C, cp=1.0),
                         {w: fs.Radiation(EPS, TS_LUMP) for w in p.walls}, scheme="positive")
    res = fs.Simulation(model, TI, integrator="sdirk4", dt=1.0).run([10.0])
    T = res.temperatures[-1]
    mean = float(np.sum(p.volume * T) / np.sum(p.volume))
    err = abs(lumped_cooling_time(mean, TI, TS_LUMP, EPS, RHO_C, L * L, 4 * L) - 10.0) / 10.0
    assert err < 2e-4, err


# -- below absolute zero ---------------------------------------------------------------------------
def test_a_temperature_below_absolute_zero_is_refused_in_one_line():
    cond = fs.Radiation(EPS, TSUR, unit="C")
    with pytest.raises(WallTemperatureError) as info:
        cond.flux(np.array([[0.0], [1.0]]), 0.5, np.array([10.0, -280.0]))
    assert info.value.index == 1 and "T = -280 C is below absolute zero at (1), t = 0.5" in str(info.value)
    # a run: the message names the wall, the particle, its position and T; never T^4 of it
    model = slab_model("fo-ssph")
    for integrator in ("pc", "bdf2"):
        with pytest.raises(fs.NumericalError) as info:
            fs.Simulation(model, lambda x: np.where(x[:, 0] > 0.95, -300.0, 20.0), integrator=integrator,
                          dt=1e-3).run([0.01])
        msg = str(info.value)
        assert "\n" not in msg and msg.startswith("wall 'xmax', particle 10: T = -300 C is below absolute zero at (1)")


def test_bad_arguments_are_refused():
    with pytest.raises(fs.InputError, match=r"emissivity must be in \[0, 1\], got 1.2"):
        fs.Radiation(1.2, 300.0)
    with pytest.raises(fs.InputError, match="emissivity must be in"):
        fs.ConvectionRadiation(5.0, 20.0, -0.1, unit="C")
    with pytest.raises(fs.InputError, match="t_surroundings = -300 C is below absolute zero"):
        fs.Radiation(0.5, -300.0, unit="C")
    with pytest.raises(fs.InputError, match="below absolute zero"):
        fs.ConvectionRadiation(5.0, -1.0, 0.5)  # K: the surroundings default to t_inf
    with pytest.raises(fs.InputError, match="temperature unit must be one of 'K', 'C', got 'F'"):
        fs.Radiation(0.5, 300.0, unit="F")
    with pytest.raises(fs.InputError, match="must be non-negative"):
        fs.ConvectionRadiation(-5.0, 20.0, 0.5, unit="C")


# -- case files --------------------------------------------------------------------------------------
SLAB = """
name = "slab"
[domain]
type = "interval"
n = 11
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 20.0
[boundary.xmin]
type = "dirichlet"
value = 400.0
[boundary.xmax]
type = "radiation"
emissivity = 0.8
t_surroundings = 20.0
[time]
end = 30.0
dt = 0.5
integrator = "bdf2"
[units]
temperature = "C"
"""


def error(text: str) -> str:
    with pytest.raises(fs.InputError) as info:
        CaseFile.from_text(text)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_case_file_radiation_in_celsius_reaches_the_quartic_root():
    case = CaseFile.from_text(SLAB)
    wall = case.conditions["xmax"]
    assert isinstance(wall, fs.Radiation) and wall.unit == "C" and wall.emissivity == 0.8
    built = case.build()
    res = case.simulation(built).run(list(case.times))
    assert slab_error(built.model, res.temperatures[-1]) < 1e-4
    kelvin = CaseFile.from_text(SLAB.replace('"C"', '"K"').replace("20.0", "293.15").replace("400.0", "673.15"))
    assert kelvin.conditions["xmax"].unit == "K"
    both = CaseFile.from_text(SLAB.replace('"radiation"', '"convection-radiation"\nh = 5.0\nt_inf = 30.0')
                              .replace("t_surroundings = 20.0", ""))
    wall = both.conditions["xmax"]
    assert isinstance(wall, fs.ConvectionRadiation) and wall.t_surroundings == 30.0 and wall.h == 5.0


def test_case_file_bad_radiation_input():
    no_unit = SLAB.replace('[units]\ntemperature = "C"', "")
    assert error(no_unit).startswith('units.temperature: the radiation wall boundary.xmax needs the temperature '
                                     'unit, "C" or "K"')
    assert "got string 'F'" in error(SLAB.replace('temperature = "C"', 'temperature = "F"'))
    assert error(SLAB.replace("emissivity = 0.8", "emissivity = 1.5")) == (
        "boundary.xmax.emissivity: must be in [0, 1], got 1.5")
    assert error(SLAB.replace("t_surroundings = 20.0", "t_surroundings = -300")).startswith(
        "boundary.xmax.t_surroundings: -300 C is below absolute zero (-273.15 C)")
    kelvin = SLAB.replace('"C"', '"K"').replace("t_surroundings = 20.0", "t_surroundings = -1")
    assert error(kelvin).startswith("boundary.xmax.t_surroundings: -1 K is below absolute zero")
    assert error(SLAB.replace("t_surroundings = 20.0", "")).startswith("boundary.xmax.t_surroundings: missing")
    convective = SLAB.replace('"radiation"', '"convection-radiation"\nh = -5.0\nt_inf = 30.0')
    assert error(convective).startswith("boundary.xmax.h: must not be negative")
    # the time-dependent emissivity is checked when it is evaluated
    timed = SLAB.replace("emissivity = 0.8", 'emissivity = "0.8 + t"')
    case = CaseFile.from_text(timed)
    with pytest.raises(fs.InputError, match="emissivity"):
        case.simulation(case.build()).run([1.0])


def test_check_names_the_unit_conversion(capsys):
    from fossph import cli

    code = cli.main(["check", "radiating-fin", "--skip-mode-check"])
    out = capsys.readouterr().out
    assert code == 0
    assert "convection-radiation wall ymax: temperatures in C, converted to K (T + 273.15)" in out
    case = CaseFile.from_text(SLAB)
    assert case.build().model.boundaries.notes() == [
        "radiation wall xmax: temperatures in C, converted to K (T + 273.15)"]
    kelvin = CaseFile.from_text(SLAB.replace('"C"', '"K"'))
    assert kelvin.build().model.boundaries.notes() == ["radiation wall xmax: temperatures in K (absolute)"]


def test_radiating_fin_example_runs(tmp_path, capsys):
    from fossph import cli
    from fossph.app.examples import list_examples

    assert "radiating-fin" in list_examples()
    case = CaseFile.load("radiating-fin")
    assert isinstance(case.conditions["ymax"], fs.ConvectionRadiation) and case.units["temperature"] == "C"
    code = cli.main(["run", "radiating-fin", "-o", str(tmp_path / "fin"), "--set", "time.end=600",
                     "--set", "time.output=[300.0, 600.0]", "--set", "output.vtk=false", "--set", "output.plots=false"])
    out = capsys.readouterr().out
    assert code == 0, out
    # the steady fin (measured, 600 s: base 200, tip 181.8 C): cooler towards the tip, above the air
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("600")]
    base, middle, tip = map(float, rows[-1][1:4])
    assert base == 200.0 and 150.0 < tip < middle < base
