"""EFG (fossph.efg): measured orders, the paper's plate (Table 2) and seconds per step (Table 3).

    python benchmarks/bench_efg.py [--quick] [--skip-orders] [--skip-table3]

1. L2 errors and observed orders (linear basis, default support and quadrature) on the smooth
   exact solutions of tests/test_efg.py: 1D/2D, Dirichlet (Nitsche) and flux/Robin/convection walls.
2. The effect of the quadrature order: linear-field (patch) error and plate 41 x 41 centre error.
3. Plate 81 x 81 (Table 2 times): EFG centre temperature against the exact series.
4. Table 3: seconds per step, FO-SSPH (explicit predictor-corrector), EFG and scikit-fem P1 (both
   Crank-Nicolson, one LU outside the timing) on the same n x n nodes, dt = 1e-4, in this run,
   with the EFG / FO-SSPH cost ratio beside the paper's.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from fossph import Material, exact, geometry
from fossph.reference.norms import observed_order
from fossph.boundary import Convection, Dirichlet, Flux, Robin
from fossph.efg import EFGProblem
from fossph.paper_cases import PLATE
from fossph.validate import experiments, paper

PI = np.pi


def l2(res, t, f, dim, m=4000):
    pts = np.random.default_rng(3).random((m, dim))
    return float(np.sqrt(np.mean((res.evaluate(pts, t) - f(pts, t)) ** 2)))


def orders(sizes1, sizes2):
    cases = []
    f1 = (lambda x, t: x[:, 0] + np.sin(PI * x[:, 0]) * np.exp(-PI ** 2 * t))
    cases.append(("1D Dirichlet", 1, sizes1, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, f1, 0.1, 1.0))
    a, c = 1.0, 0.3
    f2 = (lambda x, t: np.exp(-a * a * t) * np.cos(a * x[:, 0] + c))
    cases.append(("1D flux + Robin", 1, sizes1, {"xmin": Flux(lambda x, t: a * np.sin(c) * np.exp(-a * a * t)),
                                                 "xmax": Robin(a * np.tan(a + c))}, f2, 0.5, 1.0))
    f3 = (lambda x, t: x[:, 0] + x[:, 1] + np.exp(-2 * PI ** 2 * t) * np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1]))
    g = Dirichlet(lambda x, t: x[:, 0] + x[:, 1])
    cases.append(("2D Dirichlet", 2, sizes2, {w: g for w in ("xmin", "xmax", "ymin", "ymax")}, f3, 0.05, 1.0))
    a, b, c1, c2 = 1.0, 0.8, 0.3, 0.2
    lam = a * a + b * b
    f4 = (lambda x, t: np.exp(-lam * t) * np.cos(a * x[:, 0] + c1) * np.cos(b * x[:, 1] + c2))
    cases.append(("2D flux + Robin + convection", 2, sizes2, {
        "xmin": Flux(lambda x, t: a * np.sin(c1) * np.cos(b * x[:, 1] + c2) * np.exp(-lam * t)),
        "ymin": Flux(lambda x, t: b * np.sin(c2) * np.cos(a * x[:, 0] + c1) * np.exp(-lam * t)),
        "xmax": Robin(a * np.tan(a + c1)), "ymax": Convection(b * np.tan(b + c2), 0.0)}, f4, 0.1, 1.0))
    print("## L2 error and observed order (linear basis, BDF2, dt = 0.02 h)\n")
    print("| case | " + " | ".join(f"n = {n}" for n in sizes1) + " | order (last pair) |")
    print("|---|" + "---|" * (len(sizes1) + 1))
    for name, dim, sizes, conds, f, t_end, k in cases:
        errs = []
        for n in sizes:
            p = geometry.interval(n) if dim == 1 else geometry.rectangle(n)
            P = EFGProblem(p, Material(k=k), conds)
            errs.append(l2(P.run(lambda x: f(x, 0.0), [t_end], dt=0.02 / (n - 1)), t_end, f, dim))
        last = observed_order([1 / (n - 1) for n in sizes[-2:]], errs[-2:])
        cells = [f"{e:.3e}" for e in errs] + ["-"] * (len(sizes1) - len(sizes))
        print(f"| {name} | " + " | ".join(cells) + f" | {last:.2f} |")
    print()


def quadrature_effect():
    print("## Quadrature order (Gauss points per axis per lattice cell)\n")
    lin = (lambda x, t=0.0: 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1])
    p = geometry.lattice([np.linspace(0, 1, 7)] * 2, jitter=0.3, seed=4)
    pts = np.random.default_rng(0).random((500, 2))
    print("| order | patch error (jittered 7 x 7, linear field) | plate 41 x 41 centre error at 0.1 s [C] |")
    print("|---|---|---|")
    for order in (1, 2, 3, 4, 6):
        try:
            P = EFGProblem(p, Material(), {w: Dirichlet(lin) for w in p.walls}, order=order)
            patch = f"{np.max(np.abs(P.shape_matrix(pts) @ P.steady_coefficients() - lin(pts))):.2e}"
        except Exception as err:  # a singular system with too few points
            patch = type(err).__name__
        plate = experiments.efg_plate_problem(41, order=order)
        res = plate.run(0.0, [0.05, 0.1], dt=[5e-4, 5e-4])
        e = float(res.probe([[0.5, 0.5]], 0.1)[0]) - float(exact.plate(0.5, 0.5, 0.1))
        print(f"| {order} | {patch} | {e:+.4f} |")
    print()


def table2(n):
    print(f"## Table 2: plate {n} x {n}, EFG centre temperature [C]\n")
    res, setup = experiments.efg_plate(n)
    c = res.probe([[0.5, 0.5]])[:, 0]
    ex = [float(exact.plate(0.5, 0.5, t)) for t in paper.TABLE2_TIMES]
    print("| | " + " | ".join(f"{t:g} s" for t in paper.TABLE2_TIMES) + " |")
    print("|---|" + "---|" * len(ex))
    print("| paper EFG | " + " | ".join(str(v) for v in paper.TABLE2["EFG"].values()) + " |")
    print("| fossph EFG | " + " | ".join(f"{v:.6g}" for v in c) + " |")
    print("| exact | " + " | ".join(f"{v:.6g}" for v in ex) + " |")
    print("| EFG - exact | " + " | ".join(f"{a - b:+.4f}" for a, b in zip(c, ex)) + " |")
    print(f"\nset-up {setup:.2f} s, {res.steps} steps in {res.seconds:.2f} s "
          f"({res.info['factorisations']} factorisations, {res.info['factor_seconds']:.2f} s)\n")


def table3(sizes, steps):
    from fossph.runner import Simulation

    print(f"## Table 3: seconds per step, dt = 1e-4, {steps} steps ({platform.processor() or platform.machine()})\n")
    rows = {"FO-SSPH": {}, "EFG": {}, "FEM P1": {}}
    for n in sizes:
        sim = Simulation(experiments.plate_model(n), 0.0, dt=1e-4)
        sim.run([5e-4])
        t0 = time.perf_counter()
        sim.run([sim.t + steps * 1e-4])
        rows["FO-SSPH"][n] = (time.perf_counter() - t0) / steps
        res = experiments.efg_plate_problem(n).run(0.0, [steps * 1e-4], dt=1e-4, method="crank-nicolson")
        rows["EFG"][n] = (res.seconds - res.info["factor_seconds"]) / res.steps
        if experiments.fem_available():
            from fossph.reference.fem import HeatFEM

            fem = HeatFEM(2, n - 1, dict(PLATE.dirichlet), k=PLATE.k, capacity=PLATE.rho * PLATE.cp, order=1)
            r = fem.run(0.0, [steps * 1e-4], dt_max=1e-4, method="cn")
            rows["FEM P1"][n] = (r.seconds - r.info["factor_seconds"]) / r.steps
    print("| method | " + " | ".join(f"{n} x {n}" for n in sizes) + " |")
    print("|---|" + "---|" * len(sizes))
    for name, row in rows.items():
        if row:
            print(f"| {name} | " + " | ".join(f"{row[n]:.3e}" for n in sizes) + " |")
    print("| EFG / FO-SSPH, this run | " + " | ".join(f"{rows['EFG'][n] / rows['FO-SSPH'][n]:.3g}" for n in sizes)
          + " |")
    print("| EFG / FO-SSPH, paper | " + " | ".join(
        f"{paper.TABLE3['EFG'][n] / paper.TABLE3['FO-SSPH'][n]:.3g}" if n in paper.TABLE3["EFG"] else "-"
        for n in sizes) + " |\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (orders up to 41, plate 41, 100 steps)")
    ap.add_argument("--skip-orders", action="store_true")
    ap.add_argument("--skip-table3", action="store_true")
    args = ap.parse_args()
    if not args.skip_orders:
        orders((11, 21, 41) if args.quick else (11, 21, 41, 81), (11, 21, 41) if args.quick else (11, 21, 41, 61))
        quadrature_effect()
    table2(41 if args.quick else 81)
    if not args.skip_table3:
        table3((21, 41, 81), 100 if args.quick else 500)


if __name__ == "__main__":
    main()
