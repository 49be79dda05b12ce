"""``fossph validate [-o DIR] [--quick]``: regenerate the paper's tables and figures.

The ``fossph`` command delegates ``fossph validate ...`` to :func:`main`; it also runs as
``python -m fossph.validate``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import FossphError, InputError, NumericalError


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (without the ``validate`` word), run the validation, return the exit status."""
    parser = argparse.ArgumentParser(
        prog="fossph validate",
        description="Regenerate the paper's tables and figures (report.md, report.json, PNG).")
    parser.add_argument("-o", "--output", type=Path, default=Path("results") / "validate",
                        help="output directory (default results/validate)")
    parser.add_argument("--quick", action="store_true",
                        help="coarser sizes and references, fewer times (about a minute)")
    parser.add_argument("--no-figures", action="store_true", help="numbers only, no PNG figures")
    parser.add_argument("-q", "--quiet", action="store_true")
    args = parser.parse_args(argv)
    from . import run_validation

    log = None if args.quiet else (lambda msg: print(f"fossph validate: {msg}", file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    try:
        results = run_validation(args.output, quick=args.quick, figures=not args.no_figures, log=log)
    except InputError as err:
        print(f"fossph validate: error: {err}", file=sys.stderr)
        return 2
    except (NumericalError, FossphError) as err:
        print(f"fossph validate: failure: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fossph validate: interrupted", file=sys.stderr)
        return 130
    if not args.quiet:
        t2 = results["table2"]
        print(f"fossph validate ({'quick' if args.quick else 'full'}): {time.perf_counter() - t0:.1f} s; "
              f"report in {args.output / 'report.md'}")
        print(f"  Table 1 smallest fitted order {results['table1']['order']:.3f}; plate centre error at 0.1 s "
              f"{t2['error']['0.1']:+.4f} C")
        if "efg" in t2:
            t3 = results.get("table3", {})
            ratio = t3.get("ratio_efg_fossph", {}).get("81")
            print(f"  EFG plate centre error at 0.1 s {t2['efg_error']['0.1']:+.4f} C"
                  + (f"; EFG / FO-SSPH cost per step at 81 x 81: {ratio:.3g} (paper "
                     f"{t3['paper_ratio_efg_fossph']['81']:.3g})" if ratio is not None else ""))
        if not results["meta"]["fem"]:
            print("  scikit-fem is not installed: FEM references left out (pip install 'fossph[validate]')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
