"""The materials core: regions and interfaces of particle sets, resolving materials on them."""

import numpy as np
import pytest

import fossph as fs
from fossph.materials import MaterialConductivity, regions_from_boxes, split_interface
from fossph.ordering import reorder


def layered(n=31):
    p = fs.interval(n)
    return regions_from_boxes(p, {"a": ([0.0], [1 / 3])})


def test_box_regions_put_an_interface_on_the_lattice_line_with_its_normal():
    p = layered()
    face = p.interfaces["a|rest"]
    assert face.sides == ("a", "rest") and face.twin is None
    np.testing.assert_allclose(p.x[face.index, 0], [1 / 3])
    np.testing.assert_allclose(face.normal, [[1.0]])
    # the interface particle belongs to both regions, every particle to one at least
    assert set(face.index) <= set(p.regions["a"]) & set(p.regions["rest"])
    assert np.union1d(p.regions["a"], p.regions["rest"]).size == p.n


def test_2d_box_interfaces_on_each_inner_face():
    p = regions_from_boxes(fs.rectangle(21), {"chip": ([0.25, 0.25], [0.75, 0.5])})
    face = p.interfaces["chip|rest"]
    x = p.x[face.index]
    on_edge = (np.isclose(x[:, 0], 0.25) | np.isclose(x[:, 0], 0.75) | np.isclose(x[:, 1], 0.25)
               | np.isclose(x[:, 1], 0.5))
    assert on_edge.all() and face.index.size == 2 * 11 + 2 * 6 - 4
    # normals point out of the box
    centre = np.array([0.5, 0.375])
    assert np.all(np.einsum("ij,ij->i", face.normal, x - centre) > 0)


def test_resolve_assigns_every_particle_and_the_sides_of_the_interface():
    p = layered()
    mats = fs.Materials({"copper": fs.Material(k=400.0, rho=2.0, cp=3.0), "steel": fs.Material(k=16.0)},
                        regions={"copper": "a", "steel": "rest"})
    m = mats.resolve(p)
    assert m.count == 2 and m.names == ["copper", "steel"]
    assert np.all(m.material_id[p.x[:, 0] < 1 / 3 - 1e-9] == 0) and np.all(m.material_id[p.x[:, 0] > 0.34] == 1)
    (face,) = m.interfaces
    assert (face.a, face.b, face.h_c) == (0, 1, None)
    C = m.capacity()
    assert C[0] == 6.0 and C[-1] == 1.0 and C[face.face.index[0]] == pytest.approx(3.5)
    k = m.conductivity
    assert isinstance(k, MaterialConductivity) and k.is_constant and k.constant.shape == (p.n, 1)
    assert k.values(np.zeros(p.n))[0, 0] == 400.0 and k.maximum(0.0, 1.0)[-1, 0] == 16.0


def test_region_forms_boxes_functions_masks_and_rest():
    p = fs.rectangle(11)
    left = p.x[:, 0] < 0.45
    for region in (([0.0, 0.0], [0.4, 1.0]), (lambda x: x[:, 0] < 0.45), left, np.flatnonzero(left)):
        m = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=2.0)}, regions={"a": region, "b": "rest"})
        ids = m.resolve(p).material_id
        np.testing.assert_array_equal(ids == 0, left)


def test_k_of_T_per_material():
    p = layered()
    mats = fs.Materials({"a": fs.Material(k=lambda T: 1.0 + T), "b": fs.Material(k=2.0)},
                        regions={"a": "a", "b": "rest"})
    k = mats.resolve(p).conductivity
    assert not k.is_constant
    T = np.full(p.n, 3.0)
    assert k.values(T)[0, 0] == 4.0 and k.values(T)[-1, 0] == 2.0


@pytest.mark.parametrize("kwargs, message", [
    ({"regions": {"a": ([2.0], [3.0]), "b": "rest"}}, "materials.a.region matches no particle"),
    ({"regions": {"a": ([0.0], [0.5]), "b": ([0.4], [1.0])}}, "is claimed by materials 'a' and 'b'"),
    ({"regions": {"a": ([0.0], [0.5]), "b": ([0.7], [1.0])}}, "belongs to no material"),
    ({"regions": {"a": "rest", "b": "rest"}}, "both take region 'rest'"),
    ({"regions": {"a": "core", "b": "rest"}}, "'core' is not a region of the particle set"),
    ({"regions": {"a": ([0.0], [0.5]), "b": "rest"}, "contact": {"x": -1.0}}, "interfaces.x.h_c must be non-negative"),
    ({"regions": {"a": ([0.0], [0.5]), "b": "rest"}, "resistance": {"x": 0.0}}, "interfaces.x.resistance must be positive"),
    ({"regions": {"a": ([0.0], [0.5]), "b": "rest"}, "contact": {"x": 1.0}}, "interfaces.x: not an interface"),
])
def test_bad_material_input_is_one_line_naming_the_field(kwargs, message):
    p = fs.interval(11)
    with pytest.raises(fs.InputError, match=message) as err:
        fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=2.0)}, **kwargs).resolve(p)
    assert "\n" not in str(err.value)


def test_material_with_non_positive_k_is_refused():
    with pytest.raises(fs.InputError, match="theta_x must be positive"):
        fs.Materials({"a": fs.Material(k=-1.0)})


