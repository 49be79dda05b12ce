"""Several materials in case files: ``[materials.NAME]`` (regions: rest, a shapes region, a box, an
expression), ``[interfaces.NAME]`` (h_c or resistance), their one-line errors, the outputs (check
lines, the VTK material id, summary.json, fossph.load) and the refusal of MPI runs.

The modules are fossph.app.case (CaseFile) and fossph.app.material_regions; the core they build on
is fossph.materials (tests/test_materials_core.py).
"""

from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

import fossph as fs
from fossph.app.case import CaseFile
from fossph.app.check import material_lines
from fossph.app.examples import example_path
from fossph.app.observers import material_fields
from fossph.app.run import materials_summary
from fossph.errors import InputError
from fossph.io.vtk import VTKSeries
from fossph.materials import Materials
from fossph.operators.registry import get_scheme

# a 1 x 0.5 plate, 21 x 11 particles (d = 0.05): copper on the left half (a box), steel the rest
TWO = """
name = "two"
[domain]
type = "rectangle"
upper = [1.0, 0.5]
n = [21, 11]
[materials.copper]
k = 100.0
rho = 1.0
cp = 2.0
region = {box = [[0.0, 0.0], [0.5, 0.5]]}
[materials.steel]
k = 10.0
rho = "1 + x"
cp = 1.0
region = "rest"
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 100.0
[boundary.xmax]
type = "dirichlet"
value = 0.0
[boundary.ymin]
type = "flux"
value = 0.0
[boundary.ymax]
type = "flux"
value = 0.0
[time]
end = 1.0
[probes]
c = [0.5, 0.25]
"""

BOX = 'region = {box = [[0.0, 0.0], [0.5, 0.5]]}'
CONTACT = '\n[interfaces."copper|steel"]\nresistance = 0.01\n'



def case(text: str, *overrides: str) -> CaseFile:
    return CaseFile.from_text(text, overrides=overrides)


def error(text: str, *overrides: str) -> str:
    with pytest.raises(InputError) as info:
        c = case(text, *overrides)
        p = c.particles()
        m, _ = c.material_and_source(p)
        m.resolve(p)
    message = str(info.value)
    assert "\n" not in message
    return message


def resolved(c: CaseFile):
    p = c.particles()
    m, _ = c.material_and_source(p)
    assert isinstance(m, Materials)
    return p, m.resolve(p)


# --------------------------------------------------------------------------- parsing and resolution
def test_box_and_rest_lay_the_materials_on_the_lattice():
    c = case(TWO)
    assert [e.name for e in c.material_entries] == ["copper", "steel"]
    assert [e.region.kind for e in c.material_entries] == ["box", "rest"]
    assert c.diffusivity is None and c.contact == {}
    p, mm = resolved(c)
    assert p.n == 21 * 11 and mm.names == ["copper", "steel"]
    assert list(p.interfaces) == ["copper|steel"]          # named from its two materials
    face = p.interfaces["copper|steel"]
    np.testing.assert_allclose(p.x[face.index, 0], 0.5)    # the joint: the lattice line x = 0.5
    assert face.index.size == 11 and face.twin is None       # perfect contact: shared particles
    np.testing.assert_allclose(face.normal, [[1.0, 0.0]] * 11)
    left = p.x[:, 0] <= 0.5 + 1e-9
    assert np.array_equal(mm.material_id, np.where(left, 0, 1))
    (iface,) = mm.interfaces
    assert (iface.name, mm.names[iface.a], mm.names[iface.b], iface.h_c) == ("copper|steel", "copper", "steel", None)
    # per-material rho c_p, the steel's varying with x; shared joint particles take the mean of both sides
    C = mm.capacity()
    inner = p.x[:, 0] < 0.5 - 1e-9
    np.testing.assert_allclose(C[inner], 2.0)
    right = p.x[:, 0] > 0.5 + 1e-9
    np.testing.assert_allclose(C[right], 1.0 + p.x[right, 0])
    np.testing.assert_allclose(C[face.index], 0.5 * (2.0 + 1.5))
    np.testing.assert_allclose(mm.conductivity.constant[:, 0], np.where(left, 100.0, 10.0))


