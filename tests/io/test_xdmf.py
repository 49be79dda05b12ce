"""XDMF output (``output.format = "xdmf"``): one ``fields.h5`` with its ``fields.xdmf`` index, read by
meshio's XDMF reader and by ``fossph.load``, equal to the VTK series of the same run, and readable up
to the last complete output after an interruption."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import StopAfter

import fossph as fs
from fossph import cli
from fossph.app.case import CaseFile
from fossph.errors import InputError

meshio = pytest.importorskip("meshio")
h5py = pytest.importorskip("h5py")

from fossph.io.vtk import read_series  # noqa: E402
from fossph.io.xdmf import XDMFSeries, read_xdmf, read_xdmf_index  # noqa: E402

#: a small 2D plate of two materials (the static field ``material``), a convective wall, two probes
PLATE = """
name = "plate2"
[domain]
type = "rectangle"
lower = [0.0, 0.0]
upper = [0.1, 0.05]
n = [11, 6]
[materials.aluminium]
region = {box = [[0.0, 0.0], [0.05, 0.05]]}
k = 200.0
rho = 2700.0
cp = 900.0
[materials.steel]
region = "rest"
k = 50.0
rho = 7850.0
cp = 490.0
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 100.0
[boundary.xmax]
type = "dirichlet"
value = 0.0
[boundary.ymin]
type = "flux"
value = 0.0
[boundary.ymax]
type = "convection"
h = 50.0
t_inf = 20.0
[time]
end = 20.0
output = [5.0, 10.0]
[probes]
mid = [0.05, 0.025]
edge = [0.02, 0.05]
[output]
plots = false
"""


#: the plate of one material (restarts of several materials are refused by the checkpoint check)
ONE_MATERIAL = PLATE[:PLATE.index("[materials.aluminium]")] + "[material]\nk = 200.0\nrho = 2700.0\ncp = 900.0\n" \
    + PLATE[PLATE.index("[initial]"):]


def _case(fmt: str, text: str = PLATE) -> CaseFile:
    return CaseFile.from_text(text + f"format = {fmt}\n", "plate.toml", "plate2")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One run writing both formats, and one writing XDMF only."""
    root = tmp_path_factory.mktemp("xdmf")
    out = {}
    for name, fmt in (("both", '["vtk", "xdmf"]'), ("xdmf", '"xdmf"')):
        out[name] = cli.prepare_output(root / name, "plate2", False)
        assert cli.run_case(_case(fmt), out[name], quiet=True) == 0
    return out


def _meshio_steps(index: Path):
    with meshio.xdmf.TimeSeriesReader(index) as reader:
        points, cells = reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    return points, cells, steps


def test_xdmf_opens_with_meshio_and_equals_the_vtk_series(runs):
    d = runs["both"]
    vtk = read_series(d)
    points, cells, steps = _meshio_steps(d / "fields.xdmf")
    assert [t for t, _, _ in steps] == [t for t, _ in vtk] == [0.0, 5.0, 10.0, 20.0]
    assert cells[0].type == "vertex" and len(cells[0].data) == points.shape[0] == 66
    for (_, mesh), (_, point_data, _) in zip(vtk, steps):
        np.testing.assert_array_equal(points, mesh.points)
        assert set(point_data) == set(mesh.point_data) == {"temperature", "heat_flux", "max_temperature", "wall_tag",
                                                              "normal", "material"}
        for name, a in mesh.point_data.items():
            assert point_data[name].dtype == a.dtype and np.array_equal(point_data[name], a), name
    assert np.ptp(steps[-1][1]["temperature"]) > 10  # the run did something
    with h5py.File(d / "fields.h5", "r") as f:  # positions and static fields stored once
        assert sorted(f) == ["mesh", "static", "steps"] and sorted(f["static"]) == ["material", "normal", "wall_tag"]
        assert sorted(f["steps"]) == ["000000", "000001", "000002", "000003"]  # laid out for the run's outputs
        assert f["steps/000002/time"][()] == 10.0


