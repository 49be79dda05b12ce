"""Serial against 2 MPI ranks on the plate, side by side (timing, not a test).

``python benchmarks/bench_mpi.py --sizes 641 1001 --repeat 3 [--ranks 2]``

For each size and repeat, one after the other in this invocation:

* serial: ``NUMBA_NUM_THREADS=2 fossph run plate --set domain.n=N --set time.end=0.002
  --set "time.output=[0.002]" --set time.dt=4e-6 -q`` at N = 641 (at N = 1001: dt = 1.64e-6,
  end = 8.2e-4: 4e-6 is above the stable limit there) (numba's threads = the machine's 2 cores,
  used by the compiled assembly; the explicit steps are single-threaded kernels);
* parallel: ``NUMBA_NUM_THREADS=1 mpiexec -n P fossph run plate ...`` (the same case; each rank
  one thread; ``fossph.parallel`` would also pick cores / ranks-per-node threads by itself).

500 predictor-corrector steps. Reported from each run's ``fossph.log``: the stepping phase
("finished ..., X s stepping") and the run ("completed: ..., Y s": from reading the case to the
final checkpoint), and the wall time of the whole command (Python start-up and imports
included). VTK and plots are off in both (``output.vtk=false``, ``output.plots=false``) so the
comparison is the solver's. Prints one markdown row per run and the ranges.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEPS = 500


def case_args(n: int) -> list[str]:
    """The plate at n^2, 500 steps: dt = 4e-6 at 641^2 (the issue's command), scaled with d^2 above
    (dt = 4e-6 exceeds the stable limit 1.9e-6 at 1001^2)."""
    dt = 4e-6 * min(1.0, (640 / (n - 1)) ** 2)
    dt = float(f"{dt:.3g}")
    end = float(f"{STEPS * dt:.6g}")
    return ["plate", "--set", f"domain.n={n}", "--set", f"time.end={end!r}", "--set", f"time.output=[{end!r}]",
            "--set", f"time.dt={dt!r}", "--set", "output.vtk=false", "--set", "output.plots=false", "-q"]


def _fossph() -> list[str]:
    exe = shutil.which("fossph", path=str(Path(sys.executable).parent)) or shutil.which("fossph")
    return [exe] if exe else [sys.executable, "-m", "fossph"]


def _mpiexec() -> str:
    exe = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
    if exe is None:
        raise SystemExit("mpiexec not found (pip install 'fossph[mpi]')")
    return exe


def run_one(n: int, ranks: int, out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_"))}
    env["NUMBA_NUM_THREADS"] = "2" if ranks == 1 else "1"
    cmd = [*_fossph(), "run", *case_args(n), "-o", str(out), "--force"]
    if ranks > 1:
        cmd = [_mpiexec(), "-n", str(ranks), *cmd]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    log = (out / "fossph.log").read_text()
    stepping = float(re.findall(r"([0-9.]+) s stepping", log)[-1])
    run = float(re.findall(r"completed: \d+ steps, ([0-9.]+) s", log)[-1])
    probe = re.findall(r"T in \[([^\]]+)\]", log)[-1]
    return {"stepping": stepping, "run": run, "wall": wall, "range": probe}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[641, 1001])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ranks", type=int, default=2)
    args = ap.parse_args(argv)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            for rep in range(args.repeat):
                for ranks in (1, args.ranks):
                    r = run_one(n, ranks, Path(tmp) / f"n{n}_p{ranks}")
                    rows.setdefault((n, ranks), []).append(r)
                    print(f"| {n}^2 | {ranks} | {rep + 1} | {r['stepping']:.2f} | {r['run']:.2f} | {r['wall']:.2f} "
                          f"| T in [{r['range']}] |", flush=True)
    print()
    print("| lattice | stepping s serial | stepping s 2 ranks | speed-up | run s serial | run s 2 ranks | speed-up "
          "| command wall s serial | 2 ranks | speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        s, p = rows[(n, 1)], rows[(n, args.ranks)]
        cells = []
        for key in ("stepping", "run", "wall"):
            a = [r[key] for r in s]
            b = [r[key] for r in p]
            # speed-ups of the runs paired in time (repeat i serial / repeat i parallel)
            ratio = [x / y for x, y in zip(a, b)]
            cells += [f"{min(a):.2f}-{max(a):.2f}", f"{min(b):.2f}-{max(b):.2f}", f"{min(ratio):.2f}-{max(ratio):.2f}"]
        print(f"| {n}^2 | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