@pytest.mark.parametrize("name", ["copper|steel", "steel|copper"])
def test_a_contact_resistance_twins_the_interface(name):
    c = case(TWO + CONTACT.replace("copper|steel", name))
    assert c.contact == {name: pytest.approx(100.0)}       # h_c = 1 / R
    p, mm = resolved(c)
    face = p.interfaces["copper|steel"]
    assert p.n == 21 * 11 + 11 and face.twin is not None     # a second particle per joint point, side b
    np.testing.assert_array_equal(p.x[face.twin], p.x[face.index])
    np.testing.assert_allclose(p.volume[face.index] + p.volume[face.twin], 0.05 ** 2)
    (iface,) = mm.interfaces
    assert iface.h_c == pytest.approx(100.0)
    assert np.all(mm.material_id[face.index] == 0) and np.all(mm.material_id[face.twin] == 1)
    # the twins of the wall particles of the joint are on the walls too
    assert np.isin(face.twin, p.walls["ymin"].index).sum() == 1


def test_h_c_and_the_stored_case_round_trip():
    c = case(TWO + '\n[interfaces."copper|steel"]\nh_c = 0.0\n', "materials.copper.k=50")
    assert c.contact == {"copper|steel": 0.0}               # an insulating joint is allowed
    assert c.material_entries[0].conductivity.constant[0] == 50.0
    again = CaseFile.from_text(c.text, "case.toml", "two")
    assert again.data == c.data and again.contact == c.contact


def test_expression_regions_and_anisotropic_and_k_of_T():
    text = TWO.replace('region = {box = [[0.0, 0.0], [0.5, 0.5]]}', 'region = "x < 0.3 or y > 0.4"').replace(
        "k = 100.0", 'k = ["100 + T", 50.0]')
    c = case(text)
    assert c.material_entries[0].region.kind == "inside"
    p, mm = resolved(c)
    assert p.interfaces == {}                               # no interface particles: the boundary is smeared
    inside = (p.x[:, 0] < 0.3) | (p.x[:, 1] > 0.4)
    assert np.array_equal(mm.material_id, np.where(inside, 0, 1))
    k = mm.conductivity.values(np.full(p.n, 20.0))
    np.testing.assert_allclose(k[inside], [[120.0, 50.0]] * int(inside.sum()))
    np.testing.assert_allclose(k[~inside], 10.0)


def test_one_material_in_materials_is_the_homogeneous_problem():
    head, tail = TWO.split("[materials.steel]")
    text = head.replace(BOX, 'region = "rest"') + "[initial]" + tail.split("[initial]", 1)[1]
    model = case(text).model()
    assert model.materials is None and model.k.constant.tolist() == [100.0, 100.0]
    np.testing.assert_allclose(model.capacity, 2.0)


def test_k_of_T_is_checked_per_material_over_the_temperatures():
    c = case(TWO.replace("k = 10.0", 'k = "1 - T / 50"'))
    p, mm = resolved(c)
    model = SimpleNamespace(k=mm.conductivity, temperature_range=lambda T0, t: (0.0, 100.0))
    with pytest.raises(InputError, match=r"^materials\.steel\.k: k_x\(T\) = 0 is not positive at T = 50, within"):
        c.check_conductivity_range(model, np.zeros(p.n))


# --------------------------------------------------------------------------- bad input, one line each


