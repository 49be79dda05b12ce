"""The paper's cases are defined once (:mod:`fossph.paper_cases`): the shipped examples, ``fossph.cases``
and ``fossph validate`` read that definition, and a change in one place only fails here."""

import dataclasses
import tomllib

import numpy as np
import pytest

import fossph as fs
from fossph import paper_cases
from fossph.app.case import CaseFile
from fossph.app.examples import example_path, list_examples
from fossph.paper_cases import EXAMPLES, LINEAR_1D, NONLINEAR_1D, PLATE, SQUARE_DIRICHLET, SQUARE_INSULATED_TOP
from fossph.validate import config, experiments, paper


def python_case(name: str, scheme: str, **kw) -> fs.cases.Case:
    """The :mod:`fossph.cases` builder call that the shipped example ``name`` stands for."""
    ex = EXAMPLES[name]
    if ex.case is LINEAR_1D:
        grading = fs.sine_grading(ex.grading) if ex.grading else None
        return fs.cases.linear_1d(scheme=scheme, grading=grading, **kw)
    if ex.case is PLATE:
        return fs.cases.plate(scheme=scheme, **kw)
    if ex.case in (SQUARE_DIRICHLET, SQUARE_INSULATED_TOP):
        top = "insulated" if ex.case is SQUARE_INSULATED_TOP else "dirichlet"
        return fs.cases.square_2d(top=top, scheme=scheme, **kw)
    assert ex.case is NONLINEAR_1D and ex.pair is not None
    return fs.cases.nonlinear_1d(*ex.pair, scheme=scheme, **kw)


def assert_same_case(a: fs.cases.Case, b: fs.cases.Case) -> None:
    """Same particles, material, walls (through the rate), initial field, step and output times."""
    pa, pb = a.model.particles, b.model.particles
    for attr in ("x", "volume", "spacing", "h"):
        np.testing.assert_array_equal(getattr(pa, attr), getattr(pb, attr), err_msg=attr)
    assert sorted(pa.walls) == sorted(pb.walls)
    ma, mb = a.model.material, b.model.material
    np.testing.assert_array_equal(np.broadcast_to(ma.rho, (pa.n,)), np.broadcast_to(mb.rho, (pb.n,)))
    np.testing.assert_array_equal(np.broadcast_to(ma.cp, (pa.n,)), np.broadcast_to(mb.cp, (pb.n,)))
    T0a, T0b = a.model.initial(a.initial), b.model.initial(b.initial)
    np.testing.assert_array_equal(T0a, T0b)
    temps = np.linspace(-1.0, 1.0, 7) * max(1.0, float(np.abs(T0a).max()))
    for fa, fb in zip(a.model.k.funcs, b.model.k.funcs, strict=True):  # k(T), per axis
        np.testing.assert_array_equal(np.broadcast_to(fa(temps), temps.shape), np.broadcast_to(fb(temps), temps.shape))
    T = T0a + np.random.default_rng(0).uniform(-0.5, 0.5, pa.n) * max(1.0, float(np.ptp(T0a)))
    for t in (0.0, 0.3):  # the wall values and fluxes enter the rate
        np.testing.assert_array_equal(a.model.rate(t, T), b.model.rate(t, T))
    assert a.dt == b.dt and a.times == b.times


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_is_its_definition(name):
    """Every parameter of a paper example's TOML file is the definition's: both build the same case."""
    ex = EXAMPLES[name]
    small = {"n": 11} if ex.case.dim == 2 else {}  # a smaller lattice keeps this fast; n itself is checked below
    from_file = CaseFile.load(name)
    assert from_file.n == [ex.case.n] * ex.case.dim and from_file.smoothing == ex.case.smoothing
    if small:
        from_file = CaseFile.from_text(from_file.text.replace(f"n = {ex.case.n}", "n = 11"), f"{name}.toml")
    case = from_file.build()
    assert_same_case(case, python_case(name, from_file.scheme, dt=None if ex.case.automatic_dt else ex.case.dt,
                                       **small))
    assert case.times == ex.case.times
    assert case.dt == (None if ex.case.automatic_dt else ex.case.dt)
    if case.exact is not None and (reference := python_case(name, from_file.scheme, **small)).exact is not None:
        x = case.model.particles.x
        np.testing.assert_array_equal(case.exact(x, 0.05), reference.exact(x, 0.05))


def test_every_paper_example_is_listed():
    """A shipped example that cites a case of the paper runs it exactly (EXAMPLES) or is a variant named here."""
    variants = {"plate-fourth"}  # the plate's data on another lattice and scheme: test_plate_fourth_is_the_plate
    for name in list_examples():
        text = example_path(name).read_text()
        if "(paper, case" in tomllib.loads(text)["description"] or "case 3, Table 2" in text:
            assert name in EXAMPLES or name in variants, name


def test_plate_fourth_is_the_plate():
    """plate-fourth.toml: the paper's plate (walls, material, times, Table 2 row) on 11 x 11 particles."""
    c = CaseFile.load("plate-fourth")
    case = c.build()
    same = fs.cases.plate(n=c.n[0], smoothing=c.smoothing, scheme=c.scheme, dt=None)
    assert_same_case(case, same)
    for t in PLATE.times:
        assert c.references["centre"].at(t) == paper.TABLE2["FO-SSPH"][t]


def test_validate_reads_the_definition():
    """fossph validate's models are the fossph.cases models; its sizes and times are the definition's."""
    cfg = config.FULL
    assert (cfg.fig1_n, cfg.fig1_times, cfg.grading_1d) == (LINEAR_1D.n, LINEAR_1D.times, paper_cases.LINEAR_1D_GRADING)
    assert (cfg.square_n, cfg.square_times, cfg.plate_n) == (SQUARE_DIRICHLET.n, SQUARE_DIRICHLET.times, PLATE.n)
    assert cfg.nonlinear_times == NONLINEAR_1D.times
    assert paper.TABLE1_TIMES == LINEAR_1D.times and paper.TABLE2_TIMES == PLATE.times
    pairs = [
        (experiments.linear_1d_model(21), fs.cases.linear_1d(21)),
        (experiments.plate_model(11), fs.cases.plate(11)),
        (experiments.nonlinear_model(-2.0, 3.0, n=21), fs.cases.nonlinear_1d(-2.0, 3.0, n=21, dt=None)),
    ]
    for model, case in pairs:
        assert_same_case(fs.cases.Case("v", model, case.initial, case.dt, case.times), case)


def test_a_changed_definition_is_seen():
    """The check above can fail: one parameter changed in the definition only is caught."""
    from_file = CaseFile.from_text(CaseFile.load("plate").text.replace("n = 81", "n = 11"), "plate.toml").build()
    hotter = dataclasses.replace(PLATE, dirichlet={**PLATE.dirichlet, "ymax": 400.0})
    model = fs.HeatModel(fs.cases.particles(hotter, 11), fs.cases.material(hotter), fs.cases.conditions(hotter),
                         scheme="fo-ssph")
    with pytest.raises(AssertionError):
        assert_same_case(from_file, fs.cases.Case("plate", model, PLATE.initial, PLATE.dt, PLATE.times))
    denser = dataclasses.replace(PLATE, cp=20.0)
    model = fs.HeatModel(fs.cases.particles(denser, 11), fs.cases.material(denser), fs.cases.conditions(denser),
                         scheme="fo-ssph")
    with pytest.raises(AssertionError):
        assert_same_case(from_file, fs.cases.Case("plate", model, PLATE.initial, PLATE.dt, PLATE.times))
