"""The computations behind every table and figure of the paper (the paper's section 5).

Each ``run_*`` function returns ``(numbers, data)``: ``numbers`` is JSON-ready (string keys
for sizes and times, as in ``report.json``), ``data`` holds the arrays the figures draw.
Every number comes from running fossph (or the scikit-fem reference, or an exact solution).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import cases, geometry
from ..blas import one_thread
from ..errors import FossphError, StabilityError
from ..model import HeatModel
from ..paper_cases import LINEAR_1D, NONLINEAR_1D, NONLINEAR_PAIRS, PLATE, SQUARE_DIRICHLET, SQUARE_INSULATED_TOP
from ..reference import exact
from ..reference.norms import observed_order
from ..runner import Simulation
from . import paper
from .config import Config


def key(v: float | int) -> str:
    """JSON key of a size (``"21"``) or a time (``"0.02"``, ``"1.0"``)."""
    return str(v) if isinstance(v, (int, np.integer)) else repr(float(v))


def simulation(model: HeatModel, initial, dt: float | None) -> tuple[Simulation, str]:
    """A simulation at the paper's ``dt`` if it is stable for this model, else at the automatic step."""
    try:
        return Simulation(model, initial, dt=dt), "paper"
    except StabilityError:
        return Simulation(model, initial, dt=None), "automatic"


#: the fourth-order scheme's runs: sdirk4 with a tolerance well below its spatial error, so the
#: numbers show the scheme and not the time step
FOURTH_RTOL = 1e-8


def fourth_simulation(model: HeatModel, initial) -> Simulation:
    """A run of a ``scheme="fourth-order"`` model: adaptive sdirk4 at :data:`FOURTH_RTOL`."""
    return Simulation(model, initial, dt=None, integrator="sdirk4", rtol=FOURTH_RTOL, atol=FOURTH_RTOL * 1e-2)


# -- case 1 ------------------------------------------------------------------------------------
def linear_1d_model(n: int, scheme: str = "fo-ssph", grading: float = 0.0, volumes: str = "lattice") -> HeatModel:
    """The paper's case 1 on ``n`` particles; ``volumes`` ``"lattice"`` (fossph's default) or ``"number-density"``."""
    p = cases.particles(LINEAR_1D, n, grading=geometry.sine_grading(grading) if grading else None)
    if volumes == "number-density":
        p = p.with_volume(geometry.number_density_volume(p))
    return HeatModel(p, cases.material(LINEAR_1D), cases.conditions(LINEAR_1D), scheme=scheme)


def _case1_run(n, scheme, grading, volumes, times):
    model = linear_1d_model(n, scheme, grading, volumes)
    if model.spec.capabilities.mass:  # a mass operator: the fourth-order scheme's implicit run
        sim, dt_kind = fourth_simulation(model, LINEAR_1D.initial), "sdirk4"
    else:
        sim, dt_kind = simulation(model, LINEAR_1D.initial, LINEAR_1D.dt)
    res = sim.run(times)
    x = model.particles.x[:, 0]
    mid = int(np.argmin(np.abs(x - 0.5)))
    point = {key(t): float(abs(res.at(t)[mid] - exact.linear_1d(x[mid], t))) for t in times}
    l2 = {key(t): exact.relative_l2(res.at(t), exact.linear_1d(x, t)) for t in times}
    return {"point": point, "l2": l2, "dt": sim.dt, "dt_kind": dt_kind, "x_mid": float(x[mid])}, (x, res.temperatures)


