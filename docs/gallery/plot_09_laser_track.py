"""
A laser track: the peak temperature, the melt pool and the energy balance
=========================================================================

The shipped case ``laser-track`` (``fossph run laser-track``): a Gaussian spot follows a scan path
over a thin steel plate (2D, per metre of thickness), out along one line, a travel move with the
laser off, back along another, then the plate cools through its convection walls. What welders and
additive-manufacturing users look at is the *peak* temperature each point reached, not the field at
one time: :class:`fossph.app.observers.PeakTemperature` keeps it after every step (a run writes it as
the ``max_temperature`` field and draws ``peak.png``), and its contour at a melting temperature
outlines the melt pool (``[output] melt_temperature``). :class:`fossph.energy.EnergyBalance` sums the
heat in through each wall and from the source, against the change of the stored heat. Here on a
twice coarser spacing than the shipped case (the spot's radius 3 spacings), so that the page builds
in a few seconds.
"""

import matplotlib.pyplot as plt
import matplotlib.tri as mtri
import numpy as np

from fossph.app.case import CaseFile
from fossph.app.observers import PeakTemperature
from fossph.energy import EnergyBalance

case = CaseFile.load("laser-track", overrides=["domain.spacing=5e-4", "source.radius=1.5e-3"])
built = case.build()
sim = case.simulation(built)
peak, balance = PeakTemperature(built.model), EnergyBalance(built.model)
result = sim.run(case.times, [peak, balance])
print(balance.text(sim.T))

# %%
# The peak temperature over the whole run, with the melt pool outlined where it passed 400 C (the
# case's ``melt_temperature``), beside the field at the end of the run.

x = built.model.particles.x * 1e3  # mm
melt = case.output.melt_temperature
tri = mtri.Triangulation(x[:, 0], x[:, 1])
fig, (a, b) = plt.subplots(2, 1, figsize=(6.5, 6.2), constrained_layout=True)
c1 = a.tricontourf(tri, peak.values, levels=20, cmap="inferno")
a.tricontour(tri, peak.values, levels=[melt], colors="cyan", linewidths=1.2)
fig.colorbar(c1, ax=a, label="max T [C]")
a.set_title(f"peak temperature; melt pool (max T >= {melt:g} C) outlined")
c2 = b.tricontourf(tri, result.temperatures[-1], levels=20, cmap="inferno")
fig.colorbar(c2, ax=b, label="T [C]")
b.set_title(f"temperature at t = {result.times[-1]:g} s")
for ax in (a, b):
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")

# %%
# The balance: the source puts in ``eta P`` for the 2.8 s it is on, the convection walls take a
# little out. The positive stencils this case runs on do not conserve energy exactly at the walls;
# the imbalance they leave is reported, not hidden (docs/method.md, "Energy balance").

s = balance.summary(sim.T)
names = [*s["walls"], "source", "stored change"]
values = [*s["walls"].values(), s["source"], s["stored_change"]]
fig, ax = plt.subplots(figsize=(6, 3), constrained_layout=True)
ax.barh(names, np.abs(values), color=["tab:blue"] * len(s["walls"]) + ["tab:red", "k"])
ax.set_xscale("log")
ax.set_xlabel("|energy| [J per m of thickness]")
ax.set_title(f"relative imbalance {s['relative_imbalance']:.1e}")
plt.show()
