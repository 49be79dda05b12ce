"""Case files: schema validation, conversion to core objects, exact-solution registry, overrides.

The modules are fossph.app.case (CaseFile), .schema, .overrides, .exact_solutions, .examples.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

import fossph as fs
from fossph.app import case as case_module
from fossph.app.case import CaseFile
from fossph.app.examples import example_path, list_examples
from fossph.app.overrides import apply_overrides, dump_toml
from fossph.errors import InputError, NumericalError
from fossph.validate import paper

BASE_1D = """
name = "rod"
scheme.name = "fo-ssph"
[domain]
type = "interval"
n = 21
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 0.0
[boundary.xmax]
type = "dirichlet"
value = 1.0
[time]
end = 0.1
output = [0.05]
"""

BASE_2D = """
[domain]
type = "rectangle"
n = [11, 9]
lower = [0.0, -1.0]
upper = [2.0, 1.0]
[scheme]
name = "fo-ssph"
[material]
k = 2.0
rho = 1.0
cp = 1.0
[initial]
T = "x + y"
[boundary.xmin]
type = "dirichlet"
value = "x + y + t"
[boundary.xmax]
type = "flux"
[boundary.ymin]
type = "robin"
b = 1.5
[boundary.ymax]
type = "convection"
h = "2 + t"
t_inf = 20
[time]
end = 0.01
"""


def case(text=BASE_1D, *overrides) -> CaseFile:
    return CaseFile.from_text(text, "test.toml", "test", list(overrides))


def error(text=BASE_1D, *overrides) -> str:
    with pytest.raises(InputError) as info:
        case(text, *overrides).build()
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_defaults_and_times():
    c = case()
    assert c.name == "rod" and c.dim == 1 and c.n == [21]
    assert (c.scheme, c.kernel, c.integrator) == ("fo-ssph", "cubic", "pc")
    assert c.dt is None and c.safety == 0.9
    assert c.times == (0.05, 0.1)  # end appended
    assert c.output.vtk and c.output.plots and not c.output.animation
    assert c.output.checkpoint_seconds == 300.0 and c.exact is None
    every = BASE_1D.replace("output = [0.05]", "every = 0.025")
    assert case(every).times == (0.025, 0.05, 0.075, 0.1)
    assert "not both" in error(BASE_1D, "time.every=0.025")


def test_spacing_gives_particle_counts_and_must_divide():
    c = case(BASE_2D.replace("n = [11, 9]", "spacing = 0.25"))
    assert c.n == [9, 9]
    assert "domain.spacing: 0.3 does not divide the length 2 of axis x" in error(
        BASE_2D.replace("n = [11, 9]", "spacing = 0.3"))


def test_model_matches_a_hand_built_one():
    """The case file gives the same model (and the same rate) as the Python API."""
    c = case(BASE_2D)
    built = c.build()
    p = fs.rectangle((11, 9), lower=(0.0, -1.0), upper=(2.0, 1.0))
    walls = {"xmin": fs.Dirichlet(lambda x, t: x[:, 0] + x[:, 1] + t), "xmax": fs.Flux(0.0),
             "ymin": fs.Robin(1.5), "ymax": fs.Convection(lambda t: 2 + t, 20.0)}
    ref = fs.HeatModel(p, fs.Material(k=2.0), walls, scheme="fo-ssph")
    np.testing.assert_array_equal(built.model.particles.x, p.x)
    T0 = built.model.initial(built.initial)
    np.testing.assert_allclose(T0, ref.initial(lambda x: x[:, 0] + x[:, 1]), rtol=0, atol=1e-15)
    for t in (0.0, 0.3):
        np.testing.assert_allclose(built.model.rate(t, T0), ref.rate(t, T0), rtol=1e-13, atol=1e-10)


def test_grading_jitter_and_number_density_volume():
    text = BASE_1D.replace("[material]", '[particles]\ngrading = {type = "sine", amplitude = 0.5}\n'
                                         'smoothing = 1.2\nvolume = "number_density"\n[material]')
    p = case(text).particles()
    expect = fs.interval(21, grading=fs.sine_grading(0.5), smoothing=1.2)
    np.testing.assert_array_equal(p.x, expect.x)
    np.testing.assert_allclose(p.volume, fs.number_density_volume(expect))
    j1 = case(BASE_2D, "particles.jitter=0.3").particles()
    j2 = case(BASE_2D, "particles.jitter=0.3").particles()
    np.testing.assert_array_equal(j1.x, j2.x)  # seeded: reproducible (restarts rely on it)
    assert not np.array_equal(j1.x, case(BASE_2D).particles().x)
    mixed = case(BASE_2D, 'particles.grading=[{type="sine", amplitude=0.3}, {type="uniform"}]').particles()
    assert np.unique(np.round(np.diff(np.unique(mixed.x[:, 1])), 12)).size == 1


@pytest.mark.parametrize("k, expected", [
    ("3.0", [3.0, 3.0]),
    ("[1.0, 4.0]", [1.0, 4.0]),
    ("{theta = [1.0, 2.0], beta = 0.5}", [1.0 + 0.5 * 2, 2.0 + 0.5 * 2]),
    ('"1 + T**2"', [5.0, 5.0]),
    ('["2", "T"]', [2.0, 2.0]),
    ("{T = [0, 1, 3], k = [1, 2, 6]}", [4.0, 4.0]),
    ("{T = [0, 4], k = [[1, 5], [2, 2]]}", [3.0, 2.0]),
])
def test_conductivity_forms(k, expected):
    c = case(BASE_2D.replace("k = 2.0", f"k = {k}"))
    m = c.model()
    np.testing.assert_allclose(m.k.values(np.array([2.0, 2.0]))[0], expected)


def test_conductivity_table_range_is_checked():
    text = BASE_2D.replace("k = 2.0", "k = {T = [-5, 10], k = [1, 2]}")
    assert "material.k: the table covers T in [-5, 10]" in error(text)  # t_inf = 20 is outside
    ok = case(text, "boundary.ymax.t_inf=5").build()
    with pytest.raises(NumericalError, match="outside the conductivity table"):
        ok.model.k.values(np.array([11.0]))
    assert "strictly increasing" in error(BASE_2D.replace("k = 2.0", "k = {T = [0, 0], k = [1, 2]}"))


def test_conductivity_positive_over_the_data_range():
    msg = error(BASE_1D.replace("k = 1.0", "k = {theta = 1.0, beta = -2.0}"))
    assert msg.startswith("material.k: k_x(T) = ") and "not positive" in msg


def test_source_forms():
    assert case(BASE_1D).model().source is None
    m = case(BASE_1D, 'source.G="10*x"').model()
    np.testing.assert_allclose(m.source, 10 * m.particles.x[:, 0])  # evaluated once: linear path kept
    assert m.linear is not None
    m = case(BASE_1D, 'source.G="T*t"').model()
    assert callable(m.source)
    np.testing.assert_allclose(m.source_values(2.0, np.ones(21)), 2.0)


def test_space_varying_material_and_errors():
    m = case(BASE_1D, 'material.rho="1 + x"').model()
    np.testing.assert_allclose(m.capacity, 1 + m.particles.x[:, 0])
    assert error(BASE_1D, 'material.cp="x - 0.5"').startswith("material.cp: must be positive")


def test_exact_registry_and_inference():
    c = case(BASE_1D.replace('name = "rod"', 'name = "rod"\nexact = "linear-1d"'))
    x = np.linspace(0, 1, 5)[:, None]
    np.testing.assert_allclose(c.exact(x, 0.05), fs.exact.linear_1d(x[:, 0], 0.05))
    sq = CaseFile.load("square-dirichlet")
    np.testing.assert_allclose(sq.exact(np.array([[0.3, 0.6]]), 0.05),
                               fs.exact.plate(0.3, 0.6, 0.05, t_top=1.0, t_side=1.0, t_init=-1.0))
    nl = CaseFile.load("nonlinear-1d-softening")
    assert nl.exact.steady
    np.testing.assert_allclose(nl.exact(x, 0.5), fs.exact.kirchhoff_steady_1d(x[:, 0], 1.0, -1.0, 0.3))
    bad = BASE_1D.replace('name = "rod"', 'exact = "plate"')
    assert error(bad).startswith("exact: 'plate' is a 2D solution")
    scaled = BASE_1D.replace('name = "rod"', 'exact = "linear-1d"').replace("k = 1.0", "k = 2.0")
    np.testing.assert_allclose(case(scaled).exact(x, 0.05), fs.exact.linear_1d(x[:, 0], 0.1))
    assert "did you mean 'plate'" in error(BASE_1D.replace('name = "rod"', 'exact = "plat"'))
    assert error(BASE_1D.replace('name = "rod"', 'exact = {solution = "linear-1d", D = 1}')).startswith(
        "exact.D: unknown key")


def _gmsh_loads() -> bool:
    try:
        from fossph.shapes.meshfile import gmsh_loads
    except ImportError:  # no meshio
        return False
    return gmsh_loads()


def test_examples_all_load_and_have_descriptions():
    names = list_examples()
    for required in ("plate", "linear-1d", "linear-1d-graded", "square-dirichlet", "square-insulated-top",
                     "nonlinear-1d-softening", "nonlinear-1d-hardening", "nonlinear-1d-mixed", "cube-3d"):
        assert required in names
    for name, description in names.items():
        if ".geo" in example_path(name).read_text() and not _gmsh_loads():
            continue  # a .geo mesh needs the gmsh package (tests/shapes/test_gmsh.py)
        c = CaseFile.load(name)
        assert description and c.name == name and c.probes
        assert tomllib.loads(example_path(name).read_text())["name"] == name


def test_plate_example_is_the_papers_case():
    c = CaseFile.load("plate")
    assert c.n == [81, 81] and c.smoothing == 1.1 and c.dt == 1e-4 and c.diffusivity == 1.0
    assert c.times == paper.TABLE2_TIMES
    for t in paper.TABLE2_TIMES:  # the example's reference row is the paper's FO-SSPH column
        assert c.references["centre"].at(t) == paper.TABLE2["FO-SSPH"][t]
    np.testing.assert_allclose(c.exact(np.array([[0.5, 0.5]]), 1.0), 200.0, atol=1e-5)


def test_overrides_and_toml_round_trip():
    c = case(BASE_2D, "domain.n=5", "scheme.name=sph", "time.output=[0.002, 0.004]", 'initial.T="x*y"')
    assert (c.n, c.scheme, c.times) == ([5, 5], "sph", (0.002, 0.004, 0.01))
    again = CaseFile.from_text(c.text, "case.toml", "test")
    assert again.data == c.data  # the stored text reproduces the effective case
    data = {"a": 1, "b": 0.1, "c": "x \"q\" \u00e9", "d": [1, 2.5], "t": {"k": {"theta": [1.0, 2.0]}},
            "e": {"x": True}, "f": [{"type": "sine", "amplitude": 0.5}], "weird key": {}}
    assert tomllib.loads(dump_toml(data, header="hello\nworld")) == data
    with pytest.raises(InputError, match="expected KEY=VALUE"):
        apply_overrides({}, ["domain.n"])
    with pytest.raises(InputError, match="domain.n is not a table"):
        apply_overrides({"domain": {"n": 3}}, ["domain.n.x=1"])


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"invalid TOML: .*line 2"):
        CaseFile.from_text("[domain]\ntype = \n")
    with pytest.raises(InputError, match="case file .*nope.toml does not exist"):
        CaseFile.load(tmp_path / "nope.toml")
    with pytest.raises(InputError, match="did you mean 'plate'"):
        CaseFile.load("plates")


# -- every class of bad input: one line naming the field ------------------------------------
@pytest.mark.parametrize("edit, expected", [
    # unknown keys and sections, with suggestions
    (("[material]", "[materail]"), "materail: unknown section or key (did you mean 'material'?)"),
    (("k = 1.0", "kk = 1.0"), "material.kk: unknown key (did you mean 'k'?)"),
    (("[time]", "[time]\nintegrater = 'pc'"), "time.integrater: unknown key (did you mean 'integrator'?)"),
    (("[time]", "[time]\nexact = 'linear-1d'"), "time.exact: unknown key (the top-level key 'exact' must come"),
    (('type = "dirichlet"\nvalue = 1.0', 'type = "dirichlet"\nvalu = 1.0'),
     "boundary.xmax.valu: not a key of a 'dirichlet' wall (did you mean 'value'?)"),
    (('type = "dirichlet"\nvalue = 1.0', 'type = "dirichlet"\nh = 1.0'),
     "boundary.xmax.h: not a key of a 'dirichlet' wall (a key of a 'convection' wall)"),
    (("[boundary.xmax]", "[boundary.xmaxx]"), "boundary.xmaxx: unknown wall (did you mean 'xmax'?)"),
    (('type = "interval"', 'type = "intervall"'), "domain.type: unknown value 'intervall' (did you mean 'interval'?)"),
    (('type = "dirichlet"\nvalue = 1.0', 'type = "dirichlett"\nvalue = 1.0'),
     "boundary.xmax.type: unknown value 'dirichlett' (did you mean 'dirichlet'?)"),
    # wrong types
    (("n = 21", 'n = "ten"'), "domain.n: expected an integer, got string 'ten'"),
    (("n = 21", "n = 2.5"), "domain.n: expected an integer, got number 2.5"),
    (("rho = 1.0", "rho = true"), "material.rho: expected a number or an expression string, got boolean true"),
    (("end = 0.1", 'end = "soon"'), "time.end: expected a number, got string 'soon'"),
    (("[time]", "[time]\ndt = 'fast'"), "time.dt: expected a positive number or \"auto\", got string 'fast'"),
    (("output = [0.05]", "output = 0.05"), "time.output: expected an array of times, got number 0.05"),
    (('name = "rod"\nscheme.name = "fo-ssph"', 'scheme = "sph"'), "scheme: expected a table, got string 'sph'"),
    # missing required keys
    (("k = 1.0\n", ""), "material.k: missing (this key is required)"),
    (("end = 0.1\n", ""), "time.end: missing (this key is required)"),
    (('type = "dirichlet"\nvalue = 1.0', 'value = 1.0'), "boundary.xmax.type: missing"),
    (('type = "dirichlet"\nvalue = 1.0', 'type = "dirichlet"'), "boundary.xmax.value: missing"),
    # non-positive material data
    (("k = 1.0", "k = -1.0"), "material.k: must be positive, got -1"),
    (("k = 1.0", "k = 0"), "material.k: must be positive, got 0"),
    (("k = 1.0", "k = {theta = 0.0}"), "material.k.theta: must be positive, got 0"),
    (("k = 1.0", "k = {theta = -1.0, beta = 1.0}"), "material.k.theta: must be positive, got -1"),
    (("k = 1.0", "k = {T = [0, 1], k = [1, -2]}"), "material.k.k[1]: must be positive, got -2"),
    (("rho = 1.0", "rho = 0.0"), "material.rho: must be positive, got 0"),
    (("cp = 1.0", "cp = -4"), "material.cp: must be positive, got -4"),
    (("[particles]" if False else "[material]", "[particles]\nsmoothing = 0\n[material]"),
     "particles.smoothing: must be positive, got 0"),
    # a wall with no condition
    (('[boundary.xmax]\ntype = "dirichlet"\nvalue = 1.0', ""),
     "boundary.xmax: this wall has no boundary condition"),
    # expressions: unknown names, reaching Python
    (("T = 0.0", 'T = "sin(pi*q)"'), "initial.T: name 'q' is not allowed"),
    (("T = 0.0", 'T = "y"'), "initial.T: name 'y' is not allowed"),
    (("T = 0.0", 'T = "t"'), "initial.T: name 't' is not allowed"),
    (("value = 1.0", 'value = "__import__(\'os\').system(\'true\')"'),
     "boundary.xmax.value: attribute access \"__import__('os').system\" is not allowed"),
    (("value = 1.0", 'value = "__import__(\'os\')"'), "boundary.xmax.value: function '__import__' is not allowed"),
    (("value = 1.0", 'value = "\'os\'"'), "boundary.xmax.value: string literal \"'os'\" is not allowed"),
    (("value = 1.0", 'value = "__import__(x)"'), "boundary.xmax.value: function '__import__' is not allowed"),
    (("value = 1.0", 'value = "x.real"'), "boundary.xmax.value: attribute access 'x.real' is not allowed"),
    (("value = 1.0", 'value = "(lambda: 1)()"'), "boundary.xmax.value: call through an expression"),
    (("value = 1.0", 'value = "x[0]"'), "boundary.xmax.value: subscript 'x[0]' is not allowed"),
    (("T = 0.0", 'T = "log(x)"'), "initial.T: expression 'log(x)' gives a non-finite value"),
    # output times outside the run
    (("output = [0.05]", "output = [0.05, 2.0]"), "time.output[1]: 2 is outside the run (0, time.end = 0.1]"),
    (("output = [0.05]", "output = [-0.01]"), "time.output[0]: -0.01 is outside the run"),
    (("output = [0.05]", "output = [0.06, 0.05]"), "time.output: output times must be strictly increasing"),
    # other ranges
    (("[time]", "[probes]\nfar = [3.0]\n[time]"), "probes.far: point [3.0] is outside the domain [0, 1]"),
    (("[time]", "[output]\nanimation = true\n[time]"), "output.animation: animations are drawn for 2D cases"),
    (("[time]", "[output]\ncheckpoint_every = 'often'\n[time]"), "output.checkpoint_every: expected seconds"),
])
def test_bad_input_names_the_field(edit, expected):
    old, new = edit
    assert old in BASE_1D
    msg = error(BASE_1D.replace(old, new, 1))
    assert msg.startswith(expected.split(":")[0] + ":"), msg
    assert expected in msg, msg


def test_checkpoint_every_forms():
    assert case(BASE_1D, "output.checkpoint_every='10 min'").output.checkpoint_seconds == 600.0
    o = case(BASE_1D, "output.checkpoint_every='500 steps'").output
    assert o.checkpoint_steps == 500 and o.checkpoint_seconds is None
    assert case(BASE_1D, "output.checkpoint_every=0").output.checkpoint_seconds is None


def test_the_case_module_exports_its_public_names():
    """app.case's public names; what moved to app.schema / overrides / exact_solutions / examples
    (issue 12) is imported from there, with no alias left here."""
    assert set(case_module.__all__) == {"CaseFile", "OutputOptions", "Reference", "ExactSolution", "EXACT_SOLUTIONS",
                                        "list_examples", "example_path", "dump_toml", "apply_overrides",
                                        "parse_override"}
    assert all(hasattr(case_module, name) for name in case_module.__all__)
    assert not any(hasattr(case_module, old) for old in ("_exact_plate", "_examples_dir", "_choices", "_fail"))

