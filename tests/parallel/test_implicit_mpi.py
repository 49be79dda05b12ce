"""Implicit integrators on MPI ranks (fossph.parallel.implicit): PETSc solving the distributed systems.

The runs launch ``mpiexec -n 2`` and ``-n 3`` on ``mpi_scripts/implicit.py`` (see its docstring):
equal to the serial run (sparse LU) to 1e-10 relative with the Krylov tolerance 1e-12, the same
adaptive step sequences (step times equal to 1e-10: without the ladder of linear problems the
controller amplifies rounding), Newton on the positive stencils for a nonlinear problem, restarts
bit-identical, a Krylov failure raised on every rank; and the case runner (``mpiexec -n 2 fossph
run CASE`` with an implicit integrator). Skipped where mpi4py, mpiexec or petsc4py is missing.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from helpers import MPI_SCRIPTS, fossph_run, launch

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.mark.parametrize("ranks", [2, 3])
def test_implicit_on_ranks_equals_serial(tmp_path, ranks):
    pytest.importorskip("petsc4py")
    out = tmp_path / "implicit.json"
    proc = launch(ranks, [sys.executable, str(MPI_SCRIPTS / "implicit.py"), str(out)], cwd=MPI_SCRIPTS, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks and len(report["cases"]) == 20
    # explicit steps of an anisotropic k(T) of the positive stencils: the serial rate bit for bit (measured 0)
    assert report["cases"]["explicit-2d-positive-anisotropic-k(T)"]["max_rel_diff"] <= 1e-14
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-10, (name, case)
        if "steps" in case:  # the same steps, accepted and rejected, at the same times
            assert case["same_steps"] and case["steps"][0] == case["steps"][1], (name, case)
            assert case["rejected"][0] == case["rejected"][1], (name, case)
            if name.endswith("-petsc") or "nonlinear" in name:
                assert case["solver"] == "petsc-gmres+gamg" and case["krylov_iterations"] > 0, (name, case)
            else:  # "auto" and "chebyshev": the distributed Chebyshev iteration, as serially
                assert case["solver"] == "chebyshev" and case["chebyshev_iterations"] > 0, (name, case)
                assert case["krylov_iterations"] == 0, (name, case)
        if "newton" in case:  # nonlinear: the same Newton iterations
            assert case["newton"][0] == case["newton"][1], (name, case)
    assert report["restart_bitwise"]
    messages = report["failure"]
    assert len(messages) == ranks and len(set(messages)) == 1 and messages[0] is not None
    assert "did not converge" in messages[0] and "\n" not in messages[0]


def test_implicit_on_ranks_without_petsc(tmp_path):
    """Without petsc4py, a linear positive run with adaptive BDF2 on 2 ranks takes the Chebyshev iteration
    at every step and equals the serial run; the fourth-order scheme fails with the one-line error naming
    the installation route."""
    out = tmp_path / "no_petsc.json"
    proc = launch(2, [sys.executable, str(MPI_SCRIPTS / "no_petsc.py"), str(out)], cwd=MPI_SCRIPTS, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["solver"] == "chebyshev" and report["krylov_solves"] == 0
    assert report["max_rel_diff"] <= 1e-9, report
    assert "needs petsc4py: see docs/install.md" in report["fourth_order"] and "\n" not in report["fourth_order"]


@pytest.mark.parametrize("ranks", [2, 3])
def test_fourth_order_on_ranks_equals_serial(tmp_path, ranks):
    """The fourth-order scheme (compact rows with their mass operator, RBF-FD rows, the consistent
    start) on ranks: every integrator, the steady state, a distributed lattice and a restart."""
    pytest.importorskip("petsc4py")
    out = tmp_path / "fourth.json"
    proc = launch(ranks, [sys.executable, str(MPI_SCRIPTS / "fourth.py"), str(out)], cwd=MPI_SCRIPTS, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks and len(report["cases"]) == 17
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-10, (name, case)  # measured <= 1.2e-11 (2 ranks), 5e-12 (3)
        if "same_steps" in case:
            assert case["same_steps"] and case["steps"][0] == case["steps"][1], (name, case)
            assert case["rejected"][0] == case["rejected"][1], (name, case)
            assert case["krylov_iterations"] > 0
            # the lattices' interior rows are compact (Mehrstellen, with the mass operator); jittered: none
            assert (case["compact_rows"] > 0) == ("lattice" in name), (name, case)
        if "newton" in case:  # nonlinear: the same Newton iterations
            assert case["newton"][0] == case["newton"][1] > 0, (name, case)
    assert report["restart_bitwise"]


def test_fourth_order_on_ranks_refuses_what_it_does_not_solve():
    """The fourth-order scheme's 'chebyshev' solver on ranks (a mass operator) and its 'mehrstellen'
    stencils off a lattice: one line each, before any solve."""
    MPI = pytest.importorskip("mpi4py.MPI")
    import fossph as fs
    from fossph.parallel import DistributedModel, ParallelSimulation

    p = fs.rectangle(9, smoothing=1.3)
    walls = {name: fs.Dirichlet(0.0) for name in ("xmin", "xmax", "ymin", "ymax")}
    model = DistributedModel(MPI.COMM_SELF, p, fs.Material(k=1.0), walls, scheme="fourth-order")
    with pytest.raises(fs.InputError, match="integrator: 'exponential' forms a dense matrix exponential"):
        ParallelSimulation(model, 1.0, dt=1e-3, integrator="exponential")
    with pytest.raises(fs.InputError, match="solver 'chebyshev' does not apply to a model with a mass operator"):
        ParallelSimulation(model, 1.0, dt=1e-3, integrator="bdf2", solver="chebyshev")
    with pytest.raises(fs.InputError, match="stencil 'mehrstellen' needs a uniform tensor lattice"):
        DistributedModel(MPI.COMM_SELF, fs.rectangle(9, smoothing=1.3, jitter=0.2, seed=1), fs.Material(k=1.0), walls,
                         scheme="fourth-order", options={"stencil": "mehrstellen"})


PLATE = ["--set", "domain.n=17", "--set", "time.end=0.05", "--set", "time.output=[0.01, 0.05]",
         "--set", "time.dt=2e-3", "--set", "output.vtk=false", "--set", "output.plots=false", "-q"]


@pytest.mark.parametrize("integrator,scheme", [("bdf2", "fo-ssph"), ("sdirk4", "fo-ssph"), ("bdf2", "fourth-order")])
def test_case_runner_implicit_on_2_ranks_equals_serial(tmp_path, integrator, scheme):
    """``mpiexec -n 2 fossph run plate --set time.integrator=...``: the probes of the serial run."""
    pytest.importorskip("petsc4py")
    from fossph.cli import main
    from fossph.io.tables import read_probes

    ser, par = tmp_path / "serial", tmp_path / "par"
    args = [*PLATE, "--set", f'time.integrator="{integrator}"', "--set", f'scheme.name="{scheme}"']
    assert main(["run", "plate", "-o", str(ser), *args, "--set", 'time.solver="direct"']) == 0
    proc = launch(2, [*fossph_run(), "plate", "-o", str(par), *args], timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((par / "summary.json").read_text())
    assert summary["ranks"] == 2 and summary["status"] == "completed"
    ts, vs = read_probes(ser / "probes.csv")
    tp, vp = read_probes(par / "probes.csv")
    assert np.array_equal(ts, tp)
    for k in vs:
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-10 * np.max(np.abs(vs[k]))


@pytest.mark.parametrize("scheme", ["fourth-order", "fo-ssph"])
def test_case_runner_implicit_shapes_case_on_2_ranks_equals_serial(tmp_path, scheme):
    """A shapes case (the Gmsh plate with a hole: generated particles, curved walls) with BDF2 on 2 ranks:
    the probes of the serial run (measured 4.6e-12 fourth-order, 2.1e-11 fo-ssph)."""
    pytest.importorskip("petsc4py")
    pytest.importorskip("gmsh")
    from fossph.cli import main
    from fossph.io.tables import read_probes

    case = "gmsh-plate-hole"  # a shipped example, by name
    args = ["-q", "--set", "output.vtk=false", "--set", "output.plots=false", "--set", f'scheme.name="{scheme}"',
            "--set", "time.end=0.5", "--set", "time.output=[0.1, 0.5]", "--set", "time.dt=0.01"]
    assert main(["run", case, "-o", str(tmp_path / "serial"), *args, "--set", 'time.solver="direct"']) == 0
    proc = launch(2, [*fossph_run(), case, "-o", str(tmp_path / "par"), *args], timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ts, vs = read_probes(tmp_path / "serial" / "probes.csv")
    tp, vp = read_probes(tmp_path / "par" / "probes.csv")
    assert np.array_equal(ts, tp)
    for k in vs:
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-10 * np.max(np.abs(vs[k]))


def test_case_runner_newton_on_ranks_equals_serial(tmp_path):
    """A nonlinear 3D problem of fo-ssph (anisotropic k(T), a T-dependent source, every wall type) with
    adaptive BDF2 on 2 ranks: Newton's method with the two-pass Jacobian on the wide halo; the probes of
    the serial run."""
    pytest.importorskip("petsc4py")
    from fossph.cli import main
    from fossph.io.tables import read_probes

    small = MPI_SCRIPTS / "small.toml"
    args = ["-q", "--set", 'time.integrator="bdf2"', "--set", 'time.dt="auto"', "--set", "time.rtol=1e-5",
            "--set", "output.vtk=false"]
    assert main(["run", str(small), "-o", str(tmp_path / "serial"), *args]) == 0
    proc = launch(2, [*fossph_run(), str(small), "-o", str(tmp_path / "par"), *args], timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ts, vs = read_probes(tmp_path / "serial" / "probes.csv")
    tp, vp = read_probes(tmp_path / "par" / "probes.csv")
    # the same adaptive steps; their times equal to 1e-8 of the end time (no step ladder for a nonlinear
    # problem: the error estimates differ by Newton's tolerance; measured 2.8e-12 s of 0.03 s)
    assert ts.shape == tp.shape and np.allclose(ts, tp, rtol=0, atol=1e-8 * ts[-1])
    for k in vs:
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-10 * np.max(np.abs(vs[k]))


def test_case_runner_refuses_what_ranks_do_not_solve(tmp_path):
    """A serial-only solver: one line (refused before PETSc is needed)."""
    proc = launch(2, [*fossph_run(), "plate", "-o", str(tmp_path / "b"), *PLATE, "--set", 'time.integrator="bdf2"',
                      "--set", 'time.solver="direct"'], timeout=120)
    assert proc.returncode != 0
    assert "solver: 'direct' runs serially" in proc.stderr and "Traceback" not in proc.stderr


def test_check_estimates_a_run_on_ranks(capsys):
    """``fossph check CASE --ranks P``: owned and halo particles per rank, memory, the solver or the refusal."""
    from fossph.cli import main

    assert main(["check", "plate", "--set", "domain.n=41", "--set", 'time.integrator="bdf2"', "--skip-mode-check",
                 "--ranks", "2"]) == 0
    out = capsys.readouterr().out
    assert "2 ranks     840 owned particles per rank, wide halo up to" in out  # 41^2 / 2 = 840.5
    assert "MiB per rank (operators and fields" in out and "solver: the distributed Chebyshev iteration" in out
    assert main(["check", str(MPI_SCRIPTS / "small.toml"), "--set", 'time.integrator="bdf2"', "--skip-mode-check",
                 "--ranks", "4"]) == 0
    out = capsys.readouterr().out
    assert "(reach 5.2 d)" in out and "solver: Newton's method, PETSc GMRES + PCGAMG" in out
    fourth = ["check", "plate", "--set", "domain.n=41", "--set", 'scheme.name="fourth-order"', "--skip-mode-check",
              "--ranks", "2"]
    assert main([*fourth, "--set", 'time.integrator="bdf2"']) == 0
    out = capsys.readouterr().out
    assert "(reach 8 d)" in out and "on the distributed (M C)_ff - gamma L_ff" in out
    main([*fourth, "--set", "time.dt=1e-5"])
    assert "explicit pc: a PETSc solve with the mass operator" in capsys.readouterr().out
    assert main(["check", "plate-fourth", "--skip-mode-check", "--ranks", "2"]) == 0
    assert "refused on ranks: the integrator 'exponential' forms a dense matrix exponential" in capsys.readouterr().out
    # what a run under mpiexec refuses, check refuses too (phase change: one k, no mass operator)
    melting = ["check", "linear-1d", "--set", "material.latent_heat=1", "--set", "material.melting_temperature=0.5",
               "--skip-mode-check", "--ranks", "2", "--set", 'scheme.name="positive"']
    assert main(melting) == 0
    assert "explicit pc: no linear solves" in capsys.readouterr().out
    assert main([*melting, "--set", 'time.integrator="bdf2"']) == 0
    assert "solver: Newton's method, PETSc GMRES + PCGAMG" in capsys.readouterr().out  # on the enthalpy
    assert main([*melting, "--set", "material.k_liquid=2.0"]) == 0
    assert "refused on ranks: a phase-dependent conductivity (k_liquid) runs serially" in capsys.readouterr().out
    assert main(["check", "laser-track", "--skip-mode-check", "--ranks", "2"]) == 0
    assert "explicit pc: no linear solves" in capsys.readouterr().out  # a moving source runs on ranks
