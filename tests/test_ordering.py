"""Space-filling-curve orderings (fossph.ordering)."""

import numpy as np
import pytest

import fossph as fs
from fossph import ordering


def test_hilbert_curve_on_a_4x4_grid_visits_neighbours_only():
    x = np.array([[i, j] for i in range(4) for j in range(4)], dtype=float)
    path = x[ordering.hilbert_order(x)]
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)  # each step moves to a grid neighbour
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [3, 0]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("curve", ordering.CURVES)
def test_orders_are_permutations_and_restore_locality(dim, curve):
    p = fs.block(12 if dim == 3 else 40, dim=dim, smoothing=1.2)
    shuffled = ordering.reorder(p, np.random.default_rng(0).permutation(p.n))
    perm = ordering.space_filling_order(shuffled.x, curve)
    assert np.array_equal(np.sort(perm), np.arange(p.n))
    sorted_p = ordering.reorder(shuffled, perm)
    pairs = fs.gradient_operator(shuffled).pairs
    pairs_sorted = fs.gradient_operator(sorted_p).pairs
    limit = 0.1 if dim == 2 else 0.25  # 12^3 is small: curve jumps weigh more
    assert ordering.locality(pairs_sorted.i, pairs_sorted.j) < limit * ordering.locality(pairs.i, pairs.j)


def test_reordered_particles_give_the_same_temperatures():
    p = fs.rectangle(15, smoothing=1.2)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(3.0, 2.0), "ymin": fs.Flux(0.5), "ymax": fs.Robin(0.7)}
    perm = ordering.hilbert_order(p.x)
    q = ordering.reorder(p, perm)
    a = fs.Simulation(fs.HeatModel(p, fs.Material(1.0), walls, scheme="fo-ssph"), 0.0, dt=1e-4).run([0.01]).at(0.01)
    b = fs.Simulation(fs.HeatModel(q, fs.Material(1.0), walls, scheme="fo-ssph"), 0.0, dt=1e-4).run([0.01]).at(0.01)
    assert np.allclose(b, a[perm], rtol=1e-12, atol=1e-12)


def test_bad_permutation_and_curve_are_refused():
    p = fs.interval(5)
    with pytest.raises(fs.InputError, match="permutation"):
        ordering.reorder(p, [0, 0, 1, 2, 3])
    with pytest.raises(fs.InputError, match="curve"):
        ordering.space_filling_order(p.x, "peano")
