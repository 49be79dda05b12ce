"""The "materials and radiation" section of ``fossph validate``: its particle sets, cases and cells
(the section's numbers in the report are checked in test_validate.py, from the shared quick run)."""

import numpy as np
import pytest

import fossph as fs
from fossph.validate import materials as vm
from fossph.validate.config import QUICK
from fossph.validate.report import _materials_cell


@pytest.mark.parametrize("m", [6, 10])
def test_ring_particles_cover_the_disc_with_an_interface_ring(m):
    a, b = vm.WIRE["a"], vm.WIRE["b"]
    p = vm.ring_particles(a, b, m)
    r = np.linalg.norm(p.x, axis=1)
    assert p.volume.sum() == pytest.approx(np.pi * b**2, rel=1e-12)
    face = p.interfaces["wire|insulation"]
    np.testing.assert_allclose(r[face.index], a, rtol=1e-14)
    np.testing.assert_allclose(np.einsum("ij,ij->i", face.normal, p.x[face.index]) / a, 1.0, rtol=1e-14)
    wire, shell = p.regions["wire"], p.regions["insulation"]
    np.testing.assert_array_equal(np.intersect1d(wire, shell), np.sort(face.index))
    assert np.union1d(wire, shell).size == p.n
    assert np.all(r[wire] <= a * (1 + 1e-12)) and np.all(r[shell] >= a * (1 - 1e-12))
    outer = p.walls["outer"].index
    np.testing.assert_allclose(r[outer], b, rtol=1e-14)
    assert r[0] == 0.0  # the centre particle
    # spacing a / m in the wire, the rings ~ 2 pi r / d particles each
    assert np.all(p.spacing[r < a * 0.999] == pytest.approx(a / m))
    assert face.index.size == round(2 * np.pi * m)


def test_wire_case_materials_source_and_contact():
    q = vm.WIRE["source"]
    p, mats, src, exact = vm.wire_case(10, contact=False)
    m = mats.resolve(p)
    (face,) = m.interfaces
    assert (m.names, face.a, face.b, face.h_c) == (["wire", "insulation"], 0, 1, None)
    idx = face.face.index
    r = np.linalg.norm(p.x, axis=1)
    g = src(p.x, 0.0, np.zeros(p.n))
    assert np.all(g[r < 1.9] == q) and np.all(g[r > 2.1] == 0.0)
    # the model takes the interface particles' source from both sides, weighted as their rows
    model = fs.HeatModel(p, mats, {"outer": fs.Convection(vm.WIRE["h"], 0.0)}, source=src, scheme="positive")
    s = model.source_values(0.0, np.zeros(p.n))
    assert np.all((s[idx] > 0.2 * q) & (s[idx] < 0.8 * q))
    assert exact.centre == pytest.approx(0.8943001, rel=1e-6)
    p, mats, src, exact = vm.wire_case(10, contact=True)
    (face,) = mats.resolve(p).interfaces
    assert face.h_c == vm.WIRE_CONTACT and face.face.twin is not None
    model = fs.HeatModel(p, mats, {"outer": fs.Convection(vm.WIRE["h"], 0.0)}, source=src, scheme="positive")
    s = model.source_values(0.0, np.zeros(p.n))
    assert np.all(s[face.face.index] == q) and np.all(s[face.face.twin] == 0.0)
    assert exact.centre > vm.InsulatedWire(**vm.WIRE).centre


def test_wall_and_contact_cases_put_their_faces_on_particles():
    p, mats, exact = vm.wall_case(21, contact=True)
    m = mats.resolve(p)
    assert [f.h_c for f in m.interfaces] == list(vm.WALL_CONTACT)
    for f in m.interfaces:
        np.testing.assert_allclose(p.x[f.face.index, 0], p.x[f.face.twin, 0])
    np.testing.assert_allclose(sorted(p.x[np.concatenate([f.face.index for f in m.interfaces]), 0]), [0.3, 0.7])
    p, mats, exact = vm.contact_case(101, 1000.0, None)
    m = mats.resolve(p)
    (f,) = m.interfaces
    assert p.x[f.face.index, 0] == pytest.approx([0.0])
    assert m.capacity()[-1] == 1000.0 and exact.contact_temperature == pytest.approx(1 / 1001)


def test_a_refused_case_is_a_cell_not_a_failure():
    cfg = QUICK
    cell = vm.run_wall("no-such-scheme", cfg, {}, contact=False)
    assert set(cell) == {"refused"} and "no-such-scheme" in cell["refused"] and "\n" not in cell["refused"]
    with pytest.raises(fs.InputError) as err:
        fs.HeatModel(fs.interval(5), fs.Material(), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                     scheme="no-such-scheme")
    assert cell["refused"] == " ".join(str(err.value).split())
    assert _materials_cell(cell) == "refused: " + cell["refused"]
    assert _materials_cell({"failed": "NumericalError: x"}) == "failed: NumericalError: x"
    assert _materials_cell({"error": 1.5e-4, "errors": [6e-4, 1.5e-4], "order": 2.0}) == "1.500e-04 (order 2.00)"
    assert _materials_cell({"error": 1e-13, "errors": [1e-13, 1e-13], "order": None}) == (
        "1.000e-13 (round-off at every size)")
