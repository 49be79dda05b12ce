"""The default scheme on particles generated for a curved domain (issue 21, item 8; never run as a test).

    python benchmarks/bench_default_scheme.py                  # spacing 0.025, every row
    python benchmarks/bench_default_scheme.py --spacing 0.05   # quicker

The annulus 0.4 < r < 1 (:mod:`fossph.reference.annulus`: T = 0 on r = 1, a constant flux into the
body on the hole wall, T = ln r + the slowest radial mode), ``fossph.shapes.generate`` on the square
and hexagonal lattices, without and with jitter (``jitter=0.4``: interior moves up to +-0.2 d per
axis), run to t = 0.25 with the predictor-corrector at the automatic dt. For each scheme: the
growing mode's rate [1/s] and the gain the rule gives it (``fossph.stability``), whether the run
was accepted, refused or had rows repaired (``fossph.operators.auto``), and the max error at t_end.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import fossph as fs
from fossph import shapes
from fossph.errors import FossphError
from fossph.reference.annulus import annulus, annulus_flux

T_END = 0.25


def domain(segments: int = 256):
    return shapes.Polygon(shapes.circle((0, 0), 1.0, segments), holes=[shapes.circle((0, 0), 0.4, segments)],
                          names="outer", hole_names=["hole"])


def run(spacing: float, lattice: str, jitter: float, scheme: str | None) -> dict:
    p = shapes.generate(domain(), spacing, lattice=lattice, jitter=jitter)
    walls = {"outer": fs.Dirichlet(0.0), "hole": fs.Flux(annulus_flux())}
    t0 = time.perf_counter()
    kw = {} if scheme is None else {"scheme": scheme}
    try:
        model = fs.HeatModel(p, fs.Material(k=1.0), walls, **kw)
        sim = fs.Simulation(model, lambda x: annulus(x, 0.0))
        verdict = sim.growth_verdict(T_END)
        res = sim.run([T_END])
    except FossphError as err:
        text = str(err)
        cut = text.find("; positive stencils on")
        return {"n": p.n, "error": None, "note": "refused: " + (text[:90] + "..." if cut < 0 else text[cut + 2:])}
    err = float(np.abs(res.at(T_END) - annulus(p.x, T_END)).max())
    note = ""
    if verdict is not None:
        note = f"mode +{verdict['rate']:.3g} 1/s, gain x{np.exp(verdict['log_factor']):.3g} (accepted);"
    if sim.repair is not None:
        note += f" {sim.repair.text}"
    name = model.scheme if model.scheme_requested != "auto" else f"auto -> {model.scheme}"
    return {"n": p.n, "error": err, "scheme": name, "note": note.strip(), "s": time.perf_counter() - t0}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.025)
    args = ap.parse_args(argv)
    print(f"annulus 0.4 < r < 1, spacing {args.spacing}, t_end {T_END}")
    print("| lattice | jitter | scheme named | particles | resolved | max error | growing mode / repair | s |")
    print("|---|---|---|---|---|---|---|---|")
    for jitter in (0.0, 0.4):
        for lattice in ("square", "hexagonal"):
            for named in ("fo-ssph", "positive", "fourth-order", None):
                r = run(args.spacing, lattice, jitter, named)
                e = "-" if r["error"] is None else f"{r['error']:.3g}"
                print(f"| {lattice} | {jitter} | {named or '(none)'} | {r['n']} | {r.get('scheme', '-')} | {e} | "
                      f"{r['note']} | {r.get('s', 0):.1f} |", flush=True)


if __name__ == "__main__":
    main()
