"""Flux walls at re-entrant corners (issue 15): the tables of docs/method.md, "Flux walls at
re-entrant corners" (never run as a test; the cases and the scikit-fem reference are those of
tests/shapes/test_flux_corners.py).

    python benchmarks/bench_flux_corners.py fo-ssph square convective            # the corner rule (reach 4)
    python benchmarks/bench_flux_corners.py fo-ssph square convective --reach off # the operator before it
    python benchmarks/bench_flux_corners.py fo-ssph hexagonal insulated --reach 3 --spacings 20 40 80 --fem 80
    python benchmarks/bench_flux_corners.py positive square convective --hole disc   # the disc hole

One line: the observed RMS orders at t = 0.05 / 0.2 between successive spacings, the RMS errors and
the largest error within 0.1 of a hole corner at each spacing. ``--fem N``: the square-hole FEM
reference on N elements per side (the test file's 40 by default; docs/method.md used 80 for the
1/80 spacing). ``--decay``: the corner stencils' decay (default the positive scheme's).
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path[:0] = [str(TESTS / "shapes"), str(TESTS)]

import test_flux_corners as tf  # noqa: E402

import fossph.model  # noqa: E402
import fossph.operators.corners as corners  # noqa: E402
from fossph.reference.norms import observed_order  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scheme", help="fo-ssph, cspm, fpm, sph, positive or fo-ssph+fitted")
    ap.add_argument("lattice", choices=("square", "hexagonal"))
    ap.add_argument("condition", choices=tuple(tf.CONDITIONS))
    ap.add_argument("--hole", choices=("square", "disc"), default="square")
    ap.add_argument("--reach", default=str(corners.REACH), help="spacings, or 'off' for no corner rows")
    ap.add_argument("--decay", type=float, default=None)
    ap.add_argument("--spacings", type=float, nargs="+", default=None,
                    help="per unit length (square hole) or per half side (disc): default the test file's")
    ap.add_argument("--fem", type=int, default=40, help="FEM elements per side of the square-hole reference")
    a = ap.parse_args(argv)
    if a.reach == "off":
        fossph.model.corner_conduction = lambda *args, **kw: None
    else:
        opts = {} if a.decay is None else {"decay": a.decay}
        fossph.model.corner_conduction = functools.partial(corners.corner_conduction, reach=float(a.reach), **opts)
    if a.spacings:
        spacing = tuple(1.0 / s for s in a.spacings) if a.hole == "square" else tuple(2.0 / s for s in a.spacings)
        setattr(tf, "SQUARE_SPACINGS" if a.hole == "square" else "DISC_SPACINGS", spacing)
    spacing = tf.SQUARE_SPACINGS if a.hole == "square" else tf.DISC_SPACINGS
    mesh = tf.square_hole_mesh
    tf.square_hole_mesh = lambda n=40: mesh(a.fem)
    cache = {}

    def reference(domain, condition):
        if (domain, condition) not in cache:
            cache[domain, condition] = tf._fem(domain, condition)
        return cache[domain, condition]

    t0 = time.perf_counter()
    errs = tf.errors(a.hole, a.condition, a.lattice, a.scheme, reference)
    rms = np.array([e[0] for e in errs])
    near = np.array([e[1] for e in errs])
    orders = [[observed_order(spacing[k:k + 2], rms[k:k + 2, m]) for m in range(len(tf.TIMES))]
              for k in range(len(spacing) - 1)]
    print(f"{a.scheme} {a.lattice} {a.hole}-hole {a.condition} reach={a.reach} fem={a.fem}: orders "
          + " ; ".join("/".join(f"{o:.2f}" for o in row) for row in orders)
          + "  RMS " + " ".join("/".join(f"{r:.2e}" for r in row) for row in rms)
          + ("  near-corner max t=0.05 " + " ".join(f"{n:.4f}" for n in near[:, 0]) if a.hole == "square" else "")
          + f"  [{time.perf_counter() - t0:.0f} s]")


if __name__ == "__main__":
    main()