@pytest.mark.parametrize("edit, message", [
    ((BOX, 'region = {box = [[2.0, 0.0], [3.0, 0.5]]}'), "materials.copper.region: the box [2.0, 0.0] - [3.0, 0.5] "
                                                         "matches no particle"),
    ((BOX, 'region = "x > 5"'), "materials.copper.region matches no particle"),
    ((BOX, 'region = "core"'), "materials.copper.region: 'core' is not a region of the domain: a rectangle "
                               "domain has no named regions"),
    (('region = "rest"', 'region = {box = [[0.4, 0.0], [1.0, 0.5]]}'),
     "materials.steel.region: particle 88 at (0.4, 0) is claimed by materials 'copper' and 'steel' (their boxes "
     "overlap)"),
    ((BOX, 'region = "x <= 0.6"'), None),  # with the next edit: two expressions claiming x in [0.4, 0.6]
    (("k = 100.0", "k = -1.0"), "materials.copper.k: must be positive, got -1"),
    (("k = 100.0", "k = [100.0, 0.0]"), "materials.copper.k[1]: must be positive, got 0"),
    (("k = 100.0", "k = {theta = -2.0}"), "materials.copper.k.theta: must be positive, got -2"),
    (("cp = 2.0", "cp = 0.0"), "materials.copper.cp: must be positive, got 0.0"),
    (('rho = "1 + x"', 'rho = "1 - 2 * x"'), "materials.steel.rho: must be positive; expression '1 - 2 * x' gives"),
    (("[materials.steel]", "[material]\nk = 1.0\nrho = 1.0\ncp = 1.0\n[materials.steel]"),
     "materials: give either [material] (one material) or [materials.NAME] tables (several), not both"),
    (("k = 10.0\n", "k = 10.0\nkk = 1\n"),
     "materials.steel.kk: unknown key (did you mean 'k'?); allowed: rho, cp, k, region, latent_heat, "
     "melting_temperature, solidus, liquidus, k_liquid"),
    (('region = "rest"', ""), "materials.steel.region: missing (this key is required)"),
    ((BOX, 'region = "rest"'), "materials.steel.region: 'rest' is the region of material 'copper' already"),
    ((BOX, "region = 3"), "materials.copper.region: expected \"rest\", a region name, {box = [[...], [...]]} or an "
                          "expression in x, y, got number 3"),
    ((BOX, 'region = "1 < 2"'), "materials.copper.region: the expression '1 < 2' does not depend on the coordinates"),
    ((BOX, 'region = {box = [[0.5, 0.0], [0.5, 0.5]]}'), "materials.copper.region.box: the upper corner must be "
                                                         "above the lower one on axis x"),
    ((BOX, 'region = {box = [[0.0], [0.5, 0.5]]}'), "materials.copper.region.box: the lower corner needs 2 "
                                                    "coordinates (x, y)"),
    ((BOX, 'region = {lower = [0.0, 0.0]}'), "materials.copper.region.lower: a region table has the one key box"),
    (("[materials.copper]", "[materials.rest]"), "materials.rest: a material name must be letters, digits"),
    (("[materials.steel]", '[interfaces."copper|steel"]\nh_c = -1.0\n[materials.steel]'),
     "interfaces.copper|steel.h_c: must not be negative, got -1.0"),
    (("[materials.steel]", '[interfaces."copper|steel"]\nresistance = 0.0\n[materials.steel]'),
     "interfaces.copper|steel.resistance: must be positive, got 0.0"),
    (("[materials.steel]", '[interfaces."copper|steel"]\nresistance = 1.0\nh_c = 1.0\n[materials.steel]'),
     "interfaces.copper|steel: give the contact conductance h_c [W/(m^2 K)] or the contact resistance "
     "resistance [m^2 K/W], not both"),
    (("[materials.steel]", '[interfaces.joint]\nh_c = 1.0\n[materials.steel]'),
     "interfaces.joint: not an interface of the particle set; interfaces: copper|steel"),
    (("[materials.steel]", '[interfaces."copper|stel"]\nh_c = 1.0\n[materials.steel]'),
     "interfaces.copper|stel: not an interface of the particle set (did you mean 'copper|steel'?); "
     "interfaces: copper|steel"),
])
def test_bad_materials_are_one_line_errors_naming_the_field(edit, message):
    text = TWO.replace(*edit)
    if message is None:  # two expression regions that overlap
        text = text.replace('region = "rest"', 'region = "x >= 0.4"')
        message = "materials.steel.region: particle 88 at (0.4, 0) is claimed by materials 'copper' and 'steel'"
    assert error(text).startswith(message)


