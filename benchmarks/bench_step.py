"""Time per explicit step, setup time and peak memory on 2D and 3D lattices (never run as a test).

    python benchmarks/bench_step.py                      # 2D 81^2 ... 1001^2, 3D 21^3 ... 101^3
    python benchmarks/bench_step.py --sizes2d 81 321 --sizes3d 21 --steps 200 --backend sparse
    python benchmarks/bench_step.py --schemes fo-ssph positive --sizes2d 1001 --sizes3d 101   # side by side

Each size runs in a fresh subprocess so that its peak memory (ru_maxrss) is its own. Columns:
setup = neighbours + operators + pre-composed rate (``HeatModel``); stab = the stability
estimate and stepper setup (``Simulation``); ms/step = best of ``--repeat`` runs of
``--steps`` predictor-corrector steps (the paper's integrator) at the automatic dt; Mps/s =
million particle-steps per second; B/part = peak resident memory / particles; marginal =
(peak resident memory - that of a process that ran a 6^dim case, i.e. Python, numpy, scipy and
the loaded compiled kernels) / particles: the memory that scales with the problem.
The problem is the paper's plate (2D; Dirichlet walls) and its 3D analogue (a hot top face).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time


def one(dim: int, n: int, steps: int, repeat: int, backend: str, scheme: str = "fo-ssph") -> dict:
    import numpy as np

    import fossph as fs

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    p = fs.block(n, dim=dim, smoothing=1.1)
    walls = {w: fs.Dirichlet(100.0) for w in p.walls}
    walls["ymax" if dim == 2 else "zmax"] = fs.Dirichlet(500.0)
    model = fs.HeatModel(p, fs.Material(k=10.0, rho=1.0, cp=10.0), walls, scheme=scheme)
    t1 = time.perf_counter()
    sim = fs.Simulation(model, 0.0, backend=backend)
    sim.run([sim.dt * 3])  # warm-up (compiles on first use; cached on disk afterwards)
    t2 = time.perf_counter()
    per = float("inf")
    for _ in range(repeat):  # best of several: this machine is noisy
        t = time.perf_counter()
        sim.run([sim.t + sim.dt * steps])
        per = min(per, (time.perf_counter() - t) / steps)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    assert np.all(np.isfinite(sim.T))
    st = sim._stepper
    return {"scheme": scheme, "dim": dim, "n": n, "particles": model.n, "setup_s": t1 - t0, "sim_s": t2 - t1,
            "ms_step": per * 1e3, "mps": model.n / per / 1e6, "bytes_per_particle": peak * 1024 / model.n,
            "base_mib": base / 1024, "backend": st.backend if st else "reference",
            "stencil_rows": (st.split.stencil_rows / st.rows.size) if st is not None and st.split else 0.0,
            "nnz_row": model.linear.nnz / model.n}


def baseline(dim: int) -> float:
    """Peak RSS [bytes] of a process that imports fossph and runs a tiny case of the same kind
    (numpy, scipy and the compiled kernels loaded): the fixed cost not due to the particles."""
    code = ("import resource, fossph as fs; p = fs.block(6, dim=%d, smoothing=1.1); "
            "m = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(1.0) for w in p.walls}, scheme='fo-ssph'); "
            "s = fs.Simulation(m, 0.0); s.run([3 * s.dt]); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)" % dim)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes2d", type=int, nargs="*", default=[81, 161, 321, 641, 1001])
    ap.add_argument("--sizes3d", type=int, nargs="*", default=[21, 41, 61, 81, 101])
    ap.add_argument("--steps", type=int, default=0, help="steps per timing run (default: about 2e7 / particles)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--schemes", nargs="*", default=["fo-ssph"], help="schemes run side by side at each size")
    ap.add_argument("--one", nargs=2, type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        dim, n = args.one
        steps = args.steps or max(10, int(2e7 / n ** dim))
        print(json.dumps(one(dim, n, steps, args.repeat, args.backend, args.schemes[0])))
        return
    print(f"{'scheme':>9} {'lattice':>12} {'particles':>10} {'setup s':>8} {'stab s':>7} {'ms/step':>9} {'Mps/s':>7} "
          f"{'B/part':>7} {'marginal':>8} {'nnz/row':>7} {'stencil':>7} backend")
    for dim, sizes in ((2, args.sizes2d), (3, args.sizes3d)):
        base = baseline(dim) if sizes else 0.0
        for n, name in ((n, s) for n in sizes for s in args.schemes):
            cmd = [sys.executable, __file__, "--one", str(dim), str(n), "--repeat", str(args.repeat),
                   "--backend", args.backend, "--steps", str(args.steps), "--schemes", name]
            out = subprocess.run(cmd, capture_output=True, text=True, env=os.environ)
            if out.returncode != 0:
                print(f"{n}^{dim}: failed: {out.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            lat = " x ".join([str(n)] * dim)
            print(f"{name:>9} {lat:>12} {r['particles']:>10} {r['setup_s']:8.2f} {r['sim_s']:7.2f} {r['ms_step']:9.4f} "
                  f"{r['mps']:7.1f} {r['bytes_per_particle']:7.0f} "
                  f"{(r['bytes_per_particle'] * r['particles'] - base) / r['particles']:8.0f} {r['nnz_row']:7.1f} "
                  f"{r['stencil_rows']:7.0%} {r['backend']}", flush=True)


if __name__ == "__main__":
    main()