def run_case1(cfg: Config):
    """Table 1, Fig. 1a/1b and Fig. 2."""
    times = paper.TABLE1_TIMES
    out: dict = {"paper": {key(n): {key(t): v for t, v in row.items()} for n, row in paper.TABLE1.items()}}
    variants = {}
    for volumes in ("lattice", "number-density"):
        runs = {n: _case1_run(n, "fo-ssph", 0.0, volumes, times)[0] for n in cfg.table1_sizes}
        variants[volumes] = runs
    default = variants["lattice"]
    out["fossph"] = {key(n): r["point"] for n, r in default.items()}
    # the positive stencils beside FO-SSPH (in 1D the 3-point difference with lattice spacings)
    positive = {n: _case1_run(n, "positive", 0.0, "lattice", times)[0] for n in cfg.table1_sizes}
    out["positive"] = {key(n): r["point"] for n, r in positive.items()}
    out["positive_l2"] = {key(n): r["l2"] for n, r in positive.items()}
    pdx = [1.0 / (n - 1) for n in cfg.table1_sizes]
    out["positive_order_by_time"] = {key(t): observed_order(pdx, [positive[n]["point"][key(t)] for n in cfg.table1_sizes])
                                     for t in times}
    # the fourth-order scheme (in 1D Numerov's compact form with its mass operator)
    fourth = {n: _case1_run(n, "fourth-order", 0.0, "lattice", times)[0] for n in cfg.table1_sizes}
    out["fourth"] = {key(n): r["point"] for n, r in fourth.items()}
    out["fourth_l2"] = {key(n): r["l2"] for n, r in fourth.items()}
    out["fourth_order_by_time"] = {key(t): observed_order(pdx, [fourth[n]["point"][key(t)] for n in cfg.table1_sizes])
                                   for t in times}
    out["fossph_number_density"] = {key(n): r["point"] for n, r in variants["number-density"].items()}
    out["l2"] = {key(n): r["l2"] for n, r in default.items()}
    out["l2_number_density"] = {key(n): r["l2"] for n, r in variants["number-density"].items()}
    dx = [1.0 / (n - 1) for n in cfg.table1_sizes]
    for name, runs in (("", default), ("_number_density", variants["number-density"])):
        point_orders = {key(t): observed_order(dx, [runs[n]["point"][key(t)] for n in cfg.table1_sizes]) for t in times}
        l2_orders = {key(t): observed_order(dx, [runs[n]["l2"][key(t)] for n in cfg.table1_sizes]) for t in times}
        out["order_by_time" + name] = point_orders
        out["l2_order_by_time" + name] = l2_orders
    out["order"] = min(out["order_by_time"].values())
    out["order_number_density"] = min(out["order_by_time_number_density"].values())
    paper_dx = [1.0 / (n - 1) for n in paper.TABLE1]
    out["paper_order_by_time"] = {key(t): observed_order(paper_dx, [paper.TABLE1[n][t] for n in paper.TABLE1])
                                  for t in times}
    out["ratio_to_paper"] = {key(n): {key(t): default[n]["point"][key(t)] / paper.TABLE1[n][t] for t in times}
                             for n in cfg.table1_sizes if n in paper.TABLE1}
    out["volumes_default"] = "lattice"
    out["dt"] = {key(n): r["dt"] for n, r in default.items()}

    # Fig. 1: SPH vs FO-SSPH vs exact, uniform and non-uniform particles
    fig1 = {}
    for label, grading in (("uniform", 0.0), ("nonuniform", cfg.grading_1d)):
        panel = {}
        for name in ("sph", "fo-ssph", "positive"):
            r, (x, T) = _case1_run(cfg.fig1_n, name, grading, "lattice", cfg.fig1_times)
            panel[name] = {"x": x, "T": T, "l2": r["l2"], "dt": r["dt"], "dt_kind": r["dt_kind"]}
        fig1[label] = panel
    out["fig1"] = {label: {s: {"l2": v["l2"], "dt": v["dt"], "dt_kind": v["dt_kind"]} for s, v in panel.items()}
                   for label, panel in fig1.items()}
    out["fig1"]["n"] = cfg.fig1_n
    out["fig1"]["grading"] = cfg.grading_1d
    out["fig1"]["spacing_ratio"] = (1 + cfg.grading_1d) / (1 - cfg.grading_1d)
    data = {"fig1": fig1, "fig1_times": cfg.fig1_times, "sizes": cfg.table1_sizes, "times": times,
            "l2": {n: [default[n]["l2"][key(t)] for t in times] for n in cfg.table1_sizes},
            "l2_orders": out["l2_order_by_time"],
            "positive_l2": {n: [positive[n]["l2"][key(t)] for t in times] for n in cfg.table1_sizes}}
    return out, data