def test_mixing_boxes_and_expressions_on_a_lattice_and_a_missing_section():
    text = TWO.replace('region = "rest"', 'region = "x > 0.7"') + \
        '[materials.rest_of_it]\nk = 1.0\nrho = 1.0\ncp = 1.0\nregion = "rest"\n'
    assert error(text).startswith("materials.steel.region: an expression region cannot share a rectangle domain "
                                  "with box regions (material 'copper')")
    bare = TWO.split("[materials.copper]")[0] + "[initial]" + TWO.split("[initial]", 1)[1]
    assert error(bare).startswith("material: missing (this section is required; or give several materials")
    one = bare.replace("[initial]", "[material]\nk = 1.0\nrho = 1.0\ncp = 1.0\n[interfaces.a]\nh_c = 1.0\n[initial]")
    assert error(one).startswith("interfaces: interfaces are between several materials")
    assert error(bare.replace("[initial]", "[materials]\n[initial]")).startswith(
        "materials: give at least one [materials.NAME] table")


def test_an_unknown_region_of_a_shapes_domain_lists_the_regions():
    pytest.importorskip("shapely")
    polygon = TWO.split("[materials.copper]")[0].replace(
        'type = "rectangle"\nupper = [1.0, 0.5]\nn = [21, 11]',
        'type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1], [0, 1]]\nnames = "outer"\nspacing = 0.1')
    text = polygon + ('[materials.wire]\nk = 1.0\nrho = 1.0\ncp = 1.0\nregion = "core"\n'
                      '[initial]\nT = 0.0\n[boundary.outer]\ntype = "dirichlet"\nvalue = 0.0\n[time]\nend = 1.0\n')
    # checked before generation where the domain's regions are known, else on the particles
    assert re.match(r"materials\.wire\.region: 'core' is not a region of the (domain; regions: none|particle set "
                    r"\(regions: none\))$", error(text))


def test_mpi_runs_refuse_several_materials():
    from fossph.parallel.ranks import MPIRanks

    ranks = MPIRanks(SimpleNamespace(rank=0, size=2))
    with pytest.raises(InputError, match=r"^materials: parallel runs support one material \(\[material\]\); this "
                                         r"case has \[materials.NAME\] tables \(copper, steel\): run it serially"):
        ranks.build(case(TWO), lambda name: None)


# --------------------------------------------------------------------------- outputs
def test_outputs_name_the_materials_and_interfaces():
    p, mm = resolved(case(TWO + CONTACT))
    model = SimpleNamespace(materials=mm, spec=get_scheme("positive"), scheme="positive")
    fields = material_fields(model)
    assert fields["material"].dtype == np.int32 and np.array_equal(fields["material"], mm.material_id)
    summary = materials_summary(model)
    assert summary["materials"] == {"copper": 11 * 11, "steel": 10 * 11 + 11}
    assert summary["interfaces"] == {"copper|steel": {"materials": ["copper", "steel"], "points": 11,
                                                       "h_c": pytest.approx(100.0)}}
    json.dumps(summary)  # summary.json can hold it
    lines = material_lines(model)
    assert lines[:3] == mm.describe() and lines[0].startswith("material 'copper': 121 particles")
    assert lines[2].startswith("interface 'copper|steel': copper | steel, 11 points, contact conductance h_c = 100")
    assert lines[3].startswith("scheme positive: ")
    one = SimpleNamespace(materials=None)
    assert material_fields(one) == {} and materials_summary(one) == {} and material_lines(one) == []


def test_load_reads_the_material_field(tmp_path):
    x = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    series = VTKSeries(tmp_path, "fields")
    series.write(0.5, x, {"temperature": np.array([1.0, 2.0, 3.0]), "material": np.array([0, 1, 1], np.int32)})
    (tmp_path / "summary.json").write_text(json.dumps({"dim": 2, "materials": {"a": 1, "b": 2}}))
    r = fs.load(tmp_path)
    assert r.material.tolist() == [0, 1, 1] and r.summary["materials"] == {"a": 1, "b": 2}


