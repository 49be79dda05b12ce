"""XDMF output of an MPI run (``mpiexec -n 2``): gathered on rank 0 into one ``fields.h5``, in the
global particle order, equal to the ``.pvtu`` pieces of the same run and loaded by ``fossph.load``."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from helpers import MPI_SCRIPTS, launch

import fossph as fs

SMALL = MPI_SCRIPTS / "small.toml"


def test_mpi_run_writes_one_xdmf_file_equal_to_its_pieces(tmp_path):
    pytest.importorskip("meshio")
    h5py = pytest.importorskip("h5py")
    from fossph.io.vtk import read_series
    from fossph.io.xdmf import read_xdmf

    par = tmp_path / "par"
    proc = launch(2, [sys.executable, "-m", "fossph.parallel", str(SMALL), "-o", str(par), "-q",
                      "--set", 'output.format=["vtk", "xdmf"]'])
    assert proc.returncode == 0, proc.stderr
    pieces, xdmf = read_series(par), read_xdmf(par / "fields.xdmf")  # pieces put in the global order
    assert [t for t, _ in xdmf] == [t for t, _ in pieces] == [0.0, 0.005, 0.01, 0.03]
    for (_, a), (_, b) in zip(pieces, xdmf):
        np.testing.assert_array_equal(a.points, b.points)
        assert set(a.point_data) == set(b.point_data)
        for name in a.point_data:
            assert np.array_equal(a.point_data[name], b.point_data[name]), name
    static = xdmf[0][1].point_data
    assert static["global_index"].tolist() == list(range(960)) and np.bincount(static["rank"]).tolist() == [480, 480]
    with h5py.File(par / "fields.h5", "r") as f:
        assert sorted(f["steps"]) == ["000000", "000001", "000002", "000003"]
    (par / "fields.pvd").unlink()  # load reads the XDMF file alone
    r = fs.load(par)
    assert r.times.tolist() == [0.0, 0.005, 0.01, 0.03] and r.temperature.shape == (4, 960)
    np.testing.assert_array_equal(r.temperature[-1], xdmf[-1][1].point_data["temperature"])
