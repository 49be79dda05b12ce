"""FO-SSPH and the positive stencils side by side: accuracy, spectra, stencil sizes (never run as a test).

    python benchmarks/bench_positive.py            # every table below
    python benchmarks/bench_positive.py --quick    # smaller sizes

Tables:
1. plate 81 x 81, explicit predictor-corrector at each scheme's automatic dt: centre error at the
   Table 2 times, the explicit dt limit (FO-SSPH: eigenvalue estimate; positive: the Gershgorin
   bound, and ARPACK's largest |eigenvalue| of the same operator for comparison), set-up time;
2. plate centre error at t = 0.05 s on lattices 69, 71, 73, 75 (the lattice-parity effect);
3. decaying sine mode on jittered particles (Dirichlet and insulated walls), RMS error at t = 0.05
   with Crank-Nicolson (dt = 2e-4), largest real part of the operator's eigenvalues (dense), orders;
4. nonzeros per row.
Timings of explicit steps and of the set-up at 1e6 particles: benchmarks/bench_step.py --schemes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse.linalg as spla

import fossph as fs
from fossph import exact

SCHEMES = ("fo-ssph", "positive")


def plate(n: int, scheme: str, times) -> dict:
    t0 = time.perf_counter()
    case = fs.cases.plate(n, scheme=scheme, dt=None)
    t1 = time.perf_counter()
    try:
        sim = fs.Simulation(case.model, initial=0.0, dt=None)
    except fs.errors.FossphError as err:  # pragma: no cover - reported
        return {"error": str(err)}
    c = sim.run(times).probe([[0.5, 0.5]])[:, 0]
    ex = np.array([exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in times])
    out = {"err": c - ex, "dt_limit": sim.dt_limit, "setup": t1 - t0}
    L = case.model.linear
    free = case.model.free
    lam = spla.eigs(L[free][:, free], k=1, which="LM", return_eigenvectors=False, tol=1e-6)[0]
    out["dt_true"] = sim.integrator.stable_dt(complex(lam))
    return out


def sine(n: int, scheme: str, jitter: float, walls: str) -> dict:
    p = fs.rectangle(n, jitter=jitter, seed=3)
    if walls == "dirichlet":
        bcs = {w: fs.Dirichlet(0.0) for w in p.walls}

        def f(x):
            return np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])
    else:
        bcs = {w: fs.Flux(0.0) for w in p.walls}

        def f(x):
            return np.cos(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1])
    model = fs.HeatModel(p, fs.Material(), bcs, scheme=scheme)
    free = model.free
    L = model.linear[free][:, free]
    if free.sum() <= 2000:
        growth = float(np.linalg.eigvals(L.toarray()).real.max())
    else:
        growth = float(spla.eigs(L, k=1, sigma=abs(L).sum(axis=1).max(), which="LM",
                                 return_eigenvectors=False, tol=1e-8)[0].real)
    out = {"growth": growth, "nnz": model.linear[free].getnnz() / free.sum()}
    if growth > 1e-8:
        out["rms"] = float("nan")
        return out
    r = fs.Simulation(model, initial=f, dt=2e-4, integrator="crank-nicolson").run([0.05])
    e = r.at(0.05) - f(p.x) * np.exp(-2 * np.pi**2 * 0.05)
    out["rms"] = float(np.sqrt(np.mean(e**2)))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    times = [0.01, 0.05, 0.1, 0.5]
    print("1. plate 81 x 81, predictor-corrector at the automatic dt: centre error [C]")
    print(f"{'scheme':>9} " + " ".join(f"{'t=' + str(t):>9}" for t in times)
          + f" {'dt limit':>10} {'dt (eig)':>10} {'setup s':>8}")
    for s in SCHEMES:
        r = plate(81, s, times)
        print(f"{s:>9} " + " ".join(f"{e:+9.4f}" for e in r["err"])
              + f" {r['dt_limit']:10.3g} {r['dt_true']:10.3g} {r['setup']:8.2f}", flush=True)
    if not args.quick:
        print("\n2. plate centre error at t = 0.05 s against the lattice size")
        sizes = (69, 71, 73, 75)
        print(f"{'scheme':>9} " + " ".join(f"{n:>8}" for n in sizes))
        for s in SCHEMES:
            errs = [plate(n, s, [0.05])["err"][0] for n in sizes]
            print(f"{s:>9} " + " ".join(f"{e:+8.3f}" for e in errs), flush=True)
    print("\n3. sine mode at t = 0.05 (CN dt = 2e-4): RMS error, largest Re(eigenvalue), nonzeros per row")
    sizes = (21, 41) if args.quick else (21, 41, 81)
    for walls in ("dirichlet", "insulated"):
        for jitter in (0.0, 0.2, 0.6):
            for s in SCHEMES:
                rows = [sine(n, s, jitter, walls) for n in sizes]
                rms = [r["rms"] for r in rows]
                order = [np.log(rms[k] / rms[k + 1]) / np.log((sizes[k + 1] - 1) / (sizes[k] - 1))
                         for k in range(len(sizes) - 1)]
                print(f"{walls:>9} +-{jitter / 2:.1f} d {s:>9}: rms " + " / ".join(f"{e:.2e}" for e in rms)
                      + "  order " + " / ".join(f"{o:.2f}" for o in order)
                      + "  max Re " + " / ".join(f"{r['growth']:+.3g}" for r in rows)
                      + "  nnz/row " + " / ".join(f"{r['nnz']:.1f}" for r in rows), flush=True)


if __name__ == "__main__":
    main()
