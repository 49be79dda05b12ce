"""The EFG scheme on MPI ranks (fossph.parallel.efg): each rank's rows of the consistent mass, the stiffness
and the load, the MLS coefficients as the state, the mass-operator integrators of fossph.parallel.implicit.

The runs launch ``mpiexec -n 2`` and ``-n 3`` on ``mpi_scripts/efg.py`` (see its docstring) with the
Krylov tolerance 1e-14: EFG's systems have condition numbers of 1e5 (2D) to 1e6 (3D), so at the ranks'
default 1e-12 the runs agree with the serial LU to 2e-11-3.4e-10 only, SDIRK4's adaptive steps by 4e-8
(measured, docs/method.md). Skipped where mpi4py, mpiexec or petsc4py is missing.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import MPI_SCRIPTS, launch

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SRC = Path(__file__).resolve().parents[2] / "src"


def _env() -> dict:
    """The fossph these tests import (the scripts run in another directory)."""
    import fossph

    return {"PYTHONPATH": str(Path(fossph.__file__).resolve().parents[1])}


@pytest.mark.parametrize("ranks", [2, 3])
def test_efg_on_ranks_equals_serial(tmp_path, ranks):
    """Rows equal to rounding; BE, CN, BDF2 (fixed, adaptive), SDIRK4, steady state, k(T), explicit rk4,
    a distributed lattice, probes: equal to the serial run to 1e-10; a restart bit-identical."""
    pytest.importorskip("petsc4py")
    import fossph

    out = tmp_path / "efg.json"
    proc = launch(ranks, [sys.executable, str(MPI_SCRIPTS / "efg.py"), str(out), "1e-14"], cwd=MPI_SCRIPTS,
                  timeout=600, env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert Path(report["fossph"]).resolve() == Path(fossph.__file__).resolve()
    assert report["ranks"] == ranks and len(report["cases"]) == 20
    for name, case in report["cases"].items():
        limit = 1e-14 if name.startswith("rows-") else 1e-10  # the rows: the serial ones (measured 0 - 6e-16)
        assert case["max_rel_diff"] <= limit, (name, case)
        if name.startswith("rows-"):
            assert case["nonzeros"][0] == case["nonzeros"][1] and case["nonzeros"][2] == case["nonzeros"][3], case
        if "same_steps" in case:
            assert case["same_steps"] and case["steps"][0] == case["steps"][1], (name, case)
            assert case["rejected"][0] == case["rejected"][1], (name, case)
        if "states" in case:  # the results carry the coefficients (states) and the particle temperatures
            assert case["states"], (name, case)
        if "newton" in case:
            assert case["newton"][1] > 0 and abs(case["newton"][0] - case["newton"][1]) <= 0.01 * case["newton"][1]
    assert report["restart_bitwise"]


def test_efg_on_ranks_refuses_what_it_does_not_solve():
    """A triangulated domain (walls that are not faces of a box) and a too narrow halo: one line each."""
    MPI = pytest.importorskip("mpi4py.MPI")
    import fossph as fs
    from fossph.efg.quadrature import box_groups
    from fossph.parallel import DistributedModel
    from fossph.parallel.efg import check_reach

    p = fs.rectangle(9)
    hole = fs.Particles(p.x, p.volume, p.spacing, p.h, {"outer": p.walls["xmin"], **{k: v for k, v in p.walls.items()
                                                                                 if k != "xmin"}})
    walls = {name: fs.Dirichlet(0.0) for name in hole.walls}
    with pytest.raises(fs.InputError, match="scheme: efg on ranks needs a box domain .* wall 'outer'") as err:
        DistributedModel(MPI.COMM_SELF, hole, fs.Material(k=1.0), walls, scheme="efg")
    assert "\n" not in str(err.value)
    # the halo check: a cell whose candidates may lie beyond the reach
    domain, wall = box_groups([np.linspace(0, 1, 9)] * 2, 3, p.walls)
    radius = 2.5 * p.spacing
    check_reach([domain, wall], p.x, radius, float(radius.max()), 1.0, 0, float(p.spacing.max()))  # wide enough
    with pytest.raises(fs.InputError, match="beyond the halo of parallel runs"):
        check_reach([domain, wall], p.x[:3], radius[:3], float(radius.max()), 0.5, 0, float(p.spacing.max()))


PLATE = ["--set", "domain.n=13", "--set", "time.end=0.05", "--set", "time.output=[0.01, 0.05]",
         "--set", "time.dt=2e-3", "--set", "output.vtk=false", "--set", "output.plots=false", "-q",
         "--set", 'scheme.name="efg"', "--set", 'time.integrator="bdf2"']


def test_case_runner_efg_on_2_ranks_equals_serial(tmp_path):
    """``mpiexec -n 2 fossph run plate --set scheme.name="efg"``: the probes of the serial run."""
    pytest.importorskip("petsc4py")
    from fossph.cli import main
    from fossph.io.tables import read_probes

    ser, par = tmp_path / "serial", tmp_path / "par"
    assert main(["run", "plate", "-o", str(ser), *PLATE, "--set", 'time.solver="direct"']) == 0
    proc = launch(2, [sys.executable, "-m", "fossph", "run", "plate", "-o", str(par), *PLATE], timeout=240,
                  env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((par / "summary.json").read_text())
    assert summary["ranks"] == 2 and summary["status"] == "completed"
    ts, vs = read_probes(ser / "probes.csv")
    tp, vp = read_probes(par / "probes.csv")
    assert np.array_equal(ts, tp)
    for k in vs:  # measured 1.4e-10: the ranks' default Krylov tolerance 1e-12 (module docstring)
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-9 * np.max(np.abs(vs[k])), k


def test_check_estimates_an_efg_run_on_ranks(capsys):
    """``fossph check plate --ranks 2`` with scheme efg: the reach, the memory, the solver; no refusal."""
    from fossph.cli import main

    args = ["check", "plate", "--set", "domain.n=13", "--set", "time.dt=2e-3", "--set", 'scheme.name="efg"', "--skip-mode-check",
            "--ranks", "2"]
    assert main([*args, "--set", 'time.integrator="bdf2"']) == 0
    out = capsys.readouterr().out
    assert "refused on ranks" not in out
    assert "(reach 6.4 d)" in out and "MiB per rank (operators and fields" in out
    assert "GMRES + additive Schwarz (ASM) on the distributed (M C)_ff - gamma L_ff" in out