# -- FEM reference -----------------------------------------------------------------------------
def fem_available() -> bool:
    try:
        import skfem  # noqa: F401
    except ImportError:
        return False
    return True


def _fem(dim, walls, elements, dt_max, times, initial, k=1.0, dk=None, capacity=1.0, growth=1.15):
    from ..reference.fem import HeatFEM

    problem = HeatFEM(dim, elements, walls, k=k, dk=dk, capacity=capacity, order=2)
    res = problem.run(initial, times, dt_max=dt_max, dt_min=min(1e-7, dt_max * 1e-4), growth=growth)
    res.info["growth"] = growth
    return res


# -- case 2 ------------------------------------------------------------------------------------
def run_square(cfg: Config):
    """Figs. 3a/3b and 4: the 2D dimensionless square, two boundary sets, fossph against FEM."""
    out: dict[str, Any] = {}
    data: dict[str, Any] = {}
    elements, dt_max = cfg.fem_2d
    for label, case in (("set1", SQUARE_DIRICHLET), ("set2", SQUARE_INSULATED_TOP)):
        p = cases.particles(case, cfg.square_n)
        bcs = cases.conditions(case)
        fem_walls = dict(case.dirichlet)  # the FEM reference's other walls are insulated
        model = HeatModel(p, cases.material(case), bcs, scheme="fo-ssph")
        sim, dt_kind = simulation(model, case.initial, case.dt)
        t0 = time.perf_counter()
        res = sim.run(cfg.square_times)
        wall = time.perf_counter() - t0
        line_y = 0.5 if label == "set1" else 1.0
        on_line = np.flatnonzero(np.abs(p.x[:, 1] - line_y) < 1e-12)
        on_line = on_line[np.argsort(p.x[on_line, 0])]
        entry = {"n": cfg.square_n, "dt": sim.dt, "dt_kind": dt_kind, "line_y": line_y, "seconds": wall,
                 "centre": {key(t): float(res.probe([[0.5, 0.5]], t)[0]) for t in cfg.square_times}}
        figdata = {"x": p.x, "T": res.temperatures, "line_x": p.x[on_line, 0],
                   "line_T": res.temperatures[:, on_line], "line_y": line_y}
        # the positive stencils on the same particles, at their own explicit bound
        psim, _ = simulation(HeatModel(p, cases.material(case), bcs, scheme="positive"), case.initial, case.dt)
        pres = psim.run(cfg.square_times)
        figdata["positive_line_T"] = pres.temperatures[:, on_line]
        entry["positive_dt"] = psim.dt
        # the fourth-order scheme on the same particles (Mehrstellen inside, RBF-FD on the insulated wall)
        fres = fourth_simulation(HeatModel(p, cases.material(case), bcs, scheme="fourth-order"), case.initial).run(
            cfg.square_times)
        if fem_available():
            fem = _fem(2, fem_walls, elements, dt_max, cfg.square_times, case.initial)
            xs = np.linspace(0.0, 1.0, 201)
            fine = np.column_stack([xs, np.full_like(xs, line_y)])
            diff = {key(t): float(np.max(np.abs(res.at(t) - fem.evaluate(p.x, t)))) for t in cfg.square_times}
            line = {key(t): float(np.max(np.abs(res.at(t)[on_line] - fem.evaluate(p.x[on_line], t))))
                    for t in cfg.square_times}
            entry["positive_max_diff_vs_fem"] = {key(t): float(np.max(np.abs(pres.at(t) - fem.evaluate(p.x, t))))
                                                 for t in cfg.square_times}
            entry["fourth_max_diff_vs_fem"] = {key(t): float(np.max(np.abs(fres.at(t) - fem.evaluate(p.x, t))))
                                               for t in cfg.square_times}
            entry.update({"fem": fem.info, "fem_seconds": fem.seconds, "max_diff_vs_fem": diff,
                          "line_max_diff_vs_fem": line,
                          "fem_centre": {key(t): float(fem.evaluate([[0.5, 0.5]], t)[0]) for t in cfg.square_times}})
            figdata.update({"fem_x": xs, "fem_line": np.array([fem.evaluate(fine, t) for t in cfg.square_times])})
        out[label] = entry
        data[label] = figdata
    data["times"] = cfg.square_times
    return out, data


