"""The growing-mode acceptance rule judged against the answer (issue 13, item 16)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fossph as fs
from fossph.stability import GROWTH_LIMIT, GrowthCheck, growing_mode_error, growth_verdict


def _sine(x):
    return np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])


@pytest.fixture(scope="module")
def jittered():
    p = fs.rectangle(81, jitter=0.2, seed=0)
    return p, fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")


def test_a_mode_that_ruins_the_answer_is_refused(jittered):
    p, model = jittered
    sim = fs.Simulation(model, _sine, dt=5e-5)
    g = sim.growth_rate(0.12)
    assert g > 0 and g * 0.12 < math.log(100)  # judged against itself it passed (x85): the old rule accepted it
    with pytest.raises(fs.NumericalError, match="relative to the answer, which decays at 23.4"):
        sim.run([0.02, 0.06, 0.12])  # the run's error reached 17 % of the amplitude by t = 0.12


def test_a_short_run_is_accepted_with_a_warning(jittered):
    p, model = jittered
    sim = fs.Simulation(model, _sine, dt=5e-5)
    sim.repair_modes = False  # the rule alone (the repair of an accepted mode: tests/test_default_scheme.py)
    result = sim.run([0.02])
    assert "accepted a growing mode" in result.info["growth_warning"]
    exact = _sine(p.x) * np.exp(-2 * np.pi**2 * 0.02)
    assert np.abs(result.at(0.02) - exact).max() < 0.005 * np.abs(exact).max()
    v = sim.growth_verdict(0.02)
    assert not v["refused"] and 2 * np.pi**2 <= v["answer_decay"] <= 1.25 * 2 * np.pi**2  # the slowest mode


def test_with_a_data_scale_the_mode_is_judged_on_its_own_growth(jittered):
    p, _ = jittered
    model = fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(1.0) for w in p.walls}, scheme="fo-ssph")
    sim = fs.Simulation(model, 0.0, dt=5e-5)
    sim.repair_modes = False  # the rule alone
    v = sim.growth_verdict(0.12)
    assert v["answer_decay"] == 0.0 and v["log_factor"] == pytest.approx(v["rate"] * 0.12)
    assert not v["refused"] and "limit x100" in v["warning"]


def test_no_warning_without_a_growing_mode():
    p = fs.rectangle(21, smoothing=1.1)
    model = fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")
    result = fs.Simulation(model, _sine, dt=1e-4).run([0.01])
    assert "growth_warning" not in result.info


CASE = """
name = "jittered-sine"
[domain]
type = "rectangle"
n = 81
[particles]
jitter = 0.2
seed = 0
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = "sin(pi*x)*sin(pi*y)"
[boundary.xmin]
type = "dirichlet"
value = 0.0
[boundary.xmax]
type = "dirichlet"
value = 0.0
[boundary.ymin]
type = "dirichlet"
value = 0.0
[boundary.ymax]
type = "dirichlet"
value = 0.0
[time]
end = END
dt = 5e-5
[output]
vtk = false
plots = false
"""


def test_the_warning_reaches_the_log_the_summary_and_the_terminal(tmp_path, capsys):
    import json

    from fossph import cli

    path = tmp_path / "case.toml"
    path.write_text(CASE.replace("END", "0.01"))  # the mode gains x1.8 (below x2: no repair), x3.3 by 0.02
    assert cli.main(["run", str(path), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "fossph: warning: accepted a growing mode" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "accepted a growing mode" in summary["run_info"]["growth_warning"]
    assert "warning: accepted a growing mode" in (tmp_path / "out" / "fossph.log").read_text()
    path.write_text(CASE.replace("END", "0.12"))
    assert cli.main(["check", str(path)]) == 1
    assert "relative to the answer" in capsys.readouterr().err


# --------------------------------------------------------------------------- fossph.stability's objects
def test_the_answer_decays_at_the_rayleigh_quotient_of_the_tent():
    # homogeneous data on [0, 1] between Dirichlet walls: the tent v = min(x, 1 - x) has
    # int v'^2 / int v^2 = 1 / (1/12) = 12, an upper bound of the slowest rate pi^2
    p = fs.interval(81)
    model = fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(0.0)}, scheme="fo-ssph")
    v = growth_verdict(0.5, 2.0, model, model.initial(1.0))
    assert v.answer_decay == pytest.approx(12.0, rel=0.02) and v.answer_decay > np.pi**2
    assert v.log_factor == pytest.approx((0.5 + v.answer_decay) * 2.0)
    assert growth_verdict(0.0, 2.0, model, model.initial(1.0)) is None
    assert growth_verdict(None, 2.0, model, model.initial(1.0)) is None


def test_a_run_is_refused_exactly_when_the_mode_gains_more_than_the_limit():
    p = fs.interval(21)
    model = fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Dirichlet(1.0), "xmax": fs.Dirichlet(0.0)}, scheme="fo-ssph")
    T = model.initial(0.0)  # wall data: the answer keeps its scale, the mode is judged on exp(g t)
    g = 2.0
    edge = math.log(GROWTH_LIMIT) / g  # exp(g t) = 100
    accepted, refused = growth_verdict(g, 0.99 * edge, model, T), growth_verdict(g, 1.01 * edge, model, T)
    assert not accepted.refused and "gain up to x" in accepted.warning
    assert math.exp(accepted.log_factor) == pytest.approx(GROWTH_LIMIT ** 0.99)
    assert refused.refused and refused.warning is None
    assert growing_mode_error(model, accepted, 1.0) is None
    err = growing_mode_error(model, refused, 1.0)
    assert isinstance(err, fs.NumericalError) and "+2 1/s): it would grow by exp(4.65)" in str(err)


def test_the_growth_check_finds_the_rightmost_eigenvalue_of_a_dense_solve():
    # 21 x 21 jittered particles (441 > 300: shift-invert Arnoldi, not a dense solve) have a growing mode
    p = fs.rectangle(21, jitter=0.3, seed=1)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Dirichlet(0.0), "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0)}
    model = fs.HeatModel(p, fs.Material(1.0), walls, scheme="fo-ssph")
    check = GrowthCheck(model)
    assert check.method is None
    idx = np.flatnonzero(model.free)
    rightmost = np.linalg.eigvals(model.linear.toarray()[np.ix_(idx, idx)]).real.max()
    assert rightmost > 1.0 and check.rate() == pytest.approx(rightmost, rel=1e-6)
    assert check.method == "eigenvalues"
    m_matrix = fs.HeatModel(p, fs.Material(1.0), walls, scheme="positive")
    positive = GrowthCheck(m_matrix)
    assert positive.rate(1.0) == 0.0 and positive.method == "M-matrix"  # none possible: nothing searched
    assert np.linalg.eigvals(m_matrix.linear.toarray()[np.ix_(idx, idx)]).real.max() <= 1e-9
