"""Case 1 of the paper (Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011): the 1D
linear transient against the exact series and Table 1."""

import numpy as np
import pytest

import fossph as fs
from fossph.reference.norms import observed_order
from fossph.validate import paper

TIMES = (0.02, 0.05, 0.1, 0.5)
SIZES = (21, 41, 81, 121)
TABLE1 = {n: tuple(paper.TABLE1[n][t] for t in TIMES) for n in SIZES}  # the paper's |error| at x = 0.5


def run(n, scheme="fo-ssph", grading=None, dt=1e-4):
    case = fs.cases.linear_1d(n, scheme=scheme, grading=grading, dt=dt, times=TIMES)
    res = case.run()
    x = case.model.particles.x
    point = np.array([abs(res.probe([[0.5]], t)[0] - fs.exact.linear_1d(0.5, t)) for t in TIMES])
    l2 = np.array([fs.exact.relative_l2(res.at(t), case.exact(x, t)) for t in TIMES])
    return point, l2


@pytest.fixture(scope="module")
def uniform():
    return {n: run(n) for n in SIZES}


def test_table1_magnitudes(uniform):
    for n in SIZES:
        point = uniform[n][0]
        for k in (0, 3):  # t = 0.02 and t = 0.5: the error keeps its sign there
            ratio = point[k] / TABLE1[n][k]
            assert 1 / 3 <= ratio <= 3, (n, TIMES[k], point[k], TABLE1[n][k])


def test_second_order_point_and_l2(uniform):
    dx = [1 / (n - 1) for n in SIZES]
    for k, t in enumerate(TIMES):
        assert observed_order(dx, [uniform[n][0][k] for n in SIZES]) >= 1.8, t
        assert observed_order(dx, [uniform[n][1][k] for n in SIZES]) >= 1.8, t


def test_conventional_sph_is_much_worse(uniform):
    _, l2_sph = run(41, scheme="sph")
    assert np.all(l2_sph >= 5 * uniform[41][1])


def test_graded_particles_keep_second_order_sph_does_not():
    grading = fs.sine_grading(0.5)  # spacing ratio 3
    sizes = (21, 41, 81)
    fo = [run(n, grading=grading, dt=None)[1] for n in sizes]
    sph = [run(n, "sph", grading=grading, dt=None)[1] for n in sizes]
    dx = [1 / (n - 1) for n in sizes]
    for k, t in enumerate(TIMES):
        p_fo = observed_order(dx, [e[k] for e in fo])
        p_sph = observed_order(dx, [e[k] for e in sph])
        assert p_fo >= 1.8, (t, p_fo)
        assert p_sph < 1.2, (t, p_sph)  # conventional SPH: about first order (0.9 measured)
        assert sph[-1][k] > 10 * fo[-1][k]
