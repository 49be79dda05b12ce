"""Moving Gaussian sources against Rosenthal's quasi-steady solutions, 3 radii and more from the source
(fossph.validate.rosenthal; the finer and cold-start runs are benchmarks/bench_rosenthal.py's)."""

import numpy as np
import pytest

from fossph.reference.rosenthal import thick_plate, thin_plate
from fossph.validate.rosenthal import run


def test_closed_forms():
    # on the axis behind a line source exp(s r) K_0(s r) -> sqrt(pi / (2 s r)); ahead it decays as exp(-2 s r)
    s, r = 1.0, 50.0
    assert thin_plate(-r, 0.0, 1.0, 1.0, 1.0, 2.0) == pytest.approx(np.sqrt(np.pi / (2 * s * r)) / (2 * np.pi), rel=1e-2)
    # the point source: P / (2 pi k R) behind it, on the axis
    assert thick_plate(-3.0, 0.0, 0.0, 2.0, 0.5, 1.0, 4.0) == pytest.approx(2.0 / (2 * np.pi * 0.5 * 3.0))
    assert thick_plate(0.0, 0.0, -1.0, 1.0, 1.0, 1.0, 0.0) == pytest.approx(1 / (2 * np.pi))


def test_thin_plate_line_source():
    emax, emean, _, _ = run(2, 0.04, 0.12, 0.8)  # r0 = 3 spacings; measured 0.82 %, mean 0.34 %
    assert emax < 0.02 and emean < 0.005


def test_thick_plate_point_source():
    emax, emean, _, _ = run(3, 0.05, 0.15, 0.6)  # measured 1.88 %, mean 0.53 %
    assert emax < 0.02 and emean < 0.008


def test_thick_plate_surface_flux():
    emax, emean, _, _ = run(3, 0.05, 0.15, 0.6, surface=True)  # measured 3.7 %, mean 1.0 %
    assert emax < 0.05 and emean < 0.015
