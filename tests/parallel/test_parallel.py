"""MPI domain decomposition (fossph.parallel): equal to serial, balanced, restartable, fails cleanly.

The MPI tests launch ``mpiexec -n 2`` and ``-n 3`` (oversubscribed on a 2-core machine; MPICH
needs no flag for it) in subprocesses with a timeout, running the scripts of
``tests/parallel/mpi_scripts``. They are skipped only when mpi4py or mpiexec is not installed
(``pip install 'fossph[mpi]'``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pytest
from helpers import MELTING_PLATE, MPI_SCRIPTS, launch

from fossph.parallel.launch import launched_size
from fossph.parallel.partition import balance, rcb_partition

SCRIPTS = MPI_SCRIPTS
SMALL = SCRIPTS / "small.toml"


# --------------------------------------------------------------------------- no MPI needed
@pytest.mark.parametrize("parts", [1, 2, 3, 5, 7, 16])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_rcb_partition_balanced_and_complete(parts, dim):
    x = np.random.default_rng(parts * 10 + dim).uniform(size=(4000, dim))
    owner = rcb_partition(x, parts)
    b = balance(owner, parts)
    assert owner.min() == 0 and owner.max() == parts - 1 and owner.shape == (4000,)
    assert b["max_deviation"] <= 0.05
    assert max(b["counts"]) - min(b["counts"]) <= int(np.ceil(np.log2(parts))) + 1
    assert np.array_equal(owner, rcb_partition(x, parts))  # deterministic (restarts need it)


def test_rcb_parts_are_spatial():
    x = np.stack(np.meshgrid(np.linspace(0, 2, 40), np.linspace(0, 1, 20), indexing="ij"), -1).reshape(-1, 2)
    owner = rcb_partition(x, 2)
    assert x[owner == 0, 0].max() <= x[owner == 1, 0].min()  # cut across the long axis


def test_rcb_rejects_too_many_parts():
    from fossph.errors import InputError

    with pytest.raises(InputError, match="at least 2 particles per rank"):
        rcb_partition(np.zeros((5, 2)), 3)


@pytest.mark.parametrize("shape", [(400,), (21, 21), (641, 641), (30, 16), (12, 10, 8), (9, 8, 10), (40, 40, 40)])
@pytest.mark.parametrize("parts", [2, 3, 4, 7, 8])
def test_lattice_index_partition_balanced_and_complete(shape, parts):
    from fossph.parallel.lattice import block_counts, index_partition

    blocks = index_partition(shape, parts)
    index = np.stack(np.meshgrid(*[np.arange(m) for m in shape], indexing="ij"), -1).reshape(-1, len(shape))
    owner = np.full(index.shape[0], -1)
    for r, part in enumerate(blocks):
        mine = part.contains(index)
        assert np.all(owner[mine] == -1)  # disjoint
        owner[mine] = r
        lo, hi = part.bounds()
        assert np.all((index[mine] >= lo) & (index[mine] < hi))
    assert owner.min() == 0  # complete
    limit = 0.05 if np.prod(shape) >= 400 * parts else 0.13  # whole planes above the last cut
    assert balance(owner, parts)["max_deviation"] <= limit
    assert block_counts(blocks) == np.bincount(owner.ravel(), minlength=parts).tolist()
    assert index_partition(shape, parts) == blocks  # deterministic (restarts need it)


@pytest.mark.parametrize("parts", [2, 3, 5])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_lattice_partition_equals_the_replicated_layout(parts, dim):
    """Each rank's generated particles and layout are those cut from the serial lattice (every
    rank simulated in one process): same global ids, halo, halo owners, particles bit for bit."""
    import fossph as fs
    from fossph.geometry import axis_coordinates, lattice
    from fossph.parallel.halo import local_layout
    from fossph.parallel.lattice import LatticePartition

    n = {1: [60], 2: [17, 13], 3: [9, 7, 8]}[dim]
    coords = [axis_coordinates(m, 0.0, 1.0 + a, fs.sine_grading(0.4) if a == 0 else None) for a, m in enumerate(n)]
    p = lattice(coords, smoothing=1.4, jitter=0.2, seed=5)
    parts_ = [LatticePartition(coords, parts, r, 2.0, smoothing=1.4, jitter=0.2, seed=5) for r in range(parts)]
    owner = np.empty(p.n, dtype=np.int64)
    for r, lp in enumerate(parts_):
        owner[lp.gid[lp.domain.owned]] = r
    for r, lp in enumerate(parts_):
        ref = local_layout(p, owner, r, 2.0)
        d = lp.domain
        assert np.array_equal(d.gid, ref.gid) and np.array_equal(d.owned, ref.owned)
        assert np.array_equal(d.halo, ref.halo) and np.array_equal(d.halo_owner, ref.halo_owner)
        assert d.recv.keys() == ref.recv.keys() and all(np.array_equal(d.recv[k], ref.recv[k]) for k in d.recv)
        for a in ("x", "volume", "spacing", "h"):
            assert np.array_equal(getattr(lp.particles, a), getattr(p, a)[d.gid]), a
        for w, wall in p.walls.items():
            assert np.array_equal(d.gid[lp.particles.walls[w].index], np.intersect1d(wall.index, d.gid)), w


def test_lattice_jitter_is_counter_based():
    """The jitter of a particle depends on the random seed and its global id only (any subset agrees)."""
    import fossph as fs
    from fossph.geometry import lattice_jitter

    u = lattice_jitter(3, np.arange(1000), 2)
    assert u.shape == (1000, 2) and u.min() >= -0.5 and u.max() < 0.5 and abs(u.mean()) < 0.03
    assert np.array_equal(lattice_jitter(3, np.array([999, 17]), 2), u[[999, 17]])
    assert not np.array_equal(lattice_jitter(4, np.arange(1000), 2), u)
    a, b = fs.rectangle(12, jitter=0.3, seed=1), fs.rectangle(12, jitter=0.3, seed=1)
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, fs.rectangle(12, jitter=0.3, seed=2).x)


def test_launch_detection_from_environment():
    assert launched_size({}) == 1
    assert launched_size({"PMI_SIZE": "4", "PMI_RANK": "0"}) == 4
    assert launched_size({"OMPI_COMM_WORLD_SIZE": "3"}) == 3
    assert launched_size({"PMI_SIZE": "1"}) == 1


def test_serial_run_does_not_import_mpi4py(tmp_path):
    code = ("import sys; from fossph.cli import main; import fossph.parallel; "
            f"rc = main(['run', 'linear-1d', '-o', {str(tmp_path / 'out')!r}, '-q', '--set', 'output.plots=false', "
            "'--set', 'output.vtk=false']); assert rc == 0, rc; assert 'mpi4py' not in sys.modules, 'imported'")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_"))}
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=env)


# --------------------------------------------------------------------------- under mpiexec
@pytest.mark.parametrize("ranks,assembly", [(2, "compiled"), (3, "compiled"), (2, "reference")])
def test_parallel_equals_serial_2d_3d(ranks, assembly, tmp_path):
    """Every explicit integrator, mixed walls, nonlinear anisotropic k, a source depending on T;
    with the compiled assembly (numba) and with the pair-array path."""
    from fossph.operators.assembly import HAVE_NUMBA

    if assembly == "compiled" and not HAVE_NUMBA:
        pytest.skip("numba not installed")
    out = tmp_path / "report.json"
    proc = launch(ranks, [sys.executable, "equality.py", str(out), assembly], cwd=SCRIPTS)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks
    assert report["compiled"] == (assembly == "compiled")
    assert set(report["cases"]) == {"2d-pc", "3d-rk4", "2d-euler"}
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-12, name
        assert case["steps"][0] == case["steps"][1]
        assert case["owned_once"], name
        assert case["balance"]["max_deviation"] <= 0.05, case["balance"]
        assert len(case["balance"]["counts"]) == ranks
        assert case["halo_complete"] and case["halo_extra"] == 0, name


@pytest.mark.parametrize("ranks", [2, 3])
def test_linear_problems_step_on_the_compiled_operator(ranks, tmp_path):
    """Linear problems (constant anisotropic k, every wall type, per-particle capacity, sources):
    each rank steps the owned rows of the pre-composed rate with the compiled kernels and one halo
    exchange per rate evaluation (none of the two-pass path); equal to the serial compiled run.
    FO-SSPH, SPH and the positive stencils (these also with k(T): the generic rate on the wide
    halo, one exchange a rate, stable step from the Gershgorin bound as serially)."""
    from fossph.operators.assembly import HAVE_NUMBA

    if not HAVE_NUMBA:
        pytest.skip("numba not installed")
    out = tmp_path / "report.json"
    proc = launch(ranks, [sys.executable, "linear.py", str(out)], cwd=SCRIPTS)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks and len(report["cases"]) == 9
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-12, name
        assert case["steps"][0] == case["steps"][1], name
        assert case["backend"] == ("compiled-mpi" if case["stepper"] else None), name
        assert case["operator"] == (name != "2d-rk4-positive-kT"), name
        assert case["exchanges_per_step"] == [case["expected_per_step"]] * ranks, name
        assert case["two_pass_exchanges"] == [0] * ranks, name
        assert case["halo_wide"] > case["halo_narrow"], name
        assert abs(case["dt_limit"][0] / case["dt_limit"][1] - 1) < 1e-5, name


def test_serial_start_vector_without_the_global_array():
    from fossph.parallel.eigen import serial_start_vector

    ref = np.random.default_rng(0).standard_normal(5000)
    gid = np.sort(np.random.default_rng(1).choice(5000, 700, replace=False))
    assert np.array_equal(serial_start_vector(gid, 5000, chunk=333), ref[gid])


def test_radius_layout_holds_the_two_support_reach():
    """The wide halo of the compiled operator holds every column of the serial composed rows."""
    import fossph as fs
    from fossph.parallel.halo import radius_layout

    p = fs.rectangle(25, smoothing=1.3, jitter=0.2, seed=1)
    L = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Flux(0.0) for w in p.walls}, scheme="fo-ssph").linear.tocsr()
    owner = rcb_partition(p.x, 3)
    for r in range(3):
        d = radius_layout(p, owner, r, 2 * 2.0 * float(p.h.max()) * (1 + 1e-9))
        own = np.flatnonzero(owner == r)
        assert np.isin(np.unique(L[own].indices), d.gid).all()


@pytest.mark.parametrize("ranks", [2, 3])
def test_distributed_lattice_generation_equals_serial(ranks, tmp_path):
    """DistributedModel.from_lattice: a graded axis, jitter, mixed walls, nonlinear k; each rank
    generates only its block and halo (well under the global count), results equal serial."""
    out = tmp_path / "report.json"
    proc = launch(ranks, [sys.executable, "lattice_gen.py", str(out)], cwd=SCRIPTS)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks and set(report["cases"]) == {"2d-graded", "3d-graded-z"}
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-12, name
        assert case["steps"][0] == case["steps"][1]
        assert case["same_particles"] and case["owned_once"], name
        assert not case["global_owner_array"]
        assert case["max_local_fraction"] < (0.75 if ranks == 2 else 0.65), (name, case["max_local_fraction"])
        assert case["balance"]["max_deviation"] <= 0.05, case["balance"]
        assert case["halo_complete"] and case["halo_extra"] == 0, name


def _temperatures(directory: Path, index: int) -> np.ndarray:
    from fossph.parallel.output import read_pvtu

    _, data = read_pvtu(directory / f"fields_{index:06d}.pvtu")
    T = np.empty(data["global_index"].size)
    T[data["global_index"]] = data["temperature"]
    return T


def test_case_file_on_3_ranks_equals_serial(tmp_path):
    """``mpiexec -n 3 fossph run CASE``: the parallel VTK series and probes equal the serial run."""
    pytest.importorskip("meshio")
    from fossph.cli import main
    from fossph.io.tables import read_probes
    from fossph.io.vtk import read_series

    assert main(["run", str(SMALL), "-o", str(tmp_path / "serial"), "-q"]) == 0
    fossph_exe = shutil.which("fossph", path=str(Path(sys.executable).parent)) or shutil.which("fossph")
    cmd = [fossph_exe, "run"] if fossph_exe else [sys.executable, "-m", "fossph", "run"]
    proc = launch(3, [*cmd, str(SMALL), "-o", str(tmp_path / "par"), "-q"])
    assert proc.returncode == 0, proc.stderr
    par, ser = tmp_path / "par", tmp_path / "serial"
    summary = json.loads((par / "summary.json").read_text())
    assert summary["ranks"] == 3 and summary["status"] == "completed"
    assert summary["particle_generation"] == "distributed"  # a box domain: each rank builds its own part
    assert summary["partition"]["max_deviation"] <= 0.05
    assert sorted(p.name for p in par.glob("checkpoint.r*.npz")) == [f"checkpoint.r{r:04d}.npz" for r in range(3)]
    series = read_series(ser)
    pvd = (par / "fields.pvd").read_text()
    assert pvd.count("<DataSet") == len(series) and "fields_000003.pvtu" in pvd
    for i, (_, mesh) in enumerate(series):
        T = _temperatures(par, i)
        ref = np.asarray(mesh.point_data["temperature"])
        assert np.max(np.abs(T - ref)) <= 1e-12 * np.max(np.abs(ref))
    ts, vs = read_probes(ser / "probes.csv")
    tp, vp = read_probes(par / "probes.csv")
    assert np.array_equal(ts, tp)
    for k in vs:
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-12 * np.max(np.abs(vs[k]))


def test_one_run_for_serial_and_mpi_1d_profiles_field_error_plots(tmp_path):
    """The MPI run is the serial run (fossph.app.session.run_case) on ranks: a 1D case without VTK
    keeps its profiles (gathered on rank 0), reports the field error against the exact solution and
    draws the profile plot, with the serial numbers."""
    pytest.importorskip("matplotlib")
    import fossph
    from fossph.cli import main

    ser, par = tmp_path / "serial", tmp_path / "par"
    assert main(["run", "linear-1d", "-o", str(ser), "-q", "--set", "output.vtk=false"]) == 0
    proc = launch(2, [sys.executable, "-m", "fossph.parallel", "linear-1d", "-o", str(par), "--set", "output.vtk=false"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(f"fossph {fossph.__version__}: linear-1d") == 1  # one report, from rank 0
    assert "31 particles (1D, fo-ssph) on 2 ranks" in proc.stdout and "max |T - " in proc.stdout
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ser, par))
    assert b["ranks"] == 2 and "ranks" not in a
    assert abs(a["field_error"]["max_abs"] - b["field_error"]["max_abs"]) <= 1e-12
    assert a["field_error"]["particles"] == b["field_error"]["particles"]
    assert (par / "profiles.png").is_file() and "profiles.png" in b["files"]
    sa = np.loadtxt(ser / "profiles.csv", delimiter=",", skiprows=1)
    sb = np.loadtxt(par / "profiles.csv", delimiter=",", skiprows=1)
    assert sa.shape == sb.shape and np.max(np.abs(sa - sb)) <= 1e-12
    assert a["probes"]["centre"]["exact"] == b["probes"]["centre"]["exact"]


def test_restart_same_ranks_bit_identical(tmp_path):
    pytest.importorskip("meshio")
    from fossph.io.tables import read_probes

    full, cut = tmp_path / "full", tmp_path / "cut"
    proc = launch(2, [sys.executable, "-m", "fossph.parallel", str(SMALL), "-o", str(full), "-q"])
    assert proc.returncode == 0, proc.stderr
    proc = launch(2, [sys.executable, str(SCRIPTS / "interrupt.py"), str(SMALL), str(cut), "70"])
    assert proc.returncode == 143, proc.stderr  # stopped at step 70 as by SIGTERM, checkpoint written
    assert json.loads((cut / "summary.json").read_text())["status"] == "interrupted"
    proc = launch(3, [sys.executable, "-m", "fossph.parallel", "--restart", str(cut), "-q"])
    assert proc.returncode == 2 and "same number of ranks" in proc.stderr
    assert proc.stderr.count("fossph: error") == 1  # one message, not one per rank
    proc = launch(2, [sys.executable, "-m", "fossph.parallel", "--restart", str(cut), "-q"])
    assert proc.returncode == 0, proc.stderr
    assert json.loads((cut / "summary.json").read_text())["status"] == "completed"
    for i in range(4):
        assert np.array_equal(_temperatures(full, i), _temperatures(cut, i)), i
    ta, va = read_probes(full / "probes.csv")
    tb, vb = read_probes(cut / "probes.csv")
    assert np.array_equal(ta, tb) and all(np.array_equal(va[k], vb[k]) for k in va)


@pytest.mark.parametrize("mode, code, text", [
    ("rate", 1, "rank 1 of 3: MemoryError: cannot allocate"),
    ("nan", 1, "numerical failure"),
    ("setup", 2, "initial temperature contains NaN"),
    ("bug", 1, "a bug on rank 1"),
])
def test_failure_on_one_rank_stops_all(mode, code, text):
    ranks = 3 if mode == "rate" else 2
    proc = launch(ranks, [sys.executable, "failure.py", mode], cwd=SCRIPTS, timeout=60,
                   env={"FOSSPH_MPI_TIMEOUT": "3"})
    assert proc.returncode == code if mode != "bug" else proc.returncode != 0, (proc.returncode, proc.stderr)
    assert text in proc.stderr
    if mode != "bug":  # agreed: one clean message, printed by rank 0
        assert proc.stderr.count("fossph:") == 1, proc.stderr


def test_two_pass_schemes_refuse_reentrant_flux_corners_in_parallel():
    """Serial runs give the rows next to re-entrant flux corners direct stencils (docs/method.md);
    parallel runs do not build them, so they refuse rather than give other numbers."""
    pytest.importorskip("mpi4py")
    pytest.importorskip("shapely")
    from mpi4py import MPI

    import fossph as fs
    from fossph import shapes
    from fossph.parallel.model import DistributedModel

    poly = shapes.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)],
                          holes=[[(0.35, 0.35), (0.65, 0.35), (0.65, 0.65), (0.35, 0.65)]],
                          names="outer", hole_names=["hole"])
    p = shapes.generate(poly, 1 / 14, smoothing=1.1)
    walls = {"outer": fs.Dirichlet(1.0), "hole": fs.Convection(h=4.0, t_inf=0.0)}
    with pytest.raises(fs.InputError, match="re-entrant flux-corner"):
        DistributedModel(MPI.COMM_SELF, p, fs.Material(), walls, scheme="fo-ssph")
    DistributedModel(MPI.COMM_SELF, p, fs.Material(), walls, scheme="positive")  # the way out
    held = {"outer": fs.Dirichlet(1.0), "hole": fs.Dirichlet(0.0)}  # no flux corner: accepted
    DistributedModel(MPI.COMM_SELF, p, fs.Material(), held, scheme="fo-ssph")


def test_phase_change_never_runs_without_its_latent_heat():
    """The distributed model has a constant rho c_p: a phase-change material is refused in one line (it
    once ran with the latent heat ignored, 0.37 off the serial field) and goes to the enthalpy model on
    ranks, DistributedPhaseModel, whose rate is the serial PhaseChangeModel's; a case file with one
    builds that model."""
    pytest.importorskip("mpi4py")
    from mpi4py import MPI

    import fossph as fs
    from fossph.app.case import CaseFile
    from fossph.parallel import DistributedPhaseModel
    from fossph.parallel.model import DistributedModel
    from fossph.parallel.ranks import MPIRanks

    p = fs.block([11, 6], [0.0, 0.0], [1.0, 0.5])
    walls = {"xmin": fs.Dirichlet(2.0), "xmax": fs.Flux(0.0), "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0)}
    melting = fs.Material(latent_heat=1.0, melting_temperature=0.5)
    with pytest.raises(fs.InputError, match="DistributedPhaseModel"):
        DistributedModel(MPI.COMM_SELF, p, melting, walls, scheme="positive")
    par = DistributedPhaseModel(MPI.COMM_SELF, p, melting, walls, scheme="positive")
    serial = fs.PhaseChangeModel(p, melting, walls, scheme="positive")
    H = serial.enthalpy(np.linspace(0.0, 1.0, p.n))  # solid, melting (T_m = 0.5) and liquid particles
    assert np.max(np.abs(par.rate(0.0, H[par.gid]) - serial.rate(0.0, H)[par.gid])) <= 1e-13
    assert np.array_equal(par.liquid_fraction(H[par.gid]), serial.liquid_fraction(H)[par.gid])
    case = CaseFile.from_text(MELTING_PLATE + "[time]\nend = 0.1\n")
    model, _ = MPIRanks(MPI.COMM_SELF).build(case, lambda name: nullcontext())
    assert isinstance(model, DistributedPhaseModel)


def test_nearest_particle_ties_go_to_the_lowest_index():
    """A probe midway between lattice particles reads the particle of lowest index, whatever the tree
    search's order (before, the serial tree and each rank's could pick different ones: the shipped
    square-dirichlet example's probe at (0.25, 0.5) differed by 5e-3 between serial and 2 ranks)."""
    import fossph as fs
    from fossph.particles import nearest_particles

    p = fs.rectangle(51)
    i = p.nearest([[0.25, 0.5], [0.5, 0.5], [0.23, 0.5]])
    assert np.allclose(p.x[i], [[0.24, 0.5], [0.5, 0.5], [0.22, 0.5]])  # ties: 0.24 and 0.26; 0.22 and 0.24
    x = np.array([[1.0, 0.0], [0.0, 0.0], [0.5, 0.0]])
    d, j = nearest_particles(x, [[0.25, 0.0], [0.75, 0.0]], key=np.array([7, 3, 5]))
    assert list(j) == [1, 2] and np.allclose(d, 0.25)  # keys 3 < 5 and 5 < 7 among the tied


def test_example_probes_between_particles_equal_serial_on_2_ranks(tmp_path):
    from fossph.cli import main
    from fossph.io.tables import read_probes

    args = ["-q", "--set", "output.vtk=false", "--set", "output.plots=false", "--set", "time.end=0.02",
            "--set", "time.output=[0.01, 0.02]"]
    assert main(["run", "square-dirichlet", "-o", str(tmp_path / "serial"), *args]) == 0
    exe = shutil.which("fossph", path=str(Path(sys.executable).parent)) or shutil.which("fossph")
    cmd = [exe, "run"] if exe else [sys.executable, "-m", "fossph", "run"]
    proc = launch(2, [*cmd, "square-dirichlet", "-o", str(tmp_path / "par"), *args])
    assert proc.returncode == 0, proc.stderr[-2000:]
    ts, vs = read_probes(tmp_path / "serial" / "probes.csv")
    tp, vp = read_probes(tmp_path / "par" / "probes.csv")
    assert np.array_equal(ts, tp)
    for k in vs:  # "mid-left" = (0.25, 0.5) lies midway between two particles
        assert np.max(np.abs(vs[k] - vp[k])) <= 1e-12 * np.max(np.abs(vs[k])), k