# -- case 3 ------------------------------------------------------------------------------------
def plate_model(n: int, scheme: str = "fo-ssph", grading: float = 0.0) -> HeatModel:
    """The paper's dimensional plate on an ``n x n`` lattice (h = 1.1 d)."""
    p = cases.particles(PLATE, n, grading=geometry.sine_grading(grading) if grading else None)
    return HeatModel(p, cases.material(PLATE), cases.conditions(PLATE), scheme=scheme)


def plate_l2(model: HeatModel, T: np.ndarray, t: float) -> float:
    """Relative L2 error against the exact series over the non-Dirichlet (computed) particles."""
    free = model.free
    x, y = model.particles.x[free].T
    return exact.relative_l2(T[free], exact.plate(x, y, t))


# -- EFG (Belytschko, Lu & Gu 1994; fossph.efg) ---------------------------------------------------
#: largest EFG step per Table 2 output interval (ends 0.001, 0.01, 0.05, 0.1, 0.5, 1.0 s): BDF2 steps
#: small while the discontinuous start diffuses, large near the steady state (6 factorisations)
EFG_TABLE2_DT = (2.5e-4, 2.5e-4, 5e-4, 5e-4, 1e-2, 1e-2)


def efg_plate_problem(n: int, **kw):
    """The plate on the same ``n x n`` particles as FO-SSPH, for :class:`fossph.efg.EFGProblem`."""
    from ..efg import EFGProblem

    return EFGProblem(cases.particles(PLATE, n), cases.material(PLATE), cases.conditions(PLATE), **kw)


def efg_plate(n: int, times=paper.TABLE2_TIMES, dt=EFG_TABLE2_DT, method: str = "bdf2"):
    """EFG plate run through ``times``; returns ``(result, setup seconds)``."""
    t0 = time.perf_counter()
    problem = efg_plate_problem(n)
    setup = time.perf_counter() - t0
    return problem.run(PLATE.initial, times, dt=dt, method=method), setup


