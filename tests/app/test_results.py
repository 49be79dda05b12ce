"""Results back into Python (issue 13, item 3): ``fossph.load(DIR)`` for serial and MPI output,
``fossph plot`` on MPI output, ``ParallelSimulation.run(gather=True)`` then ``result.probe``."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from helpers import MPI_SCRIPTS, launch, mpiexec
from test_cli import ROD, write_case

import fossph as fs
from fossph import cli

meshio = pytest.importorskip("meshio")

from fossph.io.tables import read_probes  # noqa: E402
from fossph.io.vtk import read_series  # noqa: E402

SMALL = MPI_SCRIPTS / "small.toml"


def test_load_a_serial_run(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["run", str(write_case(tmp_path)), "-o", str(out), "-q"]) == 0
    r = fs.load(out)
    series = read_series(out)
    assert r.times.tolist() == [t for t, _ in series] == [0.0, 0.01, 0.02]
    assert r.x.shape == (21, 1) and r.dim == 1 and r.status == "completed"
    assert r.temperature.shape == (3, 21) and r.heat_flux.shape == (3, 21, 1)
    np.testing.assert_array_equal(r.temperature[-1], series[-1][1].point_data["temperature"])
    np.testing.assert_array_equal(r.at(0.0199), r.temperature[2])
    t, v = read_probes(out / "probes.csv")
    assert np.array_equal(r.probe_times, t) and np.array_equal(r.probe("mid")[1], v["mid"])
    assert r.summary["name"] == "rod" and "[domain]" in r.case
    assert r.wall_tag.shape == (21,) and r.normal.shape == (21, 1)
    with pytest.raises(fs.InputError, match="no probe 'nope'"):
        r.probe("nope")


def test_load_without_vtk_and_bad_directories(tmp_path):
    out = tmp_path / "out"
    case = write_case(tmp_path, ROD.replace("plots = false", "plots = false\nvtk = false"))
    assert cli.main(["run", str(case), "-o", str(out), "-q"]) == 0
    r = fs.load(out)
    assert r.temperature.size == 0 and r.times.tolist() == [0.0, 0.01, 0.02] and r.probes["mid"].size > 3
    with pytest.raises(fs.InputError, match="no fields"):
        r.at(0.01)
    with pytest.raises(fs.InputError, match="not a fossph run directory"):
        fs.load(tmp_path)
    with pytest.raises(fs.InputError, match="is not a directory"):
        fs.load(tmp_path / "missing")


def _mpi():
    mpiexec()  # skips without MPI
    return launch


def test_load_and_plot_an_mpi_run(tmp_path):
    launch = _mpi()
    pytest.importorskip("matplotlib")
    assert cli.main(["run", str(SMALL), "-o", str(tmp_path / "serial"), "-q"]) == 0
    proc = launch(2, [sys.executable, "-m", "fossph", "run", str(SMALL), "-o", str(tmp_path / "par"), "-q"])
    assert proc.returncode == 0, proc.stderr
    par, ser = fs.load(tmp_path / "par"), fs.load(tmp_path / "serial")
    assert np.array_equal(par.times, ser.times)
    np.testing.assert_array_equal(par.x, ser.x)  # pieces back in the serial particle order
    assert np.max(np.abs(par.temperature - ser.temperature)) <= 1e-12 * np.max(np.abs(ser.temperature))
    assert np.max(np.abs(par.heat_flux - ser.heat_flux)) <= 1e-10 * np.max(np.abs(ser.heat_flux))
    assert np.array_equal(par.probe_times, ser.probe_times)
    code = cli.main(["plot", str(tmp_path / "par")])
    assert code == 0
    assert list((tmp_path / "par").glob("slices_*.png")) and (tmp_path / "par" / "probes.png").is_file()
    assert json.loads((tmp_path / "par" / "summary.json").read_text())["status"] == "completed"


def test_parallel_simulation_gather_then_probe():
    launch = _mpi()
    proc = launch(2, [sys.executable, str(MPI_SCRIPTS / "gather_probe.py")])
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "gather-probe OK" in proc.stdout


def test_docs_command_prints_the_case_format(capsys):
    assert cli.main(["docs"]) == 0
    assert "case-format" in capsys.readouterr().out
    assert cli.main(["docs", "case-format"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# fossph case files") and "`probe_every`" in text
    assert cli.main(["docs", "case-fromat"]) == 2
    assert "did you mean 'case-format'" in capsys.readouterr().err


def test_field_error_away_from_the_corners(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["run", "plate", "--set", "domain.n=21", "--set", "time.end=0.2", "--set", "time.output=[0.2]",
                     "--set", "output.plots=false", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    err = json.loads((out / "summary.json").read_text())["field_error"]
    assert err["interior_max_abs"] < 0.25 * err["max_abs"]  # the corner dominates the maximum (21^2, t = 0.2)
    assert "10% of the width or more inside: max" in text
