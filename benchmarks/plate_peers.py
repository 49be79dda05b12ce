"""The plate of the paper (case 3; Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011) in fossph
and in the peer tools, timed from nothing to t = 1 s.

Each ``run_*`` function builds the problem from scratch (mesh or particles, operators,
factorisation), steps to the Table 2 times and returns ``(wall seconds, centre values)``.
Used by ``bench_table2.py`` and ``bench_peers.py``; never run as a test.

The plate: unit square, k/(rho c_p) = 1 m^2/s, T = 0 inside at t = 0, top wall 500 C,
other walls 100 C (corner nodes shared by the top and a side: the mean, 300 C, as in fossph).
"""

from __future__ import annotations

import time

import numpy as np

TABLE2 = (0.001, 0.01, 0.05, 0.1, 0.5, 1.0)
#: the accuracy target is judged from t = 0.05 s (the centre is ~0 before)
JUDGED = (0.05, 0.1, 0.5, 1.0)


def exact_centre(times=TABLE2) -> np.ndarray:
    import fossph as fs

    return np.array([float(fs.exact.plate(0.5, 0.5, t)) for t in times])


def centre_errors(values, times=TABLE2) -> np.ndarray:
    return np.asarray(values) - exact_centre(times)


def judged_error(values, times=TABLE2) -> float:
    err = centre_errors(values, times)
    return float(max(abs(e) for t, e in zip(times, err) if t in JUDGED))


# --------------------------------------------------------------------------- fossph
def run_fossph(n: int = 81, integrator: str = "pc", dt: float | None = None, times=TABLE2, scheme: str = "fo-ssph",
               **kw):
    import fossph as fs

    t0 = time.perf_counter()
    case = fs.cases.plate(n=n, dt=dt, times=times, scheme=scheme)
    sim = case.simulation(integrator=integrator, **kw)
    res = sim.run(times)
    centre = res.probe([[0.5, 0.5]])[:, 0]
    return time.perf_counter() - t0, centre, {"steps": res.steps, "dt": sim.dt, **res.info}


# --------------------------------------------------------------------------- scikit-fem
def _wall_values(x, y, n_nodes):
    top = np.isclose(y, 1.0)
    side = np.isclose(x, 0.0) | np.isclose(x, 1.0) | np.isclose(y, 0.0)
    g = np.where(top, 500.0, 100.0)
    g = np.where(top & side, 300.0, g)
    return top | side, g


def run_skfem(n: int = 81, dt: float = 1e-3, times=TABLE2, order: int = 1, theta: float = 0.5):
    """scikit-fem P1 (or P2) triangles on an n x n node lattice, theta scheme, one LU."""
    import scipy.sparse.linalg as spla
    from skfem import Basis, ElementTriP1, ElementTriP2, MeshTri, asm
    from skfem.models.poisson import laplace, mass

    t0 = time.perf_counter()
    cells = n - 1 if order == 1 else (n - 1) // 2
    mesh = MeshTri.init_tensor(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    basis = Basis(mesh, ElementTriP1() if order == 1 else ElementTriP2())
    K, M = asm(laplace, basis), asm(mass, basis)
    xy = basis.doflocs
    on_wall, g = _wall_values(xy[0], xy[1], xy.shape[1])
    I, D = np.flatnonzero(~on_wall), np.flatnonzero(on_wall)
    centre = int(np.argmin(np.hypot(xy[0] - 0.5, xy[1] - 0.5)))
    u = np.zeros(xy.shape[1])
    u[D] = g[D]
    out, t = [], 0.0
    cache = {}
    for target in times:
        m = max(1, int(np.ceil((target - t) / dt * (1 - 1e-12))))
        h = (target - t) / m
        key = round(h, 15)
        if key not in cache:  # one LU per distinct step (one for a run with equal steps)
            A = (M + theta * h * K).tocsr()
            B = (M - (1 - theta) * h * K).tocsr()
            cache[key] = (spla.splu(A[I][:, I].tocsc()), B, A[I][:, D])
        lu, B, A_ID = cache[key]
        for _ in range(m):
            rhs = (B @ u)[I] - A_ID @ u[D]
            u[I] = lu.solve(rhs)
        t = target
        out.append(u[centre])
    return time.perf_counter() - t0, np.array(out), {"nodes": xy.shape[1], "dt": dt, "LU": len(cache)}


# --------------------------------------------------------------------------- FiPy
def run_fipy(n: int = 81, dt: float = 1e-3, times=TABLE2, method: str = "cn"):
    """FiPy finite volumes on n x n cells, backward Euler or Crank-Nicolson, LU solver checked
    against the initial residual (FiPy's default residual test freezes the solution here).

    Crank-Nicolson as ``T_new = 2 T_half - T_old`` with ``T_half`` a backward-Euler step of h/2
    (identical for this linear problem); FiPy's ExplicitDiffusionTerm ignores the face
    constraints, so the usual implicit + explicit split was off by 6 C at t = 0.05.
    """
    from fipy import CellVariable, DiffusionTerm, Grid2D, TransientTerm
    from fipy.solvers import LinearLUSolver

    t0 = time.perf_counter()
    mesh = Grid2D(nx=n, ny=n, dx=1.0 / n, dy=1.0 / n)
    T = CellVariable(mesh=mesh, value=0.0, hasOld=True)
    T.constrain(100.0, mesh.facesLeft | mesh.facesRight | mesh.facesBottom)
    T.constrain(500.0, mesh.facesTop)
    eq = TransientTerm() == DiffusionTerm(coeff=1.0)
    solver = LinearLUSolver(tolerance=1e-10, criterion="initial")
    cx, cy = mesh.cellCenters
    centre = int(np.argmin(np.hypot(np.asarray(cx) - 0.5, np.asarray(cy) - 0.5)))
    out, t = [], 0.0
    for target in times:
        m = max(1, int(np.ceil((target - t) / dt * (1 - 1e-12))))
        h = (target - t) / m
        for _ in range(m):
            T.updateOld()
            if method == "cn":
                eq.solve(var=T, dt=0.5 * h, solver=solver)
                T.setValue(2.0 * T.value - T.old.value)
            else:
                eq.solve(var=T, dt=h, solver=solver)
        t = target
        out.append(float(np.asarray(T.value)[centre]))
    return time.perf_counter() - t0, np.array(out), {"cells": n * n, "dt": dt, "scheme": method}


def best_of(fn, repeat: int, *args, **kw):
    """The fastest of ``repeat`` runs (this machine is noisy); returns (seconds, centre, info)."""
    best = None
    for _ in range(repeat):
        r = fn(*args, **kw)
        if best is None or r[0] < best[0]:
            best = r
    return best