def run_plate(cfg: Config):
    """Fig. 5 and Table 2: centre temperature against the paper, the exact series and FEM."""
    times = tuple(sorted(set(paper.TABLE2_TIMES) | set(cfg.fig5_times)))
    model = plate_model(cfg.plate_n)
    sim, dt_kind = simulation(model, PLATE.initial, PLATE.dt)
    t0 = time.perf_counter()
    res = sim.run(times)
    wall = time.perf_counter() - t0
    centre = res.probe([[0.5, 0.5]])[:, 0]
    ex = np.array([float(exact.plate(0.5, 0.5, t)) for t in times])
    tk = paper.TABLE2_TIMES
    index = {t: i for i, t in enumerate(times)}
    out: dict[str, Any] = {
        "paper": {name: {key(t): v for t, v in row.items()} for name, row in paper.TABLE2.items()},
        "fossph": {key(t): float(centre[index[t]]) for t in tk},
        "exact": {key(t): float(ex[index[t]]) for t in tk},
        "error": {key(t): float(centre[index[t]] - ex[index[t]]) for t in tk},
        "paper_error": {name: {key(t): v - float(ex[index[t]]) for t, v in row.items()}
                        for name, row in paper.TABLE2.items()},
        "exact_steady_centre": float(exact.plate_steady(0.5, 0.5)),
        "l2": {key(t): plate_l2(model, res.at(t), t) for t in tk if t > 0.001},
        "n": cfg.plate_n, "dt": sim.dt, "dt_kind": dt_kind, "steps": res.steps, "seconds": wall,
    }
    # the positive stencils beside FO-SSPH, at their own explicit bound (below the paper's dt)
    psim, _ = simulation(plate_model(cfg.plate_n, "positive"), PLATE.initial, None)
    pc = psim.run(tk).probe([[0.5, 0.5]])[:, 0]
    out["positive"] = {key(t): float(pc[i]) for i, t in enumerate(tk)}
    out["positive_error"] = {key(t): out["positive"][key(t)] - out["exact"][key(t)] for t in tk}
    out["positive_dt"] = psim.dt
    # the fourth-order scheme on much smaller lattices (its point: the same accuracy with few particles)
    out["fourth"] = {}
    for n in cfg.fourth_plate_sizes:
        fc = fourth_simulation(plate_model(n, "fourth-order"), PLATE.initial).run(tk).probe([[0.5, 0.5]])[:, 0]
        out["fourth"][key(n)] = {key(t): float(fc[i]) for i, t in enumerate(tk)}
    out["fourth_error"] = {m: {key(t): v[key(t)] - out["exact"][key(t)] for t in tk} for m, v in out["fourth"].items()}
    efg, efg_setup = efg_plate(cfg.plate_n, tk)
    ec = efg.probe([[0.5, 0.5]])[:, 0]
    out["efg"] = {key(t): float(ec[i]) for i, t in enumerate(tk)}
    out["efg_error"] = {key(t): out["efg"][key(t)] - out["exact"][key(t)] for t in tk}
    xf, yf = model.particles.x[model.free].T
    out["efg_l2"] = {key(t): exact.relative_l2(efg.at(t)[model.free], exact.plate(xf, yf, t)) for t in tk if t > 0.001}
    out["efg_info"] = {**efg.info, "steps": efg.steps, "seconds": efg.seconds, "setup_s": efg_setup,
                       "dt_by_interval": list(EFG_TABLE2_DT)}
    if fem_available():
        elements, dt_max = cfg.fem_2d
        fem = _fem(2, PLATE.dirichlet, elements, dt_max, tk, PLATE.initial, k=PLATE.k, capacity=PLATE.rho * PLATE.cp)
        fem_centre = {key(t): float(fem.evaluate([[0.5, 0.5]], t)[0]) for t in tk}
        out["fem"] = fem_centre
        out["fem_error"] = {key(t): fem_centre[key(t)] - out["exact"][key(t)] for t in tk}
        out["fem_info"] = fem.info
        out["fem_seconds"] = fem.seconds
    data = {"x": model.particles.x, "T": np.array([res.at(t) for t in cfg.fig5_times]), "times": cfg.fig5_times}
    return out, data


# -- case 4 ------------------------------------------------------------------------------------
def nonlinear_model(beta: float, gamma: float, n: int = NONLINEAR_1D.n, scheme: str = "fo-ssph") -> HeatModel:
    c = NONLINEAR_1D
    return HeatModel(cases.particles(c, n), cases.material(c, (beta, gamma)), cases.conditions(c), scheme=scheme)


