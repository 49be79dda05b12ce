"""
Fourth order against quadratic finite elements on the plate
===========================================================

The paper's plate (case 3) once more, now asking how many unknowns each method needs for a given
accuracy at the centre. Three discretisations on n x n nodes:

* FO-SSPH, the paper's second-order scheme (``scheme="fo-ssph"``, explicit, dt = 1e-4 s);
* the fourth-order scheme (``scheme="fourth-order"``: compact Mehrstellen stencils with a mass
  operator, :mod:`fossph.operators.fourth`), stepped by adaptive SDIRK4 with a tolerance far below
  its spatial error;
* Lagrange P2 (quadratic) triangles from scikit-fem (:class:`fossph.reference.fem.HeatFEM`, the
  ``validate`` extra), BDF2 with steps up to 2e-4 s, on the same n x n nodes.

The error is the largest of ``|T(0.5, 0.5) - exact|`` over t = 0.05, 0.1 and 0.5 s, against the
exact series (:func:`fossph.reference.exact.plate`). The early times carry the error: the wall data
jump at the top corners.
"""

import matplotlib.pyplot as plt
import numpy as np

import fossph as fs
from fossph.paper_cases import PLATE
from fossph.reference.fem import HeatFEM

times = (0.05, 0.1, 0.5)
centre = [[0.5, 0.5]]
exact = np.array([fs.exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in times])


def fo_ssph(n):
    return fs.cases.plate(n=n).simulation().run(times).probe(centre)[:, 0]


def fourth(n):
    case = fs.cases.plate(n=n, scheme="fourth-order")
    sim = fs.Simulation(case.model, case.initial, dt=None, integrator="sdirk4", rtol=1e-8, atol=1e-10)
    return sim.run(times).probe(centre)[:, 0]


def p2(n):
    fem = HeatFEM(2, (n - 1) // 2, dict(PLATE.dirichlet), k=PLATE.k, capacity=PLATE.rho * PLATE.cp, order=2)
    res = fem.run(PLATE.initial, times, dt_max=2e-4)
    return np.array([res.evaluate(centre, t)[0] for t in times])


runs = {"FO-SSPH (2nd order)": (fo_ssph, (11, 21, 41)),
        "fourth-order": (fourth, (11, 15, 21)),
        "P2 finite elements": (p2, (11, 21, 41))}
errors = {}
for label, (solve, sizes) in runs.items():
    errors[label] = [float(np.max(np.abs(solve(n) - exact))) for n in sizes]
    print(f"{label:20s}", "   ".join(f"{n}^2: {e:.2e} C" for n, e in zip(sizes, errors[label])))

# %%
# Error against the number of nodes. The fourth-order scheme holds the centre within 0.025 C on
# 11 x 11 particles; FO-SSPH needs about 81 x 81 for 0.05 C (``fossph run plate``), P2 elements
# about 21 x 21 nodes. The shipped case ``fossph run plate-fourth`` is the 11 x 11 run.

fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
for (label, (_, sizes)), marker in zip(runs.items(), "osd"):
    ax.loglog(np.square(sizes), errors[label], marker + "-", label=label)
ax.set_xticks([121, 225, 441, 1681], ["11 x 11", "15 x 15", "21 x 21", "41 x 41"], minor=False)
ax.set_xticks([], minor=True)
ax.set_xlabel("nodes")
ax.set_ylabel("max |T(0.5, 0.5) - exact| [C]")
ax.legend()
ax.grid(True, which="both", alpha=0.3)
plt.show()
