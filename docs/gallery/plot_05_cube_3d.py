"""
A 3D case from a case file: the cube's decaying sine mode
=========================================================

The shipped case ``cube-3d`` (``fossph examples cube-3d .`` copies it out): the unit cube at
``T = sin(pi x) sin(pi y) sin(pi z)``, ``T = 0`` on the six faces, whose exact solution decays as
``exp(-3 pi^2 t)``. The case file is read from Python with :class:`fossph.app.case.CaseFile`, with
the same ``KEY=VALUE`` overrides as ``fossph run --set``: 11^3 particles instead of 21^3.
:meth:`~fossph.app.case.CaseFile.build` assembles it and
:meth:`~fossph.app.case.CaseFile.simulation` gives the run the case file describes (here: scheme
``auto``, the automatic time step).
"""

import matplotlib.pyplot as plt
import numpy as np

from fossph.app.case import CaseFile

cf = CaseFile.load("cube-3d", overrides=["domain.n=11"])
case = cf.build()
print(f"{case.model.n} particles, scheme {case.model.scheme}; outputs at t = {case.times}")
result = cf.simulation(case).run(case.times)

x = result.particles.x
for t in case.times:
    err = np.max(np.abs(result.at(t) - case.exact(x, t)))
    print(f"t = {t:4.2f}   T(centre) = {result.probe([[0.5, 0.5, 0.5]], t)[0]:.5f}   "
          f"exact {np.exp(-3 * np.pi**2 * t):.5f}   max |T - exact| = {err:.2e}")

# %%
# The mid-plane ``z = 0.5`` at the last output, and the error over the particles of that plane.

t = case.times[-1]
plane = np.isclose(x[:, 2], 0.5)
T, E = result.at(t)[plane], case.exact(x, t)[plane]
fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True)
c1 = a.tricontourf(x[plane, 0], x[plane, 1], T, levels=20, cmap="viridis")
fig.colorbar(c1, ax=a, label="T")
a.set_title(f"z = 0.5, t = {t}")
c2 = b.tripcolor(x[plane, 0], x[plane, 1], T - E, shading="gouraud", cmap="viridis")
fig.colorbar(c2, ax=b, label="T - exact")
b.set_title("error on the mid-plane")
for ax in (a, b):
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
plt.show()
