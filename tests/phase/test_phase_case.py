"""Phase change in case files (fossph.app.phase_data): cp tables (TOML arrays, CSV, expressions of T),
latent heat, the one-line errors, and the solidifying-block example."""

import numpy as np
import pytest

import fossph as fs
from fossph.app.case import CaseFile
from fossph.phase import PhaseChangeModel, front_position
from fossph.reference.stefan import two_phase

STEFAN = """
[domain]
type = "interval"
upper = 1.5
n = 61
[material]
k = 0.1
k_liquid = 1.0
rho = 1.0
{cp}
{phase}
[initial]
T = -1.0
[boundary.xmin]
type = "dirichlet"
value = 1.0
[boundary.xmax]
type = "flux"
[time]
end = 1.0
output = [1.0]
[probes]
mid = [0.5]
"""
PURE = "latent_heat = 1.0\nmelting_temperature = 0.0"


def stefan(cp="cp = { T = [-1.0, 1.0], cp = [1.0, 1.0] }", phase=PURE, tmp_path=None) -> CaseFile:
    text = STEFAN.format(cp=cp, phase=phase)
    if tmp_path is None:
        return CaseFile.from_text(text)
    (tmp_path / "case.toml").write_text(text)
    return CaseFile.load(tmp_path / "case.toml")


def test_case_runs_two_phase_neumann():
    cf = stefan()
    built = cf.build()
    assert isinstance(built.model, PhaseChangeModel)
    res = cf.simulation(built).run(cf.times)
    ex = two_phase(1.0, 0.0, -1.0, 1.0, 0.1, 1.0, 1.0, 1.0, 1.0)
    assert front_position(built.model, res.states[-1]) == pytest.approx(ex.front(1.0), rel=0.02)


def test_cp_from_csv_and_expression(tmp_path):
    (tmp_path / "cp.csv").write_text("T,cp\n0,1\n100,3\n")
    m1 = stefan('cp = { csv = "cp.csv" }', tmp_path=tmp_path).build().model
    m2 = stefan('cp = { expression = "1 + T / 50", range = [0.0, 100.0] }').build().model
    for m in (m1, m2):
        assert m.enthalpy(np.array([100.0]))[0] - m.enthalpy(np.array([0.0]))[0] == pytest.approx(200.0 + 1.0)


@pytest.mark.parametrize("cp, phase, text", [
    ("cp = { T = [0.0, 2.0, 1.0], cp = [1.0, 1.0, 1.0] }", PURE, "material.cp: table temperatures must increase"),
    ("cp = 1.0", "latent_heat = 1.0\nsolidus = 2.0\nliquidus = 1.0", "material.liquidus (1) must be above"),
    ("cp = 1.0", "latent_heat = -1.0\nmelting_temperature = 0.0", "material.latent_heat must be >= 0"),
    ("cp = { T = [0.0] }", PURE, "material.cp: a cp table is"),
])
def test_bad_phase_data_one_line_errors(cp, phase, text):
    with pytest.raises(fs.InputError) as err:
        stefan(cp, phase).build()
    assert text in str(err.value) and "\n" not in str(err.value)


def test_solidifying_block_example_checks_and_runs():
    cf = CaseFile.load("solidifying-block", overrides=["time.end=20.0", "time.output=[5.0, 20.0]"])
    built = cf.build()
    res = cf.simulation(built).run(cf.times)
    f0 = built.model.liquid_fraction(built.model.initial(cf.initial_value()))
    f = built.model.liquid_fraction(res.states[-1])
    assert f0.sum() > 100 and f.sum() < 0.05 * f0.sum()  # it solidified (measured 117 -> 0.58 at 20 s)


def test_solidifying_block_conserves_the_heat_crossing_the_mould_wall(tmp_path):
    """The example's summary balances its energy (FO-SSPH's harmonic-mean pairs conserve across the
    interface: measured 1.5e-4 relative over the whole run, the step rule's error on convection walls)."""
    import json

    from fossph.cli import main

    out = tmp_path / "run"
    assert main(["run", "solidifying-block", "-q", "-o", str(out), "--set", "time.end=20.0",
                 "--set", "time.output=[5.0, 20.0]"]) == 0
    balance = json.loads((out / "summary.json").read_text())["energy_balance"]
    assert balance["stored_change"] < 0 and abs(balance["relative_imbalance"]) < 1e-3
