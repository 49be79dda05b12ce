"""
The paper's plate: FO-SSPH against the exact solution
=====================================================

The paper's case 3 (Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011): a 1 m square plate
at 0 C whose top wall is held at 500 C and whose other walls are held at 100 C, with
``k = 10 W/(m C)`` and ``k / (rho c_p) = 1 m^2/s``. :func:`fossph.cases.plate` builds it with the
paper's parameters (:mod:`fossph.paper_cases`); here on 41 x 41 particles instead of the paper's
81 x 81, so that the page builds in a few seconds (``fossph run plate`` runs the full size).
The exact transient is the series of :func:`fossph.reference.exact.plate`.
"""

import matplotlib.pyplot as plt
import numpy as np

import fossph as fs

case = fs.cases.plate(n=41)  # the paper's FO-SSPH, h = 1.1 d0, dt = 1e-4 s
times = (0.05, 0.1, 0.5, 1.0)
result = case.simulation().run(times)

centre = result.probe([[0.5, 0.5]])[:, 0]
exact = [fs.exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in times]
for t, T, E in zip(times, centre, exact):
    print(f"t = {t:4.2f} s   centre FO-SSPH {T:8.3f} C   exact {E:8.3f} C   error {T - E:+.3f} C")

# %%
# The field at t = 0.1 s and its error. The largest errors sit at the two top corners, where the
# wall data jump from 500 C to 100 C: no smooth discretisation resolves that on this spacing.

x = result.particles.x
t = 0.1
T = result.at(t)
E = fs.exact.plate(x[:, 0], x[:, 1], t)
fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True)
c1 = a.tricontourf(x[:, 0], x[:, 1], T, levels=20, cmap="inferno")
fig.colorbar(c1, ax=a, label="T [C]")
a.set_title(f"FO-SSPH, t = {t} s")
c2 = b.tricontourf(x[:, 0], x[:, 1], T - E, levels=20, cmap="RdBu_r")
fig.colorbar(c2, ax=b, label="T - exact [C]")
b.set_title("error against the exact series")
for ax in (a, b):
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")

# %%
# The centre temperature in time, against the exact series.

ts = np.linspace(0.01, 1.0, 60)
fig, ax = plt.subplots(figsize=(5, 3.5), constrained_layout=True)
ax.plot(ts, [fs.exact.plate(np.array([0.5]), np.array([0.5]), s)[0] for s in ts], "k-", label="exact")
ax.plot(times, centre, "o", label="FO-SSPH, 41 x 41")
ax.set_xlabel("t [s]")
ax.set_ylabel("T(0.5, 0.5) [C]")
ax.legend()
plt.show()