def test_vtk_xdmf_reader_opens_it(runs):
    """VTK's vtkXdmfReader (ParaView's "XDMF Reader") reads every time and field (runs where the vtk
    wheel is installed: ``pip install vtk``; checked with VTK 9.7.2)."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    d = runs["both"]
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(d / "fields.xdmf"))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    vtu = read_series(d)
    assert list(times) == [t for t, _ in vtu]
    for t, mesh in vtu:
        reader.UpdateTimeStep(t)
        grid = reader.GetOutputDataObject(0)
        assert grid.GetNumberOfPoints() == grid.GetNumberOfCells() == 66
        np.testing.assert_array_equal(vtk_to_numpy(grid.GetPoints().GetData()), mesh.points)
        for name, a in mesh.point_data.items():
            np.testing.assert_array_equal(vtk_to_numpy(grid.GetPointData().GetArray(name)), a, err_msg=name)


def test_xdmf_only_run_and_load(runs):
    d, both = runs["xdmf"], runs["both"]
    assert not list(d.glob("fields*.vtu")) and not (d / "fields.pvd").exists()
    assert {"fields.h5", "fields.xdmf"} <= set(json.loads((d / "summary.json").read_text())["files"])
    r, ref = fs.load(d), fs.load(both)  # XDMF, and the VTK series of the same case
    assert r.times.tolist() == ref.times.tolist() == [0.0, 5.0, 10.0, 20.0]
    assert r.x.shape == (66, 2) and r.temperature.shape == (4, 66) and r.heat_flux.shape == (4, 66, 2)
    for name in ("x", "temperature", "heat_flux", "wall_tag", "normal", "material", "probe_times"):
        np.testing.assert_array_equal(getattr(r, name), getattr(ref, name), err_msg=name)
    assert r.probes.keys() == ref.probes.keys() and all(np.array_equal(r.probes[k], ref.probes[k]) for k in r.probes)
    assert set(r.material.tolist()) == {0, 1}


def test_plot_finds_the_xdmf(runs, capsys):
    pytest.importorskip("matplotlib")
    d = runs["xdmf"]
    (d / "contours.png").unlink(missing_ok=True)
    assert cli.main(["plot", str(d)]) == 0
    assert (d / "contours.png").is_file()


def test_interrupted_run_opens_up_to_its_last_output_and_restarts(tmp_path, capsys):
    whole = cli.prepare_output(tmp_path / "whole", "plate2", False)
    assert cli.run_case(_case('"xdmf"', ONE_MATERIAL), whole, quiet=True) == 0
    steps = json.loads((whole / "summary.json").read_text())["steps"]
    parts = cli.prepare_output(tmp_path / "parts", "plate2", False)
    assert cli.run_case(_case('"xdmf"', ONE_MATERIAL), parts, quiet=True, observers=[StopAfter(steps * 2 // 3)]) == 130
    listed = read_xdmf_index(parts / "fields.xdmf")
    assert listed == [0.0, 5.0, 10.0]  # the outputs before the stop
    _, _, got = _meshio_steps(parts / "fields.xdmf")
    assert [t for t, _, _ in got] == listed
    assert cli.main(["run", "--restart", str(parts), "-q"]) == 0
    a, b = read_xdmf(whole / "fields.xdmf"), read_xdmf(parts / "fields.xdmf")
    assert [t for t, _ in a] == [t for t, _ in b] == [0.0, 5.0, 10.0, 20.0]
    for (_, ma), (_, mb) in zip(a, b):
        for name in ("temperature", "heat_flux", "wall_tag"):
            assert np.array_equal(ma.point_data[name], mb.point_data[name]), name


KILLER = textwrap.dedent("""
    import os, signal, sys
    import h5py
    import numpy as np
    from fossph.io.xdmf import XDMFSeries

    n = 20000
    write = h5py.Dataset.__setitem__

    def killed_halfway(self, key, value):  # the fourth step: half of its heat flux written, then SIGKILL
        if self.name == "/steps/000003/heat_flux":
            write(self, slice(0, n // 2), np.asarray(value)[: n // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        write(self, key, value)

    h5py.Dataset.__setitem__ = killed_halfway
    s = XDMFSeries(sys.argv[1], np.arange(2 * n).reshape(n, 2) / n, {"normal": np.ones((n, 2))}, slots=6)
    for k in range(6):
        s.write(0.5 * k, {"temperature": np.full(n, float(k)), "heat_flux": np.full((n, 2), -float(k))})
""")


def test_a_writer_killed_mid_step_leaves_the_complete_steps_readable(tmp_path):
    proc = subprocess.run([sys.executable, "-c", KILLER, str(tmp_path)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    points, _, steps = _meshio_steps(tmp_path / "fields.xdmf")
    assert [t for t, _, _ in steps] == [0.0, 0.5, 1.0] and points.shape == (20000, 3)
    for k, (_, data, _) in enumerate(steps):
        assert np.all(data["temperature"] == k) and np.all(data["heat_flux"][:, :2] == -k)
    assert [t for t, _ in read_xdmf(tmp_path / "fields.xdmf")] == [0.0, 0.5, 1.0]
    # a restart from t = 1 continues the file: the step the kill cut off is written again
    n = 20000
    s = XDMFSeries(tmp_path, np.arange(2 * n).reshape(n, 2) / n, {"normal": np.ones((n, 2))}, resume_time=1.0)
    assert s.times == [0.0, 0.5, 1.0]
    s.write(1.5, {"temperature": np.full(n, 3.0), "heat_flux": np.zeros((n, 2))})
    got = read_xdmf(tmp_path / "fields.xdmf")
    assert [t for t, _ in got] == [0.0, 0.5, 1.0, 1.5] and np.all(got[-1][1].point_data["temperature"] == 3.0)
    assert np.all(got[-1][1].point_data["heat_flux"] == 0.0)


class _LoggedFile(io.RawIOBase):
    """A file for h5py's file-object driver that records every write (offset, bytes) HDF5 makes."""

    def __init__(self, path: Path, log: list):
        self.f, self.log = open(path, "r+b"), log

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset, whence=0):
        return self.f.seek(offset, whence)

    def tell(self):
        return self.f.tell()

    def readinto(self, b):
        return self.f.readinto(b)

    def write(self, b):
        self.log.append((self.f.tell(), bytes(b)))
        return self.f.write(b)

    def truncate(self, size=None):
        self.log.append((size, None))
        return self.f.truncate(size)

    def close(self):
        self.f.close()
        super().close()


@pytest.mark.parametrize("step", [1, 5, 16])
def test_an_output_cut_after_any_of_its_writes_leaves_the_listed_steps_intact(tmp_path, monkeypatch, step):
    """Every prefix of the writes HDF5 makes for one output (a kill between two ``pwrite`` calls),
    replayed on a copy of the file before it: the steps listed before are all intact."""
    from fossph.io import xdmf

    n = 50
    s = XDMFSeries(tmp_path / "d", np.random.default_rng(1).random((n, 3)), {"normal": np.ones((n, 3))}, slots=20)
    for k in range(step):
        s.write(0.5 * k, {"temperature": np.full(n, float(k)), "heat_flux": np.full((n, 3), -float(k))})
    before = s.h5_path.read_bytes()
    log: list = []
    opened = xdmf._open
    monkeypatch.setattr(xdmf, "_open", lambda h5, path, mode: h5.File(_LoggedFile(path, log), mode)
                        if mode == "r+" else opened(h5, path, mode))
    s.write(0.5 * step, {"temperature": np.full(n, float(step)), "heat_flux": np.full((n, 3), -float(step))})
    assert sum(b is not None for _, b in log) >= 3  # the time, the two fields (and a superblock)
    cut = tmp_path / "cut.h5"
    for p in range(len(log) + 1):
        buf = bytearray(before)
        for offset, b in log[:p]:
            if b is None:
                del buf[offset:]
            else:
                buf[len(buf):offset] = bytes(max(0, offset - len(buf)))
                buf[offset:offset + len(b)] = b
        cut.write_bytes(buf)
        with h5py.File(cut, "r") as f:
            assert np.array_equal(f["mesh/geometry"][()], s.points) and np.all(f["static/normal"][()] == 1)
            for k in range(step):
                assert f[f"steps/{k:06d}/time"][()] == 0.5 * k, (p, k)
                assert np.all(f[f"steps/{k:06d}/temperature"][()] == k), (p, k)
                assert np.all(f[f"steps/{k:06d}/heat_flux"][()] == -k), (p, k)


def test_series_rules(tmp_path):
    x = np.linspace(0, 1, 5)
    s = XDMFSeries(tmp_path, x, {"wall_tag": np.array([1, 0, 0, 0, 2])}, slots=2)
    assert read_xdmf(tmp_path / "fields.xdmf") == [] and len(s) == 0
    s.write(0.0, {"temperature": np.zeros(5)})
    s.write(0.0, {"temperature": np.ones(5)})  # the same time replaces the step
    s.write(1.0, {"temperature": np.full(5, 2.0)})
    s.write(2.0, {"temperature": np.full(5, 3.0)})  # past the two slots: two more laid out
    got = read_xdmf(tmp_path / "fields.xdmf")
    assert [t for t, _ in got] == [0.0, 1.0, 2.0] and got[0][1].point_data["temperature"].tolist() == [1.0] * 5
    assert got[2][1].point_data["temperature"].tolist() == [3.0] * 5
    with h5py.File(tmp_path / "fields.h5", "r") as f:
        assert sorted(f["steps"]) == ["000000", "000001", "000002", "000003"] and np.isnan(f["steps/000003/time"][()])
    assert got[0][1].points.shape == (5, 3) and got[0][1].point_data["wall_tag"].tolist() == [1, 0, 0, 0, 2]
    with pytest.raises(InputError, match="before the last written time"):
        s.write(1.5, {"temperature": np.zeros(5)})
    with pytest.raises(InputError, match="must be finite"):
        s.write(float("nan"), {"temperature": np.zeros(5)})
    with pytest.raises(InputError, match=r"shape \(5,\)"):
        s.write(2.0, {"temperature": np.zeros(4)})
    with pytest.raises(InputError, match="static field or the step's time"):
        s.write(2.0, {"wall_tag": np.zeros(5)})
    with pytest.raises(InputError, match=r"differ from the series' \{temperature: float64\[5\]\}"):
        s.write(2.0, {"temperature": np.zeros(5), "heat_flux": np.zeros((5, 3))})
    with pytest.raises(InputError, match="slots must be a whole number"):
        XDMFSeries(tmp_path / "other", x, slots=0)
    with pytest.raises(InputError, match="holds another"):
        XDMFSeries(tmp_path, x + 1, resume_time=1.0)
    (tmp_path / "bad.xdmf").write_text("<Xdmf><Domain/></Xdmf>")
    with pytest.raises(InputError, match="not an XDMF temporal collection"):
        read_xdmf(tmp_path / "bad.xdmf")
    with pytest.raises(InputError, match="does not exist"):
        read_xdmf(tmp_path / "missing.xdmf")


@pytest.mark.parametrize("value, text", [
    ('"hdf5"', "unknown value 'hdf5'"),
    ("3", "expected a format (vtk, xdmf) or a list of them, got number 3"),
    ("[]", "empty array"),
    ('["vtk", "vtk"]', "lists a format twice"),
    ('["vtk", 1]', "output.format[1]: expected a string"),
    ('"xdmf"\nvtk = false', "given with output.vtk = false"),
])
def test_bad_format_is_a_one_line_error_naming_the_field(tmp_path, capsys, value, text):
    with pytest.raises(InputError) as err:
        _case(value)
    message = str(err.value)
    assert message.startswith("output.format") and "\n" not in message and text in message
    path = tmp_path / "case.toml"
    path.write_text(PLATE + f"format = {value}\n")
    assert cli.main(["run", str(path), "-o", str(tmp_path / "out"), "-q"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fossph: error: output.format"), lines
