"""Moving heat sources on MPI ranks (fossph.parallel.sources): a volume source normalised over every
rank's particles, a surface flux over the whole wall; equal to the serial run."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from helpers import fossph_run, launch

pytest.importorskip("mpi4py")
if shutil.which("mpiexec") is None:
    pytest.skip("mpiexec is not installed", allow_module_level=True)

QUIET = ["-q", "--set", "output.vtk=false", "--set", "output.plots=false"]

FLUX_3D = """
name = "flux-3d"
[domain]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.02, 0.01, 0.005]
spacing = 1e-3
[material]
rho = 7800.0
cp = 500.0
k = 30.0
[source]
type = "gaussian-flux"
power = 150.0
eta = 0.5
radius = 2.5e-3
wall = "zmax"
path = { points = [[0.003, 0.005, 0.005], [0.017, 0.005, 0.005]], speed = 0.02 }
[initial]
T = 20.0
[boundary.xmin]
type = "convection"
h = 20.0
t_inf = 20.0
[boundary.xmax]
type = "flux"
value = 0.0
[boundary.ymin]
type = "flux"
value = 0.0
[boundary.ymax]
type = "flux"
value = 0.0
[boundary.zmin]
type = "dirichlet"
value = 20.0
[boundary.zmax]
type = "flux"
value = -500.0
[time]
end = 0.5
dt = "auto"
output = [0.1, 0.25, 0.5]
[probes]
under = [0.01, 0.005, 0.005]
below = [0.01, 0.005, 0.003]
behind = [0.005, 0.004, 0.005]
"""


def _serial_and_ranks(tmp_path, case: str, ranks: int, args: list[str], serial_args: list[str] = ()):
    from fossph.cli import main
    from fossph.io.tables import read_probes

    assert main(["run", case, "-o", str(tmp_path / "serial"), *QUIET, *args, *serial_args]) == 0
    proc = launch(ranks, [*fossph_run(), case, "-o", str(tmp_path / "par"), *QUIET, *args], timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ts, vs = read_probes(tmp_path / "serial" / "probes.csv")
    tp, vp = read_probes(tmp_path / "par" / "probes.csv")
    # the same steps (the source's step limit holds on ranks; adaptive steps to the solvers' tolerance)
    assert ts.shape == tp.shape and np.allclose(ts, tp, rtol=1e-8, atol=0.0)
    return max(float(np.max(np.abs(vs[k] - vp[k])) / np.max(np.abs(vs[k]))) for k in vs), vs


@pytest.mark.parametrize("scheme", ["positive", "fo-ssph"])
def test_laser_track_on_2_ranks_equals_serial(tmp_path, scheme):
    # the shipped example (a Gaussian on a scan path file, switched off and on), explicit: measured
    # 1e-15 (the normalisation's sums over the ranks in another order)
    err, vs = _serial_and_ranks(tmp_path, "laser-track", 2, ["--set", "time.end=2.5",
                                                             "--set", f'scheme.name="{scheme}"'])
    assert err <= 1e-12
    assert max(v.max() for v in vs.values()) > 150.0  # the source heated the probes


def test_laser_track_implicit_on_ranks_equals_serial(tmp_path):
    # adaptive BDF2 (Newton: a moving source is a function of t) with PETSc on ranks, sparse LU serially
    pytest.importorskip("petsc4py")
    err, _ = _serial_and_ranks(tmp_path, "laser-track", 2,
                               ["--set", "time.end=0.4", "--set", 'time.integrator="bdf2"', "--set", "time.rtol=1e-5",
                                "--set", 'scheme.name="positive"'], ["--set", 'time.solver="direct"'])
    assert err <= 1e-10


@pytest.mark.parametrize("scheme", ["positive", "fourth-order"])
def test_moving_flux_on_3_ranks_equals_serial(tmp_path, scheme):
    # a Gaussian flux on the top wall of a 3D box generated per rank (the wall gathered once), added to
    # that wall's own flux; before, ranks dropped the moving flux without a word
    case = tmp_path / "flux.toml"
    case.write_text(FLUX_3D)
    err, vs = _serial_and_ranks(tmp_path, str(case), 3, ["--set", f'scheme.name="{scheme}"'])
    assert err <= 1e-12
    assert vs["under"].max() > 25.0  # the moving flux arrived


def test_a_path_leaving_the_domain_fails_on_every_rank(tmp_path):
    case = tmp_path / "flux.toml"
    case.write_text(FLUX_3D.replace("[0.017, 0.005, 0.005]", "[0.03, 0.005, 0.005]"))
    proc = launch(2, [*fossph_run(), str(case), "-o", str(tmp_path / "par"), *QUIET], timeout=120)
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert lines and all("source.path leaves the domain at (0.03, 0.005, 0.005)" in ln for ln in lines), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
