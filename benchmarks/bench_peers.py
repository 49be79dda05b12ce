"""fossph against scikit-fem and FiPy on the paper's plate, side by side in one run (never a test).

    pip install -e ".[fast,bench]"
    python benchmarks/bench_peers.py [--repeat 3] [--quick]

For each tool and configuration: wall time from nothing (mesh/particles, operators,
factorisation) to t = 1 s through the Table 2 times, the largest centre error against the
exact series at t >= 0.05 s, and whether that is within 0.05 C. The last table gives each
tool's fastest configuration that meets 0.05 C and the time ratio fossph / peer.
"""

from __future__ import annotations

import argparse

from plate_peers import best_of, judged_error, run_fipy, run_fossph, run_skfem

TARGET = 0.05


def configs(quick: bool):
    fossph = [
        ("fossph pc 81^2, dt auto", run_fossph, dict(n=81, integrator="pc")),
        ("fossph pc 89^2, dt auto", run_fossph, dict(n=89, integrator="pc")),
        ("fossph pc 91^2, dt auto", run_fossph, dict(n=91, integrator="pc")),
        ("fossph crank-nicolson 81^2, dt 1e-3", run_fossph, dict(n=81, integrator="crank-nicolson", dt=1e-3)),
        ("fossph bdf2 adaptive 81^2, rtol 1e-5", run_fossph, dict(n=81, integrator="bdf2", rtol=1e-5)),
        ("fossph crank-nicolson adaptive 81^2, rtol 3e-5", run_fossph,
         dict(n=81, integrator="crank-nicolson", rtol=3e-5)),
        ("fossph bdf2 adaptive 91^2, rtol 1e-5", run_fossph, dict(n=91, integrator="bdf2", rtol=1e-5)),
        # the positive stencils: monotone in n, so smaller lattices reach 0.05 C
        ("fossph positive pc 61^2, dt auto", run_fossph, dict(n=61, integrator="pc", scheme="positive")),
        ("fossph positive CN adaptive 57^2, rtol 3e-5", run_fossph,
         dict(n=57, integrator="crank-nicolson", rtol=3e-5, scheme="positive")),
        ("fossph positive CN adaptive 61^2, rtol 3e-5", run_fossph,
         dict(n=61, integrator="crank-nicolson", rtol=3e-5, scheme="positive")),
        ("fossph positive bdf2 adaptive 61^2, rtol 1e-5", run_fossph,
         dict(n=61, integrator="bdf2", rtol=1e-5, scheme="positive")),
        # the fourth-order scheme: Mehrstellen stencils with their mass operator, 11^2 particles
        ("fossph fourth-order sdirk4 adaptive 11^2, rtol 1e-3", run_fossph,
         dict(n=11, integrator="sdirk4", rtol=1e-3, scheme="fourth-order")),
        ("fossph fourth-order sdirk4 adaptive 13^2, rtol 1e-3", run_fossph,
         dict(n=13, integrator="sdirk4", rtol=1e-3, scheme="fourth-order")),
        ("fossph fourth-order exponential 11^2", run_fossph,
         dict(n=11, integrator="exponential", scheme="fourth-order")),
        ("fossph fourth-order exponential 13^2", run_fossph,
         dict(n=13, integrator="exponential", scheme="fourth-order")),
    ]
    skfem = [
        ("scikit-fem P1 81^2 nodes, CN dt 1e-3", run_skfem, dict(n=81, dt=1e-3)),
        ("scikit-fem P1 101^2 nodes, CN dt 1e-3", run_skfem, dict(n=101, dt=1e-3)),
        ("scikit-fem P1 121^2 nodes, CN dt 1e-3", run_skfem, dict(n=121, dt=1e-3)),
        ("scikit-fem P2 17^2 nodes, CN dt 2e-3", run_skfem, dict(n=17, dt=2e-3, order=2)),
        ("scikit-fem P2 21^2 nodes, CN dt 1e-3", run_skfem, dict(n=21, dt=1e-3, order=2)),
        ("scikit-fem P2 21^2 nodes, CN dt 2e-3", run_skfem, dict(n=21, dt=2e-3, order=2)),
        ("scikit-fem P2 21^2 nodes, CN dt 4e-3", run_skfem, dict(n=21, dt=4e-3, order=2)),
        ("scikit-fem P2 41^2 nodes, CN dt 1e-3", run_skfem, dict(n=41, dt=1e-3, order=2)),
    ]
    fipy = [("FiPy 81^2 cells, CN dt 1e-3", run_fipy, dict(n=81, dt=1e-3))]
    if not quick:
        fipy.append(("FiPy 61^2 cells, CN dt 2e-3", run_fipy, dict(n=61, dt=2e-3)))
    return [("fossph", fossph), ("scikit-fem", skfem), ("FiPy", fipy)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="FiPy once, one configuration")
    args = ap.parse_args()
    run_fossph(n=81, times=(1e-3,))  # warm-up: imports and compiled kernels
    run_fossph(n=81, integrator="bdf2", rtol=1e-5, times=(1e-3,))
    run_skfem(n=21, times=(1e-3,))
    run_fossph(n=11, integrator="sdirk4", rtol=1e-3, scheme="fourth-order", times=(1e-3,))
    run_fossph(n=11, integrator="exponential", scheme="fourth-order", times=(1e-3,))
    best = {}
    print(f"{'tool / configuration':<48} {'wall s':>8} {'max err t>=.05':>14} {'<= 0.05':>7}")
    for tool, rows in configs(args.quick):
        for label, fn, kw in rows:
            reps = 1 if tool == "FiPy" else args.repeat
            try:
                wall, centre, _ = best_of(fn, reps, **kw)
            except ImportError as err:  # a peer that is not installed (pip install -e ".[bench]")
                print(f"{label:<48} skipped: {err}")
                continue
            err = judged_error(centre)
            ok = err <= TARGET
            print(f"{label:<48} {wall:8.3f} {err:14.4f} {'yes' if ok else 'no':>7}", flush=True)
            if ok and (tool not in best or wall < best[tool][1]):
                best[tool] = (label, wall)
    print()
    print(f"fastest within {TARGET} C at every Table 2 time from 0.05 s:")
    for tool, (label, wall) in best.items():
        print(f"  {tool:<11} {wall:8.3f} s  ({label})")
    if "fossph" in best:
        for tool in ("scikit-fem", "FiPy"):
            if tool in best:
                print(f"  ratio fossph / {tool}: {best['fossph'][1] / best[tool][1]:.3f}")


if __name__ == "__main__":
    main()
