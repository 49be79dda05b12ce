"""
Several materials: a bolted joint and an insulated wire
=======================================================

Two shipped cases with several materials (``[materials.NAME]`` tables, each with its region), both
with a steady exact solution:

* ``two-material-plate``: aluminium (left half, ``k = 200``) bolted to steel (right half, ``k = 50``)
  with a contact resistance ``R = 1e-4 m^2 K/W`` at the joint, 100 C on the left edge, 0 C on the
  right. The interface particles are *twinned* (one copy per side) and the joint drops ``q R``.
* ``insulated-wire``: a heated core (``k = 101``, radius 2) inside insulation (``k = 11``, radius 3)
  cooled by convection, a :class:`fossph.shapes.Assembly` of two regions sharing the circle
  ``r = 2`` (perfect contact); the exact profile is
  :class:`fossph.reference.materials.InsulatedWire`.

Both run here from their case files as shipped but for the wire's spacing (0.25 instead of 0.2).
"""

import matplotlib.pyplot as plt
import numpy as np

from fossph.app.case import CaseFile
from fossph.reference.materials import InsulatedWire

joint = CaseFile.load("two-material-plate")
case = joint.build()
plate = joint.simulation(case).run(case.times)
print(f"two-material-plate: {case.model.n} particles, scheme {case.model.scheme}")

# the steady exact profile: q = 100 / (L_al / k_al + R + L_st / k_st)
q = 100.0 / (0.05 / 200.0 + 1e-4 + 0.05 / 50.0)
t_al, t_st = 100.0 - q * 0.05 / 200.0, q * 0.05 / 50.0  # the two sides of the joint
print(f"joint: exact {t_al:.3f} / {t_st:.3f} C (drop {q * 1e-4:.3f} C)")

wire = CaseFile.load("insulated-wire", overrides=["domain.spacing=0.25"])
wcase = wire.build()
wres = wire.simulation(wcase).run(wcase.times)
exact = InsulatedWire(a=2.0, b=3.0, k_wire=101.0, k_insulation=11.0, source=5.0, h=7.0)
xw = wres.particles.x
err = np.max(np.abs(wres.at(wcase.times[-1]) - exact.at(xw)))
print(f"insulated-wire: {wcase.model.n} particles, scheme {wcase.model.scheme}, "
      f"T(0) = {wres.probe([[0.0, 0.0]], wcase.times[-1])[0]:.4f} (exact {exact.centre:.4f}), "
      f"max |T - exact| = {err:.1e}")

# %%
# Left: the plate's temperature along its mid-line at each output time, the steady exact profile
# dashed (the twinned joint particles give the two values at x = 0.05). Right: the wire's steady
# temperature against the radius, every particle, with the exact profile.

xp = plate.particles.x
row = np.isclose(xp[:, 1], 0.025)
fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
for t in case.times:
    order = np.argsort(xp[row, 0], kind="stable")
    a.plot(xp[row, 0][order], plate.at(t)[row][order], ".-", label=f"t = {t:g} s")
a.plot([0, 0.05, 0.05, 0.1], [100, t_al, t_st, 0], "k--", lw=1, label="steady, exact")
a.set_xlabel("x [m]")
a.set_ylabel("T [C]")
a.set_title("aluminium | steel, contact resistance")
a.legend(fontsize=8)
r = np.linalg.norm(xw, axis=1)
b.plot(r, wres.at(wcase.times[-1]), ".", ms=3, label="fossph, every particle")
rs = np.linspace(0, 3, 301)
b.plot(rs, exact.temperature(rs), "k-", lw=1, label="exact")
b.axvline(2.0, color="0.7", lw=0.8)
b.set_xlabel("r")
b.set_ylabel("T")
b.set_title("insulated wire, steady")
b.legend()
plt.show()