def run_nonlinear(cfg: Config):
    """Figs. 6-7: nonlinear k(T) = 1 + beta T + gamma T^2 against FEM and the Kirchhoff steady state."""
    # report.json: "nonlinear": {"-1,0.3": max abs(fossph - FEM) over the output times, ...} plus details
    out: dict = {"late_vs_steady": {}, "runs": {}}
    data: dict = {"times": cfg.nonlinear_times, "late": cfg.nonlinear_late, "pairs": {}}
    times = tuple(cfg.nonlinear_times) + (cfg.nonlinear_late,)
    elements, dt_max = cfg.fem_1d
    c = NONLINEAR_1D
    for beta, gamma in NONLINEAR_PAIRS.values():
        name = f"{beta:g},{gamma:g}"
        model = nonlinear_model(beta, gamma)
        sim, dt_kind = simulation(model, c.initial, c.dt)
        t0 = time.perf_counter()
        res = sim.run(times)
        wall = time.perf_counter() - t0
        x = model.particles.x[:, 0]
        steady = exact.kirchhoff_steady_1d(x, c.k, beta, gamma)
        late = res.at(cfg.nonlinear_late)
        mid = int(np.argmin(np.abs(x - 0.5)))
        run = {"dt": sim.dt, "dt_kind": dt_kind, "steps": res.steps, "seconds": wall,
               "mid_late": float(late[mid]), "mid_steady": float(steady[mid]),
               "sag": "above the linear profile" if steady[mid] > 0.5 else "below the linear profile"}
        out["late_vs_steady"][name] = float(np.max(np.abs(late - steady)))
        pdata = {"x": x, "T": res.temperatures[:-1], "late": late, "steady": steady}
        if fem_available():
            fem = _fem(1, c.dirichlet, elements, dt_max, times, c.initial,
                       k=lambda T, b=beta, g=gamma: c.k + b * T + g * T * T, capacity=c.rho * c.cp,
                       dk=lambda T, b=beta, g=gamma: b + 2.0 * g * T, growth=cfg.fem_1d_growth)
            per_time = {key(t): float(np.max(np.abs(res.at(t) - fem.evaluate(x[:, None], t))))
                        for t in cfg.nonlinear_times}
            out[name] = max(per_time.values())
            run["max_vs_fem_by_time"] = per_time
            # odd-even (checkerboard) part of the difference: |e_{i-1} - 2 e_i + e_{i+1}| / 4 is a for (+a, -a, ...)
            diff0 = res.at(cfg.nonlinear_times[0]) - fem.evaluate(x[:, None], cfg.nonlinear_times[0])
            run["odd_even_vs_fem_first_time"] = float(np.max(np.abs(diff0[:-2] - 2 * diff0[1:-1] + diff0[2:])) / 4)
            # the positive stencils are compared with FEM at the output times only: no late time (the
            # explicit steps to each output time do not depend on later outputs)
            psim, _ = simulation(nonlinear_model(beta, gamma, scheme="positive"), c.initial, c.dt)
            pres = psim.run(cfg.nonlinear_times)
            run["positive_dt"] = psim.dt
            run["positive_max_vs_fem_by_time"] = {
                key(t): float(np.max(np.abs(pres.at(t) - fem.evaluate(x[:, None], t)))) for t in cfg.nonlinear_times}
            pdiff = pres.at(cfg.nonlinear_times[0]) - fem.evaluate(x[:, None], cfg.nonlinear_times[0])
            run["positive_odd_even_vs_fem_first_time"] = float(
                np.max(np.abs(pdiff[:-2] - 2 * pdiff[1:-1] + pdiff[2:])) / 4)
            run["fem"] = fem.info
            run["fem_seconds"] = fem.seconds
            run["fem_late_vs_steady"] = float(np.max(np.abs(fem.evaluate(x[:, None], cfg.nonlinear_late) - steady)))
            xs = np.linspace(0.0, 1.0, 201)
            pdata["fem_x"] = xs
            pdata["fem_T"] = np.array([fem.evaluate(xs[:, None], t) for t in cfg.nonlinear_times])
        out["runs"][name] = run
        data["pairs"][name] = pdata
    out["late_time"] = cfg.nonlinear_late
    return out, data


