"""Time to reproduce Table 2 (plate 81 x 81 to t = 1 s) with fossph's integrators (never a test).

    python benchmarks/bench_table2.py [--repeat 5] [--n 81]

Wall time includes the whole setup (particles, neighbours, operators, stability estimate or
solver setup) and the run; best of ``--repeat`` (after one warm-up run that loads the
compiled kernels). Prints the centre error against the exact series at every Table 2 time
and whether all of t >= 0.05 s are within 0.05 C (the target is judged from 0.05 s: before, the centre is ~0).
"""

from __future__ import annotations

import argparse

from plate_peers import TABLE2, best_of, centre_errors, judged_error, run_fossph

CONFIGS = [
    ("pc (the paper's), dt = 1e-4", dict(integrator="pc", dt=1e-4)),
    ("pc, dt auto (0.9 x limit)", dict(integrator="pc", dt=None)),
    ("rk4, dt auto", dict(integrator="rk4", dt=None)),
    ("crank-nicolson, dt = 1e-3", dict(integrator="crank-nicolson", dt=1e-3)),
    ("crank-nicolson, dt = 2e-3", dict(integrator="crank-nicolson", dt=2e-3)),
    ("bdf2, dt = 1e-3", dict(integrator="bdf2", dt=1e-3)),
    ("bdf2 adaptive, rtol 1e-5", dict(integrator="bdf2", dt=None, rtol=1e-5)),
    ("crank-nicolson adaptive, rtol 1e-5", dict(integrator="crank-nicolson", dt=None, rtol=1e-5)),
    ("crank-nicolson adaptive, rtol 3e-5", dict(integrator="crank-nicolson", dt=None, rtol=3e-5)),
    ("backward-euler, dt = 1e-3", dict(integrator="backward-euler", dt=1e-3)),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--n", type=int, default=81)
    args = ap.parse_args()
    run_fossph(n=args.n, integrator="pc", times=(1e-3,))  # warm-up: imports, compiled kernels
    run_fossph(n=args.n, integrator="crank-nicolson", dt=1e-3, times=(1e-3,))
    head = " ".join(f"{t:>8g}" for t in TABLE2)
    print(f"plate {args.n} x {args.n}: centre error [C] at t = {head}")
    print(f"{'integrator':<36} {'wall s':>7} {'steps':>6} " + " ".join(f"{t:>8g}" for t in TABLE2)
          + f" {'max>=.05':>8} target")
    for label, kw in CONFIGS:
        wall, centre, info = best_of(run_fossph, args.repeat, n=args.n, **kw)
        err = centre_errors(centre)
        worst = judged_error(centre)
        print(f"{label:<36} {wall:7.3f} {info['steps']:>6} " + " ".join(f"{e:+8.4f}" for e in err)
              + f" {worst:8.4f} {'yes' if worst <= 0.05 else 'no'}", flush=True)


if __name__ == "__main__":
    main()
