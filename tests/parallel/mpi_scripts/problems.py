"""Problems shared by the MPI test scripts: mixed walls, nonlinear anisotropic k, a source."""

from __future__ import annotations

import numpy as np

import fossph as fs


def problem(dim: int, n: int | None = None, jitter: float = 0.1, graded: bool = False):
    """(particles, material, walls, source, initial) of a 2D or 3D case with every wall type
    (``graded``: sine-graded spacing, so h varies between particles)."""
    if dim == 2:
        grading = fs.sine_grading(0.4) if graded else None
        p = fs.rectangle(n or 21, smoothing=1.3, jitter=jitter, seed=3, grading=grading)
        walls = {"xmin": fs.Dirichlet(lambda x, t: 1.0 + x[:, 1] * t), "xmax": fs.Convection(h=2.0, t_inf=0.5),
                 "ymin": fs.Flux(lambda x, t: 0.5 * x[:, 0]), "ymax": fs.Robin(b=0.7)}
    else:
        p = fs.box(n or 8, smoothing=1.3, jitter=jitter, seed=4)
        walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.3),
                 "ymax": fs.Robin(b=0.7), "zmin": fs.Flux(0.0), "zmax": fs.Dirichlet(lambda x, t: 0.2 + x[:, 0])}
    k = fs.Conductivity.polynomial(theta=[1.0, 0.8, 1.2][:dim], beta=0.3, gamma=0.1)
    material = fs.Material(k=k, rho=1.0, cp=np.linspace(1.0, 1.5, p.n))
    source = lambda x, t, T: 1.0 + x[:, 0] - 0.1 * T  # noqa: E731
    initial = lambda x: 0.2 * np.sin(3 * x[:, 0]) + 0.1  # noqa: E731
    return p, material, walls, source, initial