# -- Table 3 -----------------------------------------------------------------------------------
def run_table3(cfg: Config):
    """Seconds per time step: fossph (explicit predictor-corrector) and the FEM reference (CN, one LU)."""
    dt = PLATE.dt
    out: dict = {"fossph": {}, "fossph_setup_s": {}, "fossph_centre_error": {}, "end_time": cfg.table3_end,
                 "dt": dt, "paper": {m: {key(n): v for n, v in row.items()} for m, row in paper.TABLE3.items()}}
    ex = float(exact.plate(0.5, 0.5, cfg.table3_end))
    for n in cfg.table3_sizes:
        t0 = time.perf_counter()
        model = plate_model(n)
        sim = Simulation(model, PLATE.initial, dt=dt)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = sim.run([cfg.table3_end])
        per = (time.perf_counter() - t0) / res.steps
        out["fossph"][key(n)] = per
        out["fossph_setup_s"][key(n)] = setup
        out["fossph_centre_error"][key(n)] = float(res.probe([[0.5, 0.5]], cfg.table3_end)[0]) - ex
    out["efg"], out["efg_setup_s"], out["efg_centre_error"], out["efg_nnz"] = {}, {}, {}, {}
    for n in cfg.table3_sizes:
        t0 = time.perf_counter()
        problem = efg_plate_problem(n)
        assemble = time.perf_counter() - t0
        res = problem.run(PLATE.initial, [cfg.table3_end], dt=dt, method="crank-nicolson")
        stepping = res.seconds - res.info["factor_seconds"]
        out["efg"][key(n)] = stepping / res.steps
        out["efg_setup_s"][key(n)] = assemble + res.info["factor_seconds"]
        out["efg_centre_error"][key(n)] = float(res.probe([[0.5, 0.5]], cfg.table3_end)[0]) - ex
        out["efg_nnz"][key(n)] = int(problem.K.nnz)
    out["efg_info"] = {"basis": problem.basis, "support": problem.support, "order": problem.order}
    out["ratio_efg_fossph"] = {key(n): out["efg"][key(n)] / out["fossph"][key(n)] for n in cfg.table3_sizes}
    out["paper_ratio_efg_fossph"] = {key(n): paper.TABLE3["EFG"][n] / paper.TABLE3["FO-SSPH"][n]
                                     for n in cfg.table3_sizes if n in paper.TABLE3["EFG"]}
    if fem_available():
        from ..reference.fem import HeatFEM

        for order, name in ((1, "fem"), (2, "fem_p2")):
            out[name], out[name + "_setup_s"], out[name + "_centre_error"], out[name + "_ndofs"] = {}, {}, {}, {}
            for n in cfg.table3_sizes:
                elements = (n - 1) // order  # the same n x n nodes as the particles
                t0 = time.perf_counter()
                fem = HeatFEM(2, elements, dict(PLATE.dirichlet), k=PLATE.k, capacity=PLATE.rho * PLATE.cp, order=order)
                assemble = time.perf_counter() - t0
                fem_res = fem.run(PLATE.initial, [cfg.table3_end], dt_max=dt, method="cn")
                stepping = fem_res.seconds - fem_res.info["factor_seconds"]
                out[name][key(n)] = stepping / fem_res.steps
                out[name + "_setup_s"][key(n)] = assemble + fem_res.info["factor_seconds"]
                out[name + "_centre_error"][key(n)] = float(fem_res.evaluate([[0.5, 0.5]], cfg.table3_end)[0]) - ex
                out[name + "_ndofs"][key(n)] = fem_res.info["ndofs"]
    return out, {}


# -- scheme table ------------------------------------------------------------------------------
def _time_steps(sim: Simulation, steps: int, repeats: int) -> float:
    sim.run([sim.t + 5 * sim.dt])  # warm-up
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.run([sim.t + steps * sim.dt])
        best = min(best, (time.perf_counter() - t0) / steps)
    return float(best)


