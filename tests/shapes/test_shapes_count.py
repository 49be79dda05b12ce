"""The particle count of a shapes domain, known before generating (fossph.shapes.count)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("shapely")

from fossph import shapes  # noqa: E402
from fossph.shapes.count import expected_size, lattice_neighbours  # noqa: E402


@pytest.mark.parametrize("dim, lattice, radius, count", [
    (2, "square", 2.0, 13), (2, "square", 4.0, 49),
    (2, "hexagonal", 1.0, 7), (2, "hexagonal", 2.0, 19), (2, "hexagonal", math.sqrt(3.0), 13),
    (2, "hexagonal", 4.0, 61),
    (3, "cubic", 1.0, 7), (3, "cubic", math.sqrt(2.0), 19),
    (3, "hexagonal", 1.0, 13), (3, "hexagonal", math.sqrt(2.0), 19),  # hcp: 12 nearest, 6 second (at sqrt 2)
])
def test_lattice_neighbours_are_the_shells_of_the_lattice(dim, lattice, radius, count):
    assert lattice_neighbours(radius, dim, lattice) == count


@pytest.mark.parametrize("dim, lattice", [(2, "square"), (2, "hexagonal"), (3, "cubic"), (3, "hexagonal")])
def test_lattice_neighbours_of_a_large_ball_approach_its_volume_over_the_cell(dim, lattice):
    r = 9.9  # counted point by point (above 10 spacings in 3D, 60 in 2D, the ball's volume is the count)
    ball = math.pi ** (dim / 2) / math.gamma(dim / 2 + 1) * r**dim / shapes.count.CELL[(dim, lattice)]
    assert lattice_neighbours(r, dim, lattice) == pytest.approx(ball, rel=0.02)


def _plate():
    return shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4)])


@pytest.mark.parametrize("make, spacing, lattice, rel", [
    (_plate, 0.02, "square", 0.01),
    (_plate, 0.02, "hexagonal", 0.01),
    (lambda: shapes.Polygon(shapes.circle((0, 0), 1.0), holes=[shapes.circle((0, 0), 0.8)]), 0.01, "hexagonal", 0.01),
    (lambda: shapes.Extrusion(_plate(), 0.0, 0.5), 0.05, "cubic", 0.03),
    (lambda: shapes.Extrusion(_plate(), 0.0, 0.5), 0.05, "hexagonal", 0.03),
    (lambda: shapes.Box((0, 0, 0), (1, 0.5, 0.5)), 0.05, "cubic", 0.03),
])
def test_expected_size_is_the_count_generate_makes(make, spacing, lattice, rel):
    domain = make()
    size = expected_size(domain, spacing, lattice)
    n = shapes.generate(domain, spacing, lattice=lattice).n
    assert size.particles == pytest.approx(n, rel=rel)
    if domain.dim == 2:  # the lattice over the bounding box, clipped (an extrusion's is its cap's)
        lo, hi = domain.bounds
        assert size.candidates == pytest.approx(np.prod(hi - lo) / (shapes.count.CELL[(2, lattice)] * spacing**2))
    assert f"at spacing {spacing:g} ({lattice} lattice)" in size.text


def test_expected_size_of_a_graded_spacing_from_samples():
    domain = _plate()

    def spacing(x):
        return 0.02 + 0.02 * np.abs(x[:, 0])

    g = np.linspace(-1, 1, 65)
    pts = np.stack([a.ravel() for a in np.meshgrid(g, g, indexing="ij")], axis=1)
    pts = pts[domain.contains(pts)]
    size = expected_size(domain, spacing(pts), "square")
    n = shapes.generate(domain, spacing, relax=5).n
    assert size.particles == pytest.approx(n, rel=0.1)
    assert size.lattice == "hexagonal" and "(graded)" in size.text
