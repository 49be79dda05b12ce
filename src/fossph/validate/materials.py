"""The "materials and radiation" section of ``fossph validate``: each scheme on the cases with an exact
solution (:mod:`fossph.reference.materials`; the radiation closed forms of :mod:`fossph.reference`).

Cases (docs/method.md, "Materials and interfaces" and "Radiation walls"):

* ``wall`` / ``wall_contact``: a three-layer wall, steady, perfect contact / contact conductances on
  both inner faces (twinned particles), ``T = 1`` and ``T = 0`` at the ends; piecewise linear exact;
* ``wire`` / ``wire_contact``: the insulated wire on concentric rings of particles (an interface
  ring at ``r = a`` with radial normals), steady, the centre temperature against the closed form;
  ``wire_generated``: the same on particles generated from a :mod:`fossph.shapes` assembly of a disc
  and an annulus, where this build has assemblies;
* ``contact_10`` / ``contact_1000`` / ``contact_10_hc``: two semi-infinite bodies brought into
  contact (1D on [-1, 1], from the exact field at an early time to a time the ends do not feel),
  conductivity ratios 10 and 1000 with equal diffusivities (``rho c_p`` in the same ratio, so one
  spacing resolves both bodies), perfect contact and a contact conductance;
* ``radiation_slab``: a slab with a fixed temperature at one end and radiation at the other
  (steady), and ``radiation_lumped``: the radiative cooling of a highly conducting slab against
  the lumped closed form.

A scheme that does not support a case is refused by the model (one-line
:class:`fossph.errors.InputError`); its cell reads ``refused: <message>``, and a run that fails reads
``failed: <message>``, so the section runs whatever the registry's schemes support.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InputError, NumericalError
from ..material import Material
from ..materials import Materials, regions_from_boxes, split_interface
from ..model import HeatModel
from ..particles import Interface, Particles, Wall
from ..reference.materials import InsulatedWire, LayeredWall, SemiInfiniteContact
from ..reference.norms import observed_order
from .config import Config

# -- the cases' parameters ------------------------------------------------------------------------
#: three-layer wall: conductivities (neighbour ratios 1e3 and 1e2), thicknesses, contact conductances
WALL_K = (1.0, 1000.0, 10.0)
WALL_L = (0.3, 0.4, 0.3)
WALL_CONTACT = (5.0, 50.0)
#: the insulated wire of issue 22: radii, source, convection, conductivities; contact conductance
WIRE = {"a": 2.0, "b": 3.0, "source": 5.0, "h": 7.0, "k_wire": 101.0, "k_insulation": 11.0}
WIRE_CONTACT = 40.0
#: two semi-infinite bodies: T_1 on x < 0, T_2 on x > 0; the runs start from the exact field at
#: CONTACT_START (smooth either side: a sampled step would cap every scheme's order at 2) and end
#: at CONTACT_TIME, when the ends x = -1, 1 (held at T_1, T_2) differ from the semi-infinite field
#: by erfc(1 / (2 sqrt(CONTACT_TIME))) = erfc(5) = 1.5e-12 (diffusivity 1 in both bodies)
CONTACT_T = (1.0, 0.0)
CONTACT_START = 0.0025
CONTACT_TIME = 0.01
CONTACT_HC = 5.0
#: radiation slab: length, k, fixed temperature [K], emissivity, surroundings [K]
SLAB = {"length": 0.1, "k": 50.0, "t_fixed": 1000.0, "emissivity": 0.8, "t_surroundings": 300.0}
#: lumped radiative cooling: a slab insulated at x = 0, radiating at x = length (Biot number
#: 4 eps sigma T^3 length / k = 1.8e-4: the lumped model's error is ~5e-6 of T_0 at the end time);
#: thickness, k, rho, cp, initial [K], emissivity, surroundings [K], end time [s] (1000 K -> 650 K),
#: and the fixed sdirk4 step [s] (its time error ~1e-7 of T_0, with fewer Newton solves than adaptive steps)
LUMPED = {"length": 0.01, "k": 1.0e4, "rho": 1.0e3, "cp": 1.0e3, "t_initial": 1000.0, "emissivity": 0.8,
          "t_surroundings": 300.0, "time": 200.0, "dt": 10.0}
#: implicit runs (fourth order, radiation): adaptive sdirk4 with a tolerance far below the spatial error
RTOL = 1e-7

#: the implicit steps' linear solver: sparse LU (the problems are small)
SOLVER = "direct"

#: an error below this (every case's temperatures are of order 1, or the error is relative) is
#: round-off: no order is fitted
ROUND_OFF = 1e-11


def _attempt(func: Callable[[], dict]) -> dict:
    """``func()``, or ``{"refused": message}`` where the model refuses the case (InputError, or the
    growing-mode screen refusing the run) and
    ``{"failed": message}`` where the run fails (any other error, shown in the report's cell rather
    than ending the whole validation run)."""
    try:
        return func()
    except InputError as err:
        return {"refused": " ".join(str(err).split())}
    except NumericalError as err:  # the growing-mode screen refuses a run before its first step
        text = " ".join(str(err).split())
        return {"refused" if "has a growing mode" in text else "failed": text}
    except Exception as err:  # noqa: BLE001 -- a failing scheme is a result of the section
        return {"failed": f"{type(err).__name__}: " + " ".join(str(err).split())}


def _model(particles: Particles, materials: Materials | Material, walls: dict, **kw) -> HeatModel:
    """``HeatModel(particles, materials, walls, **kw)`` (its ``material`` takes a :class:`Materials`;
    the annotation there names :class:`Material`)."""
    material: Any = materials
    return HeatModel(particles, material, walls, **kw)


def _material_id(model: HeatModel) -> np.ndarray:
    """The material of every particle of a model of several materials."""
    assert model.materials is not None, "a model of several materials"
    return model.materials.material_id


def _steady(model: HeatModel) -> np.ndarray:
    from ..stepping import steady_state

    return np.asarray(model.temperatures(steady_state(model, solver=SOLVER)), dtype=float)


def _transient(model: HeatModel, initial, t_end: float, implicit: bool = False, t0: float = 0.0,
               dt: float | None = None) -> np.ndarray:
    """T at ``t_end`` from ``initial`` at ``t0``: sdirk4 for a scheme with a mass operator (or where
    ``implicit``), adaptive at :data:`RTOL` or at the fixed step ``dt``; else the explicit
    predictor-corrector at the automatic step."""
    from ..runner import Simulation

    if implicit or model.mass is not None:
        sim = Simulation(model, initial, dt=dt, integrator="sdirk4", rtol=RTOL, atol=RTOL * 1e-2, solver=SOLVER,
                         t0=t0, adaptive=dt is None)
    else:
        sim = Simulation(model, initial, dt=None, t0=t0)
    return np.asarray(sim.run([t_end]).at(t_end), dtype=float)


def _converge(spacings: list[float], run: Callable[[int, dict | None], float], sizes,
              keep: dict | None = None) -> dict:
    """Errors over ``sizes`` (``run(size, keep) -> error``; the finest run fills ``keep`` with its
    field for the figure) and their fitted order (None where an error is at round-off)."""
    errors = [float(run(n, keep if i == len(sizes) - 1 else None)) for i, n in enumerate(sizes)]
    out: dict[str, Any] = {"sizes": list(sizes), "spacing": spacings, "errors": errors, "error": errors[-1]}
    if len(errors) > 1 and min(errors) > ROUND_OFF:
        out["order"] = observed_order(spacings, errors)
    else:
        out["order"] = None
    return out


# -- the three-layer wall ---------------------------------------------------------------------------
def wall_case(n: int, contact: bool) -> tuple[Particles, Materials, LayeredWall]:
    """The three-layer wall on ``n`` lattice particles (faces on particles: ``n - 1`` a multiple of 10)."""
    from ..geometry import interval

    p = regions_from_boxes(interval(n), {"left": ([0.0], [WALL_L[0]]), "right": ([1.0 - WALL_L[2]], [1.0])})
    hc = {}
    if contact:
        for face, value in zip(("left|rest", "right|rest"), WALL_CONTACT):
            p = split_interface(p, face)
            hc[face] = value
    mats = Materials({"left": Material(k=WALL_K[0]), "middle": Material(k=WALL_K[1]), "right": Material(k=WALL_K[2])},
                     regions={"left": "left", "middle": "rest", "right": "right"}, contact=hc or None)
    return p, mats, LayeredWall(WALL_K, WALL_L, 1.0, 0.0, WALL_CONTACT if contact else None)


def _wall_error(scheme: str, n: int, contact: bool, keep: dict | None = None) -> float:
    from ..boundary import Dirichlet

    p, mats, exact = wall_case(n, contact)
    model = _model(p, mats, {"xmin": Dirichlet(1.0), "xmax": Dirichlet(0.0)}, scheme=scheme)
    T = _steady(model)
    layer = _material_id(model)  # materials in layer order
    x = p.x[:, 0]
    ex = exact.temperature(x, right_side=layer > exact.layer(x))
    if keep is not None:
        keep.update(x=x, T=T)
    return float(np.max(np.abs(T - ex)))


def run_wall(scheme: str, cfg: Config, keep: dict, contact: bool) -> dict:
    sizes = cfg.wall_sizes
    return _attempt(lambda: _converge([1.0 / (n - 1) for n in sizes], lambda n, kp: _wall_error(scheme, n, contact, kp),
                                      sizes, keep))


# -- the insulated wire on rings ---------------------------------------------------------------------
def ring_particles(a: float, b: float, per_radius: int, smoothing: float = 1.1) -> Particles:
    """Concentric rings of particles on the disc ``r <= b``: a centre particle, rings at spacing
    ``a / per_radius`` to ``r = a`` (the interface ring), rings at about that spacing to ``r = b``
    (wall ``outer``), each ring ``~ 2 pi r / d`` particles, odd rings turned by half a step. Regions
    ``wire`` and ``insulation`` share the interface ring ``wire|insulation`` (radial normals)."""
    d = a / per_radius
    shells = max(1, int(round((b - a) / d)))
    radii = np.concatenate([np.arange(per_radius + 1) * d, a + np.arange(1, shells + 1) * (b - a) / shells])
    local = np.where(radii <= a + 1e-12 * a, d, (b - a) / shells)
    edges = np.concatenate([[0.0], 0.5 * (radii[:-1] + radii[1:]), [b]])
    xs, vols, spacing, ring = [], [], [], []
    for j, r in enumerate(radii):
        count = 1 if j == 0 else max(6, int(round(2 * np.pi * r / local[j])))
        phi = (np.arange(count) + 0.5 * (j % 2)) * 2 * np.pi / count
        xs.append(r * np.column_stack([np.cos(phi), np.sin(phi)]))
        vols.append(np.full(count, np.pi * (edges[j + 1] ** 2 - edges[j] ** 2) / count))
        spacing.append(np.full(count, local[j] if j != per_radius else 0.5 * (d + local[-1])))
        ring.append(np.full(count, j))
    x, vol, sp_, rid = np.vstack(xs), np.concatenate(vols), np.concatenate(spacing), np.concatenate(ring)
    radial = np.zeros_like(x)
    r = np.linalg.norm(x, axis=1)
    radial[r > 0] = x[r > 0] / r[r > 0, None]
    iface = np.flatnonzero(rid == per_radius)
    outer = np.flatnonzero(rid == radii.size - 1)
    regions = {"wire": np.flatnonzero(rid <= per_radius), "insulation": np.flatnonzero(rid >= per_radius)}
    return Particles(x, vol, sp_, smoothing * sp_, walls={"outer": Wall(outer, radial[outer])}, regions=regions,
                     interfaces={"wire|insulation": Interface(("wire", "insulation"), iface, radial[iface])})


def generated_wire_particles(per_radius: int, smoothing: float = 1.1) -> Particles:
    """The insulated wire as a :class:`fossph.shapes.Assembly` of a disc and an annulus, generated at
    spacing ``a / per_radius`` (regions ``wire``, ``insulation``, interface ``wire|insulation``, wall
    ``outer``); an InputError where this build has no assemblies."""
    try:
        shapes = importlib.import_module("fossph.shapes")
        Assembly = shapes.Assembly
    except (ImportError, AttributeError) as err:
        raise InputError(f"fossph.shapes.Assembly is not in this build: {str(err).split(' (')[0]}") from None
    Polygon, circle, generate = shapes.Polygon, shapes.circle, shapes.generate
    a, b = WIRE["a"], WIRE["b"]
    domain = Assembly({"wire": Polygon(circle((0.0, 0.0), a)),
                       "insulation": Polygon(circle((0.0, 0.0), b), holes=[circle((0.0, 0.0), a)], names="outer")})
    return generate(domain, spacing=a / per_radius, smoothing=smoothing)


def wire_case(per_radius: int, contact: bool, generated: bool = False
              ) -> tuple[Particles, Materials, Callable, InsulatedWire]:
    """Particles (rings, or generated by :func:`generated_wire_particles`), materials, the source
    ``G(x, t, T)`` (``q`` inside ``r < a``; :class:`fossph.HeatModel` evaluates it just inside either
    side of the interface) and the exact solution of the insulated wire."""
    if generated:
        p = generated_wire_particles(per_radius)
    else:
        p = ring_particles(WIRE["a"], WIRE["b"], per_radius)
    hc = None
    if contact:
        p = split_interface(p, "wire|insulation")
        hc = {"wire|insulation": WIRE_CONTACT}
    mats = Materials({"wire": Material(k=WIRE["k_wire"]), "insulation": Material(k=WIRE["k_insulation"])}, contact=hc)
    a2, q = WIRE["a"] ** 2, WIRE["source"]

    def source(x, t, T):  # the model takes an interface particle's source from both sides
        return np.where(np.einsum("ij,ij->i", x, x) < a2, q, 0.0)

    exact = InsulatedWire(**WIRE, contact=WIRE_CONTACT if contact else None)
    return p, mats, source, exact


def _wire_error(scheme: str, per_radius: int, contact: bool, keep: dict | None = None,
                generated: bool = False) -> float:
    from ..boundary import Convection

    p, mats, source, exact = wire_case(per_radius, contact, generated)
    model = _model(p, mats, {"outer": Convection(WIRE["h"], 0.0)}, source=source, scheme=scheme)
    T = _steady(model)
    wire = _material_id(model) == 0
    centre = float(model.interpolate(T, np.zeros((1, 2)))[0])
    if keep is not None:
        keep.update(r=np.linalg.norm(p.x, axis=1), T=T, n=p.n,
                    max_error=float(np.max(np.abs(T - exact.at(p.x, wire))) / exact.centre))
    return abs(centre - exact.centre) / exact.centre


def run_wire(scheme: str, cfg: Config, keep: dict, contact: bool, generated: bool = False) -> dict:
    sizes = cfg.wire_per_radius if not contact else cfg.wire_per_radius[-1:]
    return _attempt(lambda: _converge([WIRE["a"] / m for m in sizes],
                                      lambda m, kp: _wire_error(scheme, m, contact, kp, generated), sizes, keep))


# -- two semi-infinite bodies in contact ------------------------------------------------------------------
def contact_case(n: int, ratio: float, hc: float | None):
    """Particles on [-1, 1] (body 1 the box x <= 0), materials (k and rho c_p times ``ratio`` in body
    2) and the exact solution."""
    from ..geometry import interval

    p = regions_from_boxes(interval(n, -1.0, 1.0), {"body1": ([-1.0], [0.0])})
    if hc is not None:
        p = split_interface(p, "body1|rest")
    mats = Materials({"body1": Material(k=1.0), "body2": Material(k=ratio, rho=ratio)},
                     regions={"body1": "body1", "body2": "rest"}, contact=None if hc is None else {"body1|rest": hc})
    exact = SemiInfiniteContact(1.0, 1.0, CONTACT_T[0], ratio, ratio, CONTACT_T[1], hc)
    return p, mats, exact


def _contact_error(scheme: str, n: int, ratio: float, hc: float | None, keep: dict | None = None) -> float:
    from ..boundary import Dirichlet

    p, mats, exact = contact_case(n, ratio, hc)
    model = _model(p, mats, {"xmin": Dirichlet(CONTACT_T[0]), "xmax": Dirichlet(CONTACT_T[1])}, scheme=scheme)
    first = _material_id(model) == 0
    x = p.x[:, 0]
    T = _transient(model, exact.temperature(x, CONTACT_START, first), CONTACT_TIME, t0=CONTACT_START)
    ex = exact.temperature(x, CONTACT_TIME, first)
    if keep is not None:
        keep.update(x=x, T=T)
    return float(np.max(np.abs(T - ex)))


def run_contact(scheme: str, cfg: Config, keep: dict, ratio: float, hc: float | None) -> dict:
    sizes = cfg.contact_sizes
    return _attempt(lambda: _converge([2.0 / (n - 1) for n in sizes],
                                      lambda n, kp: _contact_error(scheme, n, ratio, hc, kp), sizes, keep))


# -- radiation walls (the condition and the closed forms come with the radiation walls) -------------------
def _radiation():
    """``(Radiation, closed forms)``: the radiation wall and :mod:`fossph.reference.radiation`; an
    InputError saying they are missing from this build (the section then reports it per cell)."""
    try:
        Radiation = importlib.import_module("fossph").Radiation
        radiation = importlib.import_module("fossph.reference.radiation")
    except (ImportError, AttributeError) as err:
        raise InputError(f"radiation walls (fossph.Radiation, fossph.reference.radiation) are not in this build: "
                         f"{str(err).split(' (')[0]}") from None
    return Radiation, radiation


def _slab_error(scheme: str, n: int, keep: dict | None = None) -> float:
    from ..boundary import Dirichlet
    from ..geometry import interval

    Radiation, closed = _radiation()
    s = SLAB
    p = interval(n, 0.0, s["length"])
    model = HeatModel(p, Material(k=s["k"]), {"xmin": Dirichlet(s["t_fixed"]),
                                              "xmax": Radiation(s["emissivity"], s["t_surroundings"], unit="K")},
                      scheme=scheme)
    T = _steady(model)
    surface = closed.slab_wall_temperature(s["t_fixed"], s["length"], s["k"], s["emissivity"], s["t_surroundings"])
    x = p.x[:, 0]
    ex = s["t_fixed"] + (surface - s["t_fixed"]) * x / s["length"]  # linear: k is constant
    if keep is not None:
        keep.update(x=x, T=T, exact=ex)
    return float(np.max(np.abs(T - ex)) / s["t_fixed"])


def _lumped_error(scheme: str, n: int, keep: dict | None = None) -> float:
    from ..boundary import Flux
    from ..geometry import interval

    Radiation, closed = _radiation()
    s = LUMPED
    p = interval(n, 0.0, s["length"])
    model = HeatModel(p, Material(k=s["k"], rho=s["rho"], cp=s["cp"]),
                      {"xmin": Flux(0.0), "xmax": Radiation(s["emissivity"], s["t_surroundings"], unit="K")},
                      scheme=scheme)
    T = _transient(model, s["t_initial"], s["time"], implicit=True, dt=s["dt"])
    mean = float(np.sum(p.volume * T) / np.sum(p.volume))
    # a slab radiating from one face: A / V = 1 / length
    lumped = closed.lumped_temperature(s["time"], s["t_initial"], s["t_surroundings"], s["emissivity"],
                                       s["rho"] * s["cp"], s["length"], 1.0)
    if keep is not None:
        keep.update(x=p.x[:, 0], T=T, lumped=lumped)
    return abs(mean - lumped) / s["t_initial"]


def run_radiation(scheme: str, cfg: Config, keep: dict, lumped: bool) -> dict:
    # the lumped case: one size (its error is the lumped model's, O(Biot number), not the scheme's)
    sizes = (cfg.lumped_size,) if lumped else cfg.radiation_sizes
    length = LUMPED["length"] if lumped else SLAB["length"]
    err = _lumped_error if lumped else _slab_error
    return _attempt(lambda: _converge([length / (n - 1) for n in sizes], lambda n, kp: err(scheme, n, kp), sizes, keep))


# -- the section ---------------------------------------------------------------------------------------
Runner = Callable[[str, Config, dict], dict]

#: case name -> (label of its row in the report, runner(scheme, cfg, keep))
CASES: dict[str, tuple[str, Runner]] = {
    "wall": ("three-layer wall, perfect contact: max abs error", lambda s, c, k: run_wall(s, c, k, False)),
    "wall_contact": ("three-layer wall, h_c on both faces: max abs error", lambda s, c, k: run_wall(s, c, k, True)),
    "wire": ("insulated wire on rings: centre, relative error", lambda s, c, k: run_wire(s, c, k, False)),
    "wire_contact": ("insulated wire on rings, h_c at r = a: centre, relative error",
                     lambda s, c, k: run_wire(s, c, k, True)),
    "wire_generated": ("insulated wire, generated particles (shapes.Assembly): centre, relative error",
                       lambda s, c, k: run_wire(s, c, k, False, generated=True)),
    "contact_10": ("semi-infinite contact, ratio 10: max abs error", lambda s, c, k: run_contact(s, c, k, 10.0, None)),
    "contact_1000": ("semi-infinite contact, ratio 1000: max abs error",
                     lambda s, c, k: run_contact(s, c, k, 1000.0, None)),
    "contact_10_hc": (f"semi-infinite contact, ratio 10, h_c = {CONTACT_HC:g}: max abs error",
                      lambda s, c, k: run_contact(s, c, k, 10.0, CONTACT_HC)),
    "radiation_slab": ("radiation slab, steady: max abs error / T_fixed", lambda s, c, k: run_radiation(s, c, k, False)),
    "radiation_lumped": ("lumped radiative cooling: mean T error / T_0", lambda s, c, k: run_radiation(s, c, k, True)),
}


def run_materials(cfg: Config):
    """Every case of :data:`CASES` with every scheme of ``cfg.materials_schemes``: ``(numbers, data)``,
    ``numbers["cases"][case][scheme]`` the errors, fitted order and sizes (or ``refused`` / ``failed``),
    ``data[case][scheme]`` the finest run's field (the figure's)."""
    import time

    out: dict[str, Any] = {"cases": {}, "labels": {name: label for name, (label, _) in CASES.items()},
                           "seconds": {}}
    data: dict[str, dict[str, dict]] = {}
    for name, (_, runner) in CASES.items():
        t0 = time.perf_counter()
        out["cases"][name], data[name] = {}, {}
        for s in cfg.materials_schemes:
            keep: dict = {}
            entry = out["cases"][name][s] = runner(s, cfg, keep)
            if keep:
                data[name][s] = keep
                if "max_error" in keep:
                    entry["max_error"] = keep["max_error"]
        out["seconds"][name] = time.perf_counter() - t0
    out["schemes"] = list(cfg.materials_schemes)
    out["parameters"] = {"wall": {"k": WALL_K, "thickness": WALL_L, "contact": WALL_CONTACT},
                         "wire": {**WIRE, "contact": WIRE_CONTACT, "centre": InsulatedWire(**WIRE).centre},
                         "contact": {"t1": CONTACT_T[0], "t2": CONTACT_T[1], "start": CONTACT_START, "time": CONTACT_TIME,
                                     "h_c": CONTACT_HC},
                         "slab": SLAB, "lumped": LUMPED}
    return out, data
