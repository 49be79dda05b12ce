"""Time limits that were once asserted inside tests (not a test; issue 12 moved them here).

    python benchmarks/bench_limits.py            # all three checks
    python benchmarks/bench_limits.py --skip-table3

Each line prints the best of ``--repeat`` runs against its limit and OK or SLOW; the exit
status is 1 if any check is slower than its limit. The tests keep the correctness of the same
calls (tests/reference/test_exact.py, tests/app/test_expressions.py, tests/validate/test_validate.py):

* ``fossph.reference.exact.kirchhoff_steady_1d`` on 10 000 points: under 0.5 s;
* the expression ``9**9**9`` and ``x**x**x**99`` on three points (both overflow to inf without
  big-integer arithmetic): under 1 s each;
* Table 3 of the paper as ``fossph validate --quick`` measures it (plate 21^2, 41^2, 81^2 to
  t = 0.05 at dt = 1e-4): seconds per step of fossph and of the scikit-fem reference under 1 s.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import fossph as fs

try:  # the case-file layer moved from fossph.io to fossph.app (issue 12); either import works
    from fossph.app.expressions import Expression
except ImportError:  # pragma: no cover - older layout
    from fossph.app.expressions import Expression


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-table3", action="store_true", help="skip the validation Table 3 timings (~15 s)")
    args = ap.parse_args(argv)
    rows: list[tuple[str, float, float]] = []

    x = np.random.default_rng(0).random(10_000)
    rows.append(("kirchhoff_steady_1d, 10 000 points",
                 best_of(lambda: fs.exact.kirchhoff_steady_1d(x, 1.0, -2.0, 3.0), args.repeat), 0.5))
    rows.append(("expression 9**9**9", best_of(lambda: Expression("9**9**9")(), args.repeat), 1.0))
    nine = np.full(3, 9.0)
    rows.append(("expression x**x**x**99, 3 points",
                 best_of(lambda: Expression("x**x**x**99")(x=nine), args.repeat), 1.0))

    if not args.skip_table3:
        from fossph.validate import config, experiments

        t3, _ = experiments.run_table3(config.QUICK)
        for n in config.QUICK.table3_sizes:
            rows.append((f"validate --quick Table 3, fossph s/step at {n}^2", t3["fossph"][str(n)], 1.0))
            if "fem" in t3 and str(n) in t3["fem"]:
                rows.append((f"validate --quick Table 3, FEM s/step at {n}^2", t3["fem"][str(n)], 1.0))

    slow = 0
    for name, seconds, limit in rows:
        ok = seconds < limit
        slow += not ok
        print(f"{name:<48} {seconds:10.4g} s  (limit {limit:g} s)  {'OK' if ok else 'SLOW'}")
    return 1 if slow else 0


if __name__ == "__main__":
    sys.exit(main())
