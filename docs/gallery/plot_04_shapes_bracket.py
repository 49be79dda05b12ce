"""
Real geometry: an L-shaped bracket around a hot bolt
====================================================

:mod:`fossph.shapes` fills polygons with holes (and extrusions, boxes and closed surfaces) with
particles: a lattice clipped to the domain, a layer of particles on every wall at the same spacing,
wall normals and the names of the edges. Here an L-shaped bracket (2 x 2 m, one quadrant cut away)
with a bolt hole held at 100 C, every outer edge cooled by convection to 20 C (``h = 2 W/(m^2 K)``).
The re-entrant corner of the L is a flux-type corner: the scheme picked for this linear problem
(``scheme="auto"``) is named by the model.

The ``geometry`` extra (shapely, trimesh) is needed: ``pip install 'fossph[geometry]'``. In a case
file the same domain is ``[domain] type = "polygon"`` (docs/case-format.md, "Geometry domains").
"""

import matplotlib.pyplot as plt
import matplotlib.tri as mtri
import numpy as np

import fossph as fs
from fossph import shapes

bracket = shapes.Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],
                         holes=[shapes.circle((0.5, 0.5), 0.25)], names="outer", hole_names=["bolt"])
p = shapes.generate(bracket, spacing=0.08, smoothing=1.1)
print(shapes.quality_report(p))

walls = {"bolt": fs.Dirichlet(100.0), "outer": fs.Convection(h=2.0, t_inf=20.0)}
model = fs.HeatModel(p, fs.Material(k=1.0, rho=1.0, cp=1.0), walls)
print("scheme:", model.scheme, "-", model.scheme_reason)

times = (0.05, 0.2, 1.0)
result = fs.Simulation(model, initial=20.0).run(times)
steady = fs.steady_state(model)
print(f"steady state: T between {steady.min():.2f} and {steady.max():.2f} C")

# %%
# The particles (walls coloured by name, with their outward normals) and the field at two times and at steady state.

x = p.x
# a triangulation of the particles without the triangles outside the bracket (the notch, the hole)
tri = mtri.Triangulation(x[:, 0], x[:, 1])
centroid = x[tri.triangles].mean(axis=1)
tri.set_mask(((centroid[:, 0] > 1) & (centroid[:, 1] > 1)) | (np.hypot(*(centroid - 0.5).T) < 0.25))
fig, axes = plt.subplots(1, 4, figsize=(15, 3.6), constrained_layout=True)
axes[0].scatter(x[:, 0], x[:, 1], s=3, c="0.6")
for name, wall in p.walls.items():
    axes[0].scatter(x[wall.index, 0], x[wall.index, 1], s=6, label=name)
    axes[0].quiver(x[wall.index, 0], x[wall.index, 1], wall.normal[:, 0], wall.normal[:, 1], scale=25, width=0.003)
axes[0].legend(loc="upper right")
axes[0].set_title(f"{p.n} particles")
levels = np.linspace(20, 100, 17)
fields = [(f"t = {t} s", result.at(t)) for t in times[1:]] + [("steady state", steady)]
for ax, (title, T) in zip(axes[1:], fields):
    c = ax.tricontourf(tri, T, levels=levels, cmap="inferno")
    ax.set_title(title)
fig.colorbar(c, ax=axes[1:], label="T [C]")
for ax in axes:
    ax.set_aspect("equal")
plt.show()
