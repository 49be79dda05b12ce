"""The one table of wall conditions: registration, what BoundarySet accepts, the case-file types
and keys read from it, and the ``plugins`` hook of case files."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from helpers import rod_case

import fossph as fs
from fossph.app.case import CaseFile
from fossph.app.schema import boundary_keys
from fossph.boundary import AffineCondition, BoundarySet, Condition, condition_types, register_condition
from fossph.conditions import base
from fossph.errors import InputError

CASE = rod_case(11, 0.1, head="{plugins}", xmax="{wall}")


@pytest.fixture
def table():
    """The registry as it was before the test (registrations in a test do not leak)."""
    saved = dict(base._TYPES)
    yield
    base._TYPES.clear()
    base._TYPES.update(saved)


@dataclass(frozen=True)
class Ambient(AffineCondition):
    """A test wall: ``q.n = c (T - t_ref)``."""

    c: float
    t_ref: float = 0.0
    type_name = "test-ambient"
    keys = ("c", "t_ref")
    required = ("c",)

    def affine(self, x, t):
        return -self.c * self.t_ref, self.c

    @classmethod
    def from_case(cls, read):
        c = read.number("c")
        if c < 0:
            raise read.fail("c", f"must not be negative, got {c:g}")
        return cls(c, read.number("t_ref", 0.0))


def test_the_built_in_conditions_are_registered_with_their_case_keys():
    assert list(condition_types())[:5] == ["dirichlet", "flux", "robin", "convection", "variable-convection"]
    assert boundary_keys()["convection"] == ("type", "h", "t_inf")
    assert boundary_keys()["variable-convection"] == ("type", "h0", "h1", "t_inf")
    assert condition_types()["dirichlet"].held and not condition_types()["variable-convection"].linear


def test_registration_is_checked(table):
    with pytest.raises(InputError, match="not a subclass"):
        register_condition(dict)  # type: ignore[arg-type]

    class Nameless(Condition):
        pass

    with pytest.raises(InputError, match="no type_name"):
        register_condition(Nameless)

    class Taken(AffineCondition):
        type_name = "convection"

    with pytest.raises(InputError, match="taken by fossph.conditions.affine.Convection"):
        register_condition(Taken)

    class Typed(AffineCondition):
        type_name = "typed"
        keys = ("type", "a")

    with pytest.raises(InputError, match="must not name 'type'"):
        register_condition(Typed)
    assert register_condition(Ambient) is Ambient and register_condition(Ambient) is Ambient  # again: no-op
    assert condition_types()["test-ambient"] is Ambient


def test_boundary_set_accepts_registered_conditions_only(table):
    p = fs.interval(6)
    with pytest.raises(InputError, match="its class is not registered"):
        BoundarySet(p, {"xmin": fs.Dirichlet(0.0), "xmax": Ambient(1.0)})
    with pytest.raises(InputError, match=r"wall 'xmax': 3.0 is not a boundary condition$"):
        BoundarySet(p, {"xmin": fs.Dirichlet(0.0), "xmax": 3.0})  # type: ignore[dict-item]
    register_condition(Ambient)
    b = BoundarySet(p, {"xmin": fs.Dirichlet(0.0), "xmax": Ambient(2.0, 0.5)})
    a, beta = b.entry_coefficients(0.0)
    assert np.allclose(a, -1.0) and np.allclose(beta, 2.0) and not b.nonlinear
    # the same problem as the built-in convective wall, bit for bit
    T0 = np.linspace(0.0, 1.0, p.n)
    m1 = fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": Ambient(2.0, 0.5)}, scheme="fo-ssph")
    m2 = fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Convection(2.0, 0.5)}, scheme="fo-ssph")
    assert np.array_equal(m1.rate(0.0, T0), m2.rate(0.0, T0))


def test_case_file_reads_a_registered_type_with_the_usual_messages(table):
    register_condition(Ambient)
    c = CaseFile.from_text(CASE.format(plugins="", wall='type = "test-ambient"\nc = 2.0'), "t.toml")
    assert c.conditions["xmax"] == Ambient(2.0, 0.0)
    assert "test-ambient" in boundary_keys()

    def error(wall):
        with pytest.raises(InputError) as info:
            CaseFile.from_text(CASE.format(plugins="", wall=wall), "t.toml")
        return str(info.value)

    assert error('type = "test-ambient"\nc = -1.0') == "boundary.xmax.c: must not be negative, got -1"
    assert error('type = "test-ambient"').startswith("boundary.xmax.c: missing")
    assert error('type = "test-ambient"\nc = 1.0\nh = 2.0').startswith(
        "boundary.xmax.h: not a key of a 'test-ambient' wall (a key of a 'convection' wall)")
    assert error('type = "variable-convection"\nh0 = 1.0\nh1 = 0.1') .startswith("boundary.xmax.t_inf: missing")
    nl = CaseFile.from_text(CASE.format(plugins="", wall='type = "variable-convection"\nh0 = 1\nh1 = "0.1*t"\n'
                                                        't_inf = 2'), "t.toml").conditions["xmax"]
    assert isinstance(nl, fs.VariableConvection) and nl.h0 == 1.0 and nl.h1(2.0) == pytest.approx(0.2)


PLUGIN = '''
from dataclasses import dataclass
from fossph.boundary import AffineCondition, register_condition


@dataclass(frozen=True)
class Cooling(AffineCondition):
    c: float
    type_name = "test-cooling"
    keys = ("c",)
    required = ("c",)

    def affine(self, x, t):
        return 0.0, self.c

    @classmethod
    def from_case(cls, read):
        return cls(read.number("c"))


register_condition(Cooling)
'''


def test_plugins_are_imported_before_the_case_is_read(table, tmp_path, monkeypatch):
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "walls_plugin_a.py").write_text(PLUGIN)
    case = tmp_path / "cases" / "rod.toml"
    case.write_text(CASE.format(plugins='plugins = ["walls_plugin_a.py"]', wall='type = "test-cooling"\nc = 3.0'))
    monkeypatch.chdir(tmp_path)  # relative to the case file, not the working directory
    c = CaseFile.load(case)
    assert type(c.conditions["xmax"]).__name__ == "Cooling" and c.conditions["xmax"].c == 3.0
    CaseFile.load(case)  # a second load imports nothing again (and registers nothing twice)
    # a module name
    pkg = tmp_path / "pkgroot" / "mywalls"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "cooling.py").write_text(PLUGIN.replace("test-cooling", "test-cooling-2"))
    monkeypatch.syspath_prepend(str(tmp_path / "pkgroot"))
    text = CASE.format(plugins='plugins = ["mywalls.cooling"]', wall='type = "test-cooling-2"\nc = 1.0')
    assert CaseFile.from_text(text, "t.toml").conditions["xmax"].c == 1.0


@pytest.mark.parametrize("plugins,message", [
    ('"walls.py"', "plugins: expected an array of file paths or module names, got string 'walls.py'"),
    ('[1]', "plugins[0]: expected a file path or a module name, got number 1"),
    ('["no_such_plugin_file.py"]', "plugins[0]: plugin file 'no_such_plugin_file.py' not found"),
    ('["math", "no_such_fossph_module"]', "plugins[1]: no module named 'no_such_fossph_module'"),
    ('["broken_plugin.py"]', "plugins[0]: importing "),
])
def test_bad_plugins_name_the_entry(plugins, message, tmp_path, monkeypatch):
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('bad\\nthing')\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as info:
        CaseFile.from_text(CASE.format(plugins=f"plugins = {plugins}", wall='type = "flux"'), "t.toml")
    msg = str(info.value)
    assert msg.startswith(message) and "\n" not in msg, msg
    if "broken" in plugins:
        assert msg.endswith("failed: RuntimeError: bad thing"), msg


def test_data_range_reads_the_conditions(table):
    from fossph.stability.step import DataRange

    p = fs.interval(6)

    def data_range(wall):
        model = fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(1.0), "xmax": wall}, scheme="fo-ssph")
        dr = DataRange.of(model, model.initial(2.0), 0.0)
        return None if dr is None else (dr.lo, dr.hi)

    assert data_range(fs.VariableConvection(1.0, 0.1, 3.0)) == (1.0, 3.0)  # T_inf imposed
    assert data_range(fs.Robin(0.5)) == (0.0, 2.0)  # relaxes towards 0
    assert data_range(fs.Flux(0.0)) == (1.0, 2.0)
    assert data_range(fs.Flux(1.0)) is None  # adds heat: no maximum principle

    @dataclass(frozen=True)
    class Heater(AffineCondition):
        type_name = "test-heater"

        def affine(self, x, t):
            return -1.0, 0.0

        def ambient(self, t):
            return None

    register_condition(Heater)
    assert data_range(Heater()) is None
