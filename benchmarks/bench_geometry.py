"""Time particle generation for about 1e6 particles (not a test).

    python benchmarks/bench_geometry.py            # both cases, ~1e6 particles each
    python benchmarks/bench_geometry.py --n 2e5    # smaller

Cases:
* 2D: a 2 x 1 plate with three circular holes (512-gons) and a rectangular notch;
* 3D: a closed STL surface (a torus of 2 x 4096 triangles, written to a temporary
  binary STL and read back), filled on the cubic lattice.

Prints the time of each stage: reading/validating the domain, generating the
particles (boundary layer, lattice clipping, clearance) and the quality report.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path


def plate(shapes):
    holes = [shapes.circle((0.45, 0.5), 0.2), shapes.circle((1.1, 0.5), 0.15), shapes.circle((1.6, 0.35), 0.12)]
    outer = [(0, 0), (2, 0), (2, 1), (1.5, 1), (1.5, 0.8), (1.3, 0.8), (1.3, 1), (0, 1)]
    return shapes.Polygon(outer, holes=holes, names={"left": [7], "right": [1], "notch": [3, 4, 5]},
                          hole_names=["h0", "h1", "h2"])


def torus_stl(path: Path) -> Path:
    import trimesh

    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=128, minor_sections=32)
    mesh.export(path)
    return path


def main() -> None:
    from fossph import shapes

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=float, default=1e6, help="target particle count (default 1e6)")
    ap.add_argument("--no-quality", action="store_true", help="skip the quality report")
    args = ap.parse_args()

    t0 = time.perf_counter()
    dom = plate(shapes)
    t1 = time.perf_counter()
    d = math.sqrt(dom.area / args.n)
    p = shapes.generate(dom, d)
    t2 = time.perf_counter()
    print(f"2D plate with 3 holes and a notch: d = {d:.3g}, {p.n} particles "
          f"({int(p.boundary_mask().sum())} on walls); domain {t1 - t0:.2f} s, generate {t2 - t1:.2f} s")
    if not args.no_quality:
        q = shapes.quality_report(p)
        print(f"  quality report {time.perf_counter() - t2:.2f} s: cond max {q.worst_condition:.3g}, "
              f"neighbours {q.neighbours_min}-{q.neighbours_max}")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        stl = torus_stl(Path(tmp) / "torus.stl")
        t1 = time.perf_counter()
        surf = shapes.read_surface(stl)
        t2 = time.perf_counter()
        d = (surf.volume / args.n) ** (1.0 / 3.0)
        p = shapes.generate(surf, d)
        t3 = time.perf_counter()
    print(f"3D STL torus ({surf.faces.shape[0]} triangles): d = {d:.3g}, {p.n} particles "
          f"({int(p.boundary_mask().sum())} on the surface); write STL {t1 - t0:.2f} s, read+validate {t2 - t1:.2f} s, "
          f"generate {t3 - t2:.2f} s")
    if not args.no_quality:
        q = shapes.quality_report(p)
        print(f"  quality report {time.perf_counter() - t3:.2f} s: cond max {q.worst_condition:.3g}, "
              f"neighbours {q.neighbours_min}-{q.neighbours_max}")



if __name__ == "__main__":
    main()