def test_contact_needs_twinned_particles_and_twins_need_contact():
    p = layered()
    mats = {"a": fs.Material(k=1.0), "b": fs.Material(k=2.0)}
    regions = {"a": "a", "b": "rest"}
    with pytest.raises(fs.InputError, match="needs two particles per interface point"):
        fs.Materials(mats, regions, contact={"a|rest": 10.0}).resolve(p)
    q = split_interface(p, "a|rest")
    with pytest.raises(fs.InputError, match="no h_c or resistance"):
        fs.Materials(mats, regions).resolve(q)
    m = fs.Materials(mats, regions, resistance={"a|rest": 0.1}).resolve(q)
    (face,) = m.interfaces
    assert face.h_c == pytest.approx(10.0) and (face.a, face.b) == (0, 1)


def test_split_interface_twins_particles_with_half_volumes_and_walls():
    p = regions_from_boxes(fs.rectangle(11), {"left": ([0.0, 0.0], [0.5, 1.0])})
    q = split_interface(p, "left|rest")
    face = q.interfaces["left|rest"]
    assert q.n == p.n + face.index.size and face.twinned
    np.testing.assert_array_equal(q.x[face.index], q.x[face.twin])
    np.testing.assert_allclose(q.volume[face.index] + q.volume[face.twin], p.volume[face.index])
    assert q.volume.sum() == pytest.approx(p.volume.sum())
    assert not np.isin(face.twin, q.regions["left"]).any() and np.isin(face.twin, q.regions["rest"]).all()
    assert not np.isin(face.index, q.regions["rest"]).any()
    # the copies at the ends of the interface are on the walls ymin / ymax like the originals
    for w in ("ymin", "ymax"):
        assert np.isin(face.twin, q.walls[w].index).sum() == 1


def test_reorder_renumbers_regions_and_interfaces():
    p = split_interface(layered(), "a|rest")
    perm = np.random.default_rng(0).permutation(p.n)
    q = reorder(p, perm)
    inverse = np.argsort(perm)
    face, new = p.interfaces["a|rest"], q.interfaces["a|rest"]
    np.testing.assert_array_equal(new.index, inverse[face.index])
    np.testing.assert_array_equal(new.twin, inverse[face.twin])
    np.testing.assert_array_equal(np.sort(q.regions["a"]), np.sort(inverse[p.regions["a"]]))


def test_bad_interfaces_are_refused_by_particles():
    p = fs.interval(11)
    with pytest.raises(fs.InputError, match="side 'a' is not a region"):
        p.with_regions({}, {"i": fs.Interface(("a", "b"), [3], [[1.0]])})
    with pytest.raises(fs.InputError, match="two different region names"):
        fs.Interface(("a", "a"), [3], [[1.0]])
    with pytest.raises(fs.InputError, match="unit vectors"):
        fs.Interface(("a", "b"), [3], [[2.0]])


def test_one_material_is_the_homogeneous_problem():
    p = fs.rectangle(11)
    bcs = {w: fs.Dirichlet(float(i)) for i, w in enumerate(p.walls)}
    plain = fs.HeatModel(p, fs.Material(k=2.0, cp=3.0), bcs, scheme="positive")
    one = fs.HeatModel(p, fs.Materials({"steel": fs.Material(k=2.0, cp=3.0)}), bcs, scheme="positive")
    assert one.materials is None
    T = np.random.default_rng(2).standard_normal(p.n)
    np.testing.assert_array_equal(one.rate(0.0, T), plain.rate(0.0, T))


def test_schemes_without_materials_refuse_them_in_one_line():
    from fossph.operators.registry import get_scheme, scheme_names

    p = layered()
    bcs = {w: fs.Dirichlet(0.0) for w in p.walls}
    mats = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=2.0)}, regions={"a": "a", "b": "rest"})
    for name in scheme_names():
        if get_scheme(name).capabilities.materials != "none":
            continue
        with pytest.raises(fs.InputError, match=f"scheme '{name}' supports one material only") as err:
            fs.HeatModel(p, mats, bcs, scheme=name)
        assert "\n" not in str(err.value)


def test_a_source_that_jumps_at_the_interface_is_taken_from_both_sides():
    """-k u'' = q in material a (x < 1/2) only, u = 0 at both ends: piecewise quadratic, so positive
    stencils are exact when the interface particle combines both sides' source as its row does."""
    ka, kb, q = 1.0, 10.0, 1.0
    B = 0.25 * q / (ka + kb)
    A = B + 0.25 * q / ka
    p = regions_from_boxes(fs.interval(21), {"a": ([0.0], [0.5])})
    mats = fs.Materials({"a": fs.Material(k=ka), "b": fs.Material(k=kb)}, regions={"a": "a", "b": "rest"})
    model = fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive",
                         source=lambda x, t, T: np.where(x[:, 0] < 0.5, q, 0.0))
    x = p.x[:, 0]
    exact = np.where(x <= 0.5, -q * x**2 / (2 * ka) + A * x, B * (1 - x))
    np.testing.assert_allclose(fs.steady_state(model), exact, rtol=0, atol=1e-12)


def test_efg_refuses_materials_of_different_heat_capacity():
    p = layered()
    bcs = {w: fs.Dirichlet(0.0) for w in p.walls}
    mats = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=2.0, rho=10.0)}, regions={"a": "a", "b": "rest"})
    with pytest.raises(fs.InputError, match="scheme 'efg' needs one heat capacity"):
        fs.HeatModel(p, mats, bcs, scheme="efg")
