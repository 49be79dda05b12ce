"""The fourth-order scheme (``scheme="fourth-order"``): orders, the plate, and where a small run's time goes.

    python benchmarks/bench_fourth.py [--repeat 5] [--skip-orders]

1. Observed orders (least-squares slope of the RMS error against 1/d) of steady manufactured
   solutions: 1D / 2D / 3D, lattices and +-0.2 d jitter, Dirichlet walls and flux + Robin walls.
2. The plate's centre error (every Table 2 time from 0.05 s) and wall time from nothing, for
   the exponential integrator and adaptive sdirk4, on small lattices.
3. The time of an 11^2 plate run split into its parts (case, simulation set-up, run, probe).
Never run as a test (timings here are noisy); run it alone on the machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "operators"))

from plate_peers import best_of, judged_error, run_fossph  # noqa: E402
from test_fourth import _slope, _steady_error  # noqa: E402  (the manufactured solutions of the tests)

import fossph as fs  # noqa: E402

ORDER_SETS = {1: (11, 21, 41), 2: (11, 16, 21, 31), 3: (11, 13, 15)}


def orders():
    print("observed order (RMS error, least-squares slope), steady manufactured solutions")
    print(f"{'dim':>3} {'particles':>10} {'walls':>11} {'errors':<44} {'order':>6}")
    for dim, ns in ORDER_SETS.items():
        for jitter in (0.0, 0.4):
            for kind in ("dirichlet", "flux-robin"):
                use = (21, 41, 81) if dim == 1 and jitter else ns
                e = [_steady_error(dim, n, jitter, kind)[0] for n in use]
                label = "lattice" if not jitter else "+-0.2 d"
                print(f"{dim:>3} {label:>10} {kind:>11} {' '.join(f'{v:.2e}' for v in e):<44} {_slope(use, e):6.2f}")
    print()


def plate(repeat: int):
    print("plate centre, max |error| over t = 0.05, 0.1, 0.5, 1 s, and wall time from nothing (best of "
          f"{repeat})")
    run_fossph(n=11, integrator="exponential", scheme="fourth-order", times=(1e-3,))  # warm-up
    rows = [(n, "exponential", {}) for n in (11, 13, 15, 21)]
    rows += [(n, "sdirk4", {"rtol": r}) for n in (11, 13) for r in (1e-3, 1e-4)]
    for n, integ, kw in rows:
        wall, centre, info = best_of(run_fossph, repeat, n=n, integrator=integ, scheme="fourth-order", **kw)
        label = f"{n}^2 {integ}" + (f" rtol {kw['rtol']:g}" if kw else "")
        print(f"  {label:<28} {judged_error(centre):9.4f} C {wall * 1e3:8.2f} ms  {info['steps']} steps")
    print()


def breakdown(repeat: int):
    times = (0.001, 0.01, 0.05, 0.1, 0.5, 1.0)
    parts = {"case (particles, model, operators)": [], "simulation set-up": [], "run": [], "probe": []}
    for _ in range(repeat):
        t0 = time.perf_counter()
        case = fs.cases.plate(n=11, dt=None, times=times, scheme="fourth-order")
        t1 = time.perf_counter()
        sim = case.simulation(integrator="exponential")
        t2 = time.perf_counter()
        res = sim.run(times)
        t3 = time.perf_counter()
        res.probe([[0.5, 0.5]])
        t4 = time.perf_counter()
        for k, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            parts[k].append(v)
    print("11^2 plate, exponential integrator: where the time goes (median of runs)")
    for k, v in parts.items():
        print(f"  {k:<36} {np.median(v) * 1e3:7.2f} ms")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-orders", action="store_true")
    args = ap.parse_args()
    if not args.skip_orders:
        orders()
    plate(args.repeat)
    breakdown(args.repeat)


if __name__ == "__main__":
    main()
