"""EFG (fossph.efg) on polygons with holes: observed orders on the disc and the square with a hole.

    python benchmarks/bench_efg_shapes.py [--spacings 0.1 0.05 0.025] [--lattices square hexagonal]
                                          [--jitter 0.0 0.4]

The exact solution ``T = exp(-(a^2 + b^2) t) sin(a x + 0.4) cos(b y)`` (a = 1.3, b = 0.9, k = rho =
cp = 1) on the annulus 0.4 < r < 1 and on [-1, 1]^2 minus the disc r < 0.4 (512-gons), Dirichlet
(Nitsche) on the outer wall, the exact normal flux ``k dT/dn`` on the hole; the linear basis with
the default support (2.5 d), quadrature (12-point triangle rule) and Nitsche factor, BDF2 with
dt = 0.1 d to t = 0.2. Integration cells: the Delaunay triangles of the particles clipped to the
domain (fossph.efg.triangulation). Reports, per spacing, the particles, triangles, the L2 error
(integrated over the triangles), the largest error at the particles, set-up and run seconds, and
the orders fitted over the spacings (fossph.reference.norms.observed_order).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import fossph as fs
from fossph import shapes
from fossph.efg import EFGProblem
from fossph.reference.norms import observed_order

A, B = 1.3, 0.9
RATE = A * A + B * B
END = 0.2


def exact(x, t):
    return np.exp(-RATE * t) * np.sin(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1])


def hole_flux(x, t):
    """``k dT/dn`` on the hole, n = -x / r (out of the domain, into the hole)."""
    e = np.exp(-RATE * t)
    gx = e * A * np.cos(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1])
    gy = -e * B * np.sin(A * x[:, 0] + 0.4) * np.sin(B * x[:, 1])
    return -(gx * x[:, 0] + gy * x[:, 1]) / np.hypot(x[:, 0], x[:, 1])


def domain(name: str) -> shapes.Polygon:
    hole = [shapes.circle((0, 0), 0.4)]
    outer = shapes.circle((0, 0), 1.0) if name == "disc" else [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    return shapes.Polygon(outer, holes=hole, names="outer", hole_names=["hole"])


def run(name: str, d: float, lattice: str, jitter: float):
    p = shapes.generate(domain(name), d, lattice=lattice, jitter=jitter, seed=1)
    t0 = time.perf_counter()
    P = EFGProblem(p, fs.Material(k=1.0), {"outer": fs.Dirichlet(exact), "hole": fs.Flux(hole_flux)})
    t1 = time.perf_counter()
    res = P.run(lambda x: exact(x, 0.0), [END], dt=0.1 * d)
    t2 = time.perf_counter()
    worst = float(np.abs(res.at(END) - exact(p.x, END)).max())
    return p.n, P.domain.weights.shape[0], P.l2_error(res.coefficients[-1], exact, END), worst, t1 - t0, t2 - t1


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacings", type=float, nargs="+", default=[0.1, 0.05, 0.025])
    ap.add_argument("--lattices", nargs="+", default=["square", "hexagonal"])
    ap.add_argument("--jitter", type=float, nargs="+", default=[0.0])
    args = ap.parse_args(argv)
    print("| domain | lattice | jitter | d | particles | triangles | L2 error | max error | set-up s | run s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    summary = []
    for name in ("disc", "square"):
        for lattice in args.lattices:
            for jitter in args.jitter:
                l2, worst = [], []
                for d in args.spacings:
                    n, cells, e2, em, ts, tr = run(name, d, lattice, jitter)
                    l2.append(e2)
                    worst.append(em)
                    print(f"| {name} with a hole | {lattice} | {jitter:g} | {d:g} | {n} | {cells} | {e2:.3e} | "
                          f"{em:.3e} | {ts:.2f} | {tr:.2f} |", flush=True)
                summary.append((name, lattice, jitter, observed_order(args.spacings, l2),
                                observed_order(args.spacings, worst)))
    print("\n| domain | lattice | jitter | L2 order | max order |\n|---|---|---|---|---|")
    for name, lattice, jitter, o2, om in summary:
        print(f"| {name} with a hole | {lattice} | {jitter:g} | {o2:.2f} | {om:.2f} |")


if __name__ == "__main__":
    main()
