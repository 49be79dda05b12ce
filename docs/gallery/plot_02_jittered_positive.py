"""
A jittered particle set: positive stencils where FO-SSPH has growing modes
==========================================================================

The paper's case 2 square (``T = -1`` at the start, ``T = 1`` on three walls, the top wall
insulated), but every interior particle moved by up to +-0.3 spacings. On such a set the paper's
two-pass FO-SSPH operator has eigenvalues of positive real part (growing modes): fossph's
growing-mode screen finds them before the first step and refuses the run with one line. The
positive stencils (``scheme="positive"``, :mod:`fossph.operators.positive`) have non-negative
off-diagonal weights on any particle set, so their operator is an M-matrix: no growing mode and
no new extremum. 21 x 21 particles here; the shipped case ``fossph run jittered-square`` is the
same problem on 51 x 51.
"""

import matplotlib.pyplot as plt
import numpy as np

import fossph as fs

p = fs.rectangle(21, smoothing=1.3, jitter=0.6, seed=1)  # jitter 0.6 = the full width, +-0.3 d
material = fs.Material(k=1.0, rho=1.0, cp=1.0)
walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Dirichlet(1.0), "ymin": fs.Dirichlet(1.0), "ymax": fs.Flux(0.0)}
times = (0.01, 0.05, 0.1)

try:
    fs.Simulation(fs.HeatModel(p, material, walls, scheme="fo-ssph"), initial=-1.0).run(times)
except fs.NumericalError as err:  # the growing-mode screen
    print("fo-ssph:", str(err).split(":")[0])

model = fs.HeatModel(p, material, walls, scheme="positive")
result = fs.Simulation(model, initial=-1.0).run(times)
for t, T in zip(times, result.probe([[0.5, 0.5]])[:, 0]):
    print(f"positive stencils: t = {t:4.2f}   T(0.5, 0.5) = {T:+.4f}")

# %%
# The operator's rows: every off-diagonal weight is non-negative and each row of a free particle
# sums to zero (constants are exact), so the diagonal is minus the sum of the others.

L = model.linear.tocsr()  # the assembled operator, (n, n) sparse
rows = np.flatnonzero(model.free)
coo = L[rows].tocoo()
off = coo.data[rows[coo.row] != coo.col]
print(f"{rows.size} free rows: smallest off-diagonal weight {off.min():.3g}, "
      f"largest |row sum| / |diagonal| {np.max(np.abs(L[rows].sum(axis=1).A1) / np.abs(L.diagonal()[rows])):.1e}")

# %%
# The particles and the field at t = 0.05 and t = 0.1. The insulated top wall lags the other three.

x = p.x
fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), constrained_layout=True)
axes[0].scatter(x[:, 0], x[:, 1], s=8, c=np.where(model.free, "tab:blue", "tab:red"))
axes[0].set_title("particles (red: Dirichlet walls)")
for ax, t in zip(axes[1:], times[1:]):
    c = ax.tricontourf(x[:, 0], x[:, 1], result.at(t), levels=np.linspace(-1, 1, 21), cmap="coolwarm")
    ax.set_title(f"positive stencils, t = {t} s")
fig.colorbar(c, ax=axes[1:], label="T")
for ax in axes:
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
plt.show()