def max_real_eigenvalue(model: HeatModel) -> float:
    """Largest real part of the eigenvalues of the linear operator on the free particles (dense).

    The operators are not symmetric, and on graded lattices all but Brookshaw's and the positive
    stencils' have complex eigenvalues (so no symmetric matrix is similar to them): the general
    ``eigvals``. At ``spectrum_n`` <= 21 this is small dense work, on one BLAS thread
    (:func:`fossph.blas.one_thread`): two threads beside another process took 4-5x longer here, for
    the same eigenvalues (bit for bit at 15 x 15, to 1e-11 relative at 21 x 21).
    """
    L = model.linear[model.free][:, model.free].toarray()
    with one_thread():
        return float(np.linalg.eigvals(L).real.max())


def run_schemes(cfg: Config):
    """Accuracy (cases 1 and 3, uniform and non-uniform), cost per step and operator stability per scheme."""
    out: dict = {}
    t = cfg.scheme_time
    ex_c = float(exact.plate(0.5, 0.5, t))
    for name in cfg.schemes:
        row: dict = {}
        for label, grading in (("uniform", 0.0), ("nonuniform", cfg.grading_1d)):
            try:
                r, _ = _case1_run(cfg.fig1_n, name, grading, "lattice", (t,))
                row[f"case1_l2_t{t:g}_{label}"] = r["l2"][key(t)]
                row[f"case1_dt_{label}"] = r["dt"]
            except FossphError as err:
                row[f"case1_failure_{label}"] = str(err)
        for label, grading in (("uniform", 0.0), ("nonuniform", cfg.grading_2d)):
            try:
                t0 = time.perf_counter()
                model = plate_model(cfg.plate_n, name, grading)
                sim, dt_kind = simulation(model, PLATE.initial, PLATE.dt)
                setup = time.perf_counter() - t0
                res = sim.run([t])
                centre = float(res.probe([[0.5, 0.5]], t)[0])
                suffix = "" if label == "uniform" else "_nonuniform"
                row[f"plate_centre_error_t{t:g}{suffix}"] = centre - ex_c
                row[f"plate_l2_t{t:g}{suffix}"] = plate_l2(model, res.at(t), t)
                row[f"plate_dt{suffix}"] = sim.dt
                if label == "uniform":
                    row["setup_s_81"] = setup
                    row["s_per_step_81"] = _time_steps(sim, cfg.timing_steps, cfg.timing_repeats)
            except FossphError as err:
                row[f"plate_failure_{label}"] = f"{type(err).__name__}: {err}"
        spectrum: dict[str, float | str] = {}
        for grading in cfg.spectrum_gradings:
            try:
                spectrum[key(grading)] = max_real_eigenvalue(plate_model(cfg.spectrum_n, name, grading))
            except FossphError as err:
                spectrum[key(grading)] = f"{type(err).__name__}: {err}"
        row["max_real_eigenvalue"] = spectrum
        out[name] = row
    meta = {"n_case1": cfg.fig1_n, "n_plate": cfg.plate_n, "time": t, "grading_1d": cfg.grading_1d,
            "grading_2d": cfg.grading_2d, "spectrum_n": cfg.spectrum_n,
            "spacing_ratio_1d": (1 + cfg.grading_1d) / (1 - cfg.grading_1d),
            "spacing_ratio_2d": (1 + cfg.grading_2d) / (1 - cfg.grading_2d)}
    return out, meta


def run_materials(cfg: Config):
    """Several materials, interfaces and radiation walls against exact solutions (:mod:`fossph.validate.materials`)."""
    from .materials import run_materials as run

    return run(cfg)


def run_moving(cfg: Config):
    """Phase change and moving sources against exact solutions (:mod:`fossph.validate.moving`)."""
    from .moving import run_moving as run

    return run(cfg)


EXPERIMENTS: dict[str, Callable] = {
    "table1": run_case1, "square": run_square, "table2": run_plate, "nonlinear": run_nonlinear,
    "table3": run_table3, "schemes": run_schemes, "materials": run_materials, "moving": run_moving,
}
