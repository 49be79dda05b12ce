"""
Radiation: a cooling fin with and without its radiative loss
============================================================

The shipped case ``radiating-fin``, built here in Python: a straight aluminium fin, 10 cm long and
1 cm thick, its base held at 200 C, its faces losing heat to air at 20 C by convection
(``h = 10 W/(m^2 K)``) and by grey-body radiation (emissivity 0.8) to surroundings at 20 C. Half the
thickness is modelled (the mid-plane ``ymin`` is insulated by symmetry). Radiation needs absolute
temperatures: with ``unit="C"`` the wall converts, ``T_abs = T + 273.15``.

The radiative wall is nonlinear in T; the implicit BDF2 integrator (error-controlled steps:
``dt=None``) solves each step by Newton's method with the exact derivative ``4 eps sigma T_abs^3``. The same fin
with convection alone shows what radiation adds, and its steady state has the classical closed
form of a fin with a convective tip.
"""

import matplotlib.pyplot as plt
import numpy as np

import fossph as fs

L, half = 0.1, 0.005  # m
p = fs.rectangle((81, 5), lower=(0.0, 0.0), upper=(L, half), smoothing=1.2)
aluminium = fs.Material(k=200.0, rho=2700.0, cp=900.0)
times = (30.0, 60.0, 120.0, 300.0)
faces = {
    "radiation + convection": fs.ConvectionRadiation(h=10.0, t_inf=20.0, emissivity=0.8, unit="C"),
    "convection only": fs.Convection(h=10.0, t_inf=20.0),
}
runs, steady = {}, {}
for label, face in faces.items():
    walls = {"xmin": fs.Dirichlet(200.0), "ymin": fs.Flux(0.0), "xmax": face, "ymax": face}
    model = fs.HeatModel(p, aluminium, walls)
    runs[label] = fs.Simulation(model, initial=20.0, dt=None, integrator="bdf2").run(times)
    steady[label] = fs.steady_state(model)
    tip = runs[label].probe([[L, half / 2]])[:, 0]
    print(f"{label}: scheme {model.scheme}, {runs[label].steps} BDF2 steps; tip T at t = {times} s: "
          f"{np.round(tip, 2)} C; steady {steady[label][np.argmax(p.x[:, 0])]:.2f} C")

# the convective fin's steady state, 1D: m^2 = h / (k t), t the half thickness, convective tip
m, hk = np.sqrt(10.0 / (200.0 * half)), 10.0 / (200.0 * np.sqrt(10.0 / (200.0 * half)))
xs = np.linspace(0, L, 101)
fin = 20.0 + 180.0 * (np.cosh(m * (L - xs)) + hk * np.sinh(m * (L - xs))) / (np.cosh(m * L) + hk * np.sinh(m * L))
print(f"fin formula (convection only): tip {fin[-1]:.2f} C")

# %%
# The temperature along the fin's mid-plane at each output and at steady state. Radiation takes
# about as much heat as convection at these temperatures (``eps sigma (T_abs^4 - T_sur^4)`` is about
# 1.6 kW/m^2 at 180 C, as is ``h (T - T_inf)``): the fin runs cooler. The convective fin's steady state
# is on the closed form (tip ``190.53 C``).

x = p.x
line = np.isclose(x[:, 1], 0.0)
order = np.argsort(x[line, 0])
fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
for (label, res), style in zip(runs.items(), ("-", "--")):
    for t, colour in zip(times, plt.cm.viridis(np.linspace(0, 0.85, len(times)))):
        ax.plot(100 * x[line, 0][order], res.at(t)[line][order], style, color=colour,
                label=f"t = {t:g} s" if style == "-" else None)
    ax.plot(100 * x[line, 0][order], steady[label][line][order], style, color="k", lw=2,
            label=f"steady, {label}")
ax.plot(100 * xs, fin, ":", color="tab:red", label="steady fin formula (convection)")
ax.set_xlabel("x [cm]")
ax.set_ylabel("T [C]")
ax.set_title("solid: radiation + convection; dashed: convection only")
ax.legend(fontsize=7, ncol=2)
plt.show()
