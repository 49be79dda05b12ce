"""Moving Gaussian sources against Rosenthal's quasi-steady solutions (fossph.validate.rosenthal).

    PYTHONPATH=src python benchmarks/bench_rosenthal.py [substring of a case label ...]

The set-up is :func:`fossph.validate.rosenthal.run`'s docstring and module docstring; printed: the
largest and mean relative error at 3 r0 < r < 0.6 (free particles), the run's time.
"""

from __future__ import annotations

import sys

from fossph.validate.rosenthal import run

CASES = [  # (label, dim, d, r0, travel, cold, surface)
    ("2D thin plate, exact start", 2, 0.04, 0.12, 0.8, False, False),
    ("2D thin plate, exact start, finer", 2, 0.02, 0.12, 0.8, False, False),
    ("2D thin plate, cold", 2, 0.04, 0.12, 3.0, True, False),
    ("3D thick plate, exact start", 3, 0.05, 0.15, 0.6, False, False),
    ("3D thick plate, exact start, finer", 3, 0.0375, 0.15, 0.6, False, False),
    ("3D thick plate, cold", 3, 0.05, 0.15, 3.0, True, False),
    ("3D thick plate, surface flux", 3, 0.05, 0.15, 0.6, False, True),
]


def main(argv: list[str]) -> None:
    pick = [c for c in CASES if not argv or any(a in c[0] for a in argv)]
    print(f"{'case':40s} {'n':>7s} {'max err':>8s} {'mean err':>8s} {'time [s]':>8s}")
    for label, dim, d, r0, travel, cold, surface in pick:
        emax, emean, el, n = run(dim, d, r0, travel, cold, surface)
        print(f"{label:40s} {n:7d} {emax:8.4f} {emean:8.4f} {el:8.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