# --------------------------------------------------------------------------- examples and the run path
def test_two_material_plate_example_parses():
    c = CaseFile.load("two-material-plate")
    assert [e.name for e in c.material_entries] == ["aluminium", "steel"]
    assert c.contact == {"aluminium|steel": pytest.approx(1e4)}
    p, mm = resolved(c)
    (iface,) = mm.interfaces
    assert (iface.name, iface.face.index.size, iface.h_c) == ("aluminium|steel", 11, pytest.approx(1e4))


def test_two_material_plate_runs_to_the_exact_steady_state(tmp_path, capsys):
    """The example end to end: check, run, summary, VTK material id, fossph.load; the steady probes
    within 0.1% of the piecewise-linear exact solution with the jump q R at the joint."""
    from fossph.cli import main

    assert main(["check", "two-material-plate"]) == 0
    printed = capsys.readouterr().out
    assert "  materials   material 'aluminium': 121 particles" in printed
    assert "interface 'aluminium|steel': aluminium | steel, 11 points, contact conductance h_c = 10000" in printed
    out = tmp_path / "run"
    assert main(["run", "two-material-plate", "-o", str(out), "--quiet"]) == 0
    r = fs.load(out)
    assert r.summary["materials"] == {"aluminium": 121, "steel": 121}
    assert r.summary["interfaces"]["aluminium|steel"]["h_c"] == pytest.approx(1e4)
    assert r.material is not None and np.array_equal(np.bincount(r.material), [121, 121])
    q = 100.0 / (0.05 / 200.0 + 1e-4 + 0.05 / 50.0)
    exact = {"aluminium": 100.0 - q * 0.025 / 200.0, "steel": q * 0.025 / 50.0}
    for name, value in exact.items():
        assert math.isclose(r.probes[name][-1], value, rel_tol=1e-3), (name, r.probes[name][-1], value)


WIRE_CENTRE = 5 * 2**2 / (4 * 101) * (1 + 2 * (101 / 11) * math.log(3 / 2) + 2 * 101 / (3 * 7))


def test_insulated_wire_example_parses():
    """The wire: two regions of an assembly domain, one interface on r = 2 (perfect contact), the
    source q = 5 in the core, half of it on the shared joint particles."""
    pytest.importorskip("shapely")
    c = CaseFile.load("insulated-wire")
    assert [(e.name, e.region.kind, e.region.name) for e in c.material_entries] == [
        ("wire", "name", "core"), ("insulation", "name", "insulation")]
    p, mm = resolved(c)
    (iface,) = mm.interfaces
    assert (iface.name, mm.names[iface.a], mm.names[iface.b], iface.h_c) == ("core|insulation", "wire",
                                                                               "insulation", None)
    r = np.hypot(p.x[:, 0], p.x[:, 1])
    np.testing.assert_allclose(r[iface.face.index], 2.0, atol=1e-3)
    assert np.all(mm.material_id[r < 1.99] == 0) and np.all(mm.material_id[r > 2.01] == 1)
    model = c.model(p)  # G(x): evaluated once, the interface particles' from both sides of the joint
    source = model.source
    assert np.all((source[iface.face.index] > 1.0) & (source[iface.face.index] < 4.0))
    assert np.all(source[r < 1.99] == 5.0) and np.all(source[r > 2.01] == 0.0)
    assert c.references["centre"].values == (pytest.approx(WIRE_CENTRE, abs=1e-4),)
    text = example_path("insulated-wire").read_text().replace('region = "core"', 'region = "cor"')
    with pytest.raises(InputError, match=r"^materials\.wire\.region: 'cor' is not a region of the domain \(did you "
                                         r"mean 'core'\?\); regions: core, insulation$"):
        CaseFile.from_text(text)


def test_insulated_wire_reaches_the_centre_temperature(tmp_path):
    """The example's steady centre temperature within 1% of the closed form at its spacing a / 8."""
    from fossph.cli import main

    out = tmp_path / "wire"
    assert main(["run", "insulated-wire", "-o", str(out), "--quiet"]) == 0
    r = fs.load(out)
    assert set(r.summary["materials"]) == {"wire", "insulation"}
    assert math.isclose(r.probes["centre"][-1], WIRE_CENTRE, rel_tol=1e-2), r.probes["centre"][-1]
