"""Tests of the output layer: atomic writes, VTK series, probe CSV, JSON, checkpoints."""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from fossph.errors import InputError
from fossph.io.atomic import atomic_save, atomic_write
from fossph.io.checkpoint import load_checkpoint, save_checkpoint
from fossph.io.tables import ProbeTable, read_json, read_probes, write_json

meshio = pytest.importorskip("meshio")

from fossph.io.vtk import VTKSeries, read_pvd, read_series  # noqa: E402


def _temp_leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".tmp" in p.name)


# -- atomic ---------------------------------------------------------------------


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old\n")
    with atomic_write(target) as fh:
        fh.write("new\n")
        # Until the block ends the old content is what readers see.
        assert target.read_text() == "old\n"
    assert target.read_text() == "new\n"
    assert _temp_leftovers(tmp_path) == []


def test_atomic_write_failure_keeps_old_file(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"precious")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(target, "wb") as fh:
            fh.write(b"half-written garbage")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"precious"
    assert _temp_leftovers(tmp_path) == []


def test_atomic_save_keeps_extension_and_cleans_up_on_error(tmp_path):
    target = tmp_path / "image.vtu"
    target.write_text("old")
    seen = []

    def good(tmp: Path) -> None:
        seen.append(tmp)
        tmp.write_text("new")

    atomic_save(target, good)
    assert target.read_text() == "new"
    assert seen[0].suffix == ".vtu" and seen[0].name.startswith(".image.tmp")
    assert seen[0].parent == tmp_path

    def bad(tmp: Path) -> None:
        tmp.write_text("partial")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_save(target, bad)
    assert target.read_text() == "new"
    assert _temp_leftovers(tmp_path) == []


def test_atomic_write_creates_parents_and_rejects_file_parent(tmp_path):
    nested = tmp_path / "a" / "b" / "c.txt"
    with atomic_write(nested) as fh:
        fh.write("x")
    assert nested.read_text() == "x"
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match="file"):
        with atomic_write(blocker / "x.txt") as fh:
            fh.write("never")


def test_atomic_write_preserves_permissions(tmp_path):
    target = tmp_path / "perm.txt"
    target.write_text("a")
    os.chmod(target, 0o640)
    with atomic_write(target) as fh:
        fh.write("b")
    assert (target.stat().st_mode & 0o777) == 0o640


# -- VTK -------------------------------------------------------------------------


def test_vtu_round_trip_2d_with_vector_padding(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.random((17, 2))
    T = rng.random(17) * 100.0
    grad = rng.standard_normal((17, 2))
    series = VTKSeries(tmp_path)
    out = series.write(0.25, pts, {"T": T, "grad_T": grad})
    assert out == tmp_path / "fields_000000.vtu"
    mesh = meshio.read(out)
    assert mesh.points.shape == (17, 3)
    np.testing.assert_array_equal(mesh.points[:, :2], pts)
    np.testing.assert_array_equal(mesh.points[:, 2], 0.0)
    np.testing.assert_array_equal(mesh.point_data["T"], T)
    assert mesh.point_data["grad_T"].shape == (17, 3)
    np.testing.assert_array_equal(mesh.point_data["grad_T"][:, :2], grad)
    np.testing.assert_array_equal(mesh.point_data["grad_T"][:, 2], 0.0)
    assert [c.type for c in mesh.cells] == ["vertex"]
    np.testing.assert_array_equal(mesh.cells[0].data.ravel(), np.arange(17))
    assert _temp_leftovers(tmp_path) == []


@pytest.mark.parametrize("dim", [1, 3])
def test_vtu_round_trip_1d_and_3d(tmp_path, dim):
    pts = np.linspace(0.0, 1.0, 3 * 5).reshape(5, 3)[:, :dim]
    series = VTKSeries(tmp_path, basename="run")
    series.write(0.0, pts, {"T": np.arange(5.0), "q": np.ones((5, dim))})
    (t, mesh), = read_series(tmp_path, basename="run")
    assert t == 0.0
    np.testing.assert_array_equal(mesh.points[:, :dim], pts)
    np.testing.assert_array_equal(mesh.points[:, dim:], 0.0)
    assert mesh.point_data["q"].shape == (5, 3)
    np.testing.assert_array_equal(mesh.point_data["T"], np.arange(5.0))


def test_pvd_lists_steps_and_parses_as_xml(tmp_path):
    pts = np.zeros((3, 2))
    pts[:, 0] = [0.0, 0.5, 1.0]
    series = VTKSeries(tmp_path)
    times = [0.0, 0.1 + 0.2, 1.0 / 3.0]
    for i, t in enumerate(times):
        series.write(t, pts, {"T": np.full(3, float(i))})
    root = ET.parse(tmp_path / "fields.pvd").getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    ds = root.find("Collection").findall("DataSet")
    assert [d.get("file") for d in ds] == [f"fields_{i:06d}.vtu" for i in range(3)]
    assert [float(d.get("timestep")) for d in ds] == times  # exact: repr precision
    assert read_pvd(tmp_path / "fields.pvd") == list(zip(times, [d.get("file") for d in ds]))
    got = read_series(tmp_path)
    assert [t for t, _ in got] == times
    for i, (_, mesh) in enumerate(got):
        np.testing.assert_array_equal(mesh.point_data["T"], float(i))


def test_resume_drops_later_entries_and_appends(tmp_path):
    pts = np.arange(8.0).reshape(4, 2)
    s = VTKSeries(tmp_path)
    for t in (0.0, 0.5, 1.0, 1.5):
        s.write(t, pts, {"T": np.full(4, t)})
    r = VTKSeries(tmp_path, resume_time=0.5)
    assert r.times == [0.0, 0.5]
    # The pvd is rewritten at once, even before the next write.
    assert [t for t, _ in read_pvd(tmp_path / "fields.pvd")] == [0.0, 0.5]
    r.write(0.75, pts, {"T": np.full(4, 0.75)})
    entries = read_pvd(tmp_path / "fields.pvd")
    assert entries == [(0.0, "fields_000000.vtu"), (0.5, "fields_000001.vtu"), (0.75, "fields_000002.vtu")]
    np.testing.assert_array_equal(read_series(tmp_path)[-1][1].point_data["T"], 0.75)

    again = VTKSeries.open_existing(tmp_path)
    assert again.times == [0.0, 0.5, 0.75]
    # Same time as the last entry replaces it rather than duplicating.
    again.write(0.75, pts, {"T": np.full(4, 7.0)})
    assert [t for t, _ in read_pvd(tmp_path / "fields.pvd")] == [0.0, 0.5, 0.75]
    np.testing.assert_array_equal(read_series(tmp_path)[-1][1].point_data["T"], 7.0)
    with pytest.raises(InputError, match="before the last"):
        again.write(0.1, pts, {"T": np.zeros(4)})


def test_vtk_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        VTKSeries.open_existing(tmp_path / "nothing")
    s = VTKSeries(tmp_path)
    with pytest.raises(InputError, match="shape"):
        s.write(0.0, np.zeros((4, 4)), {})
    with pytest.raises(InputError, match="T"):
        s.write(0.0, np.zeros((4, 2)), {"T": np.zeros(5)})
    with pytest.raises(InputError, match="finite"):
        s.write(math.nan, np.zeros((4, 2)), {})
    text = "<VTKFile><Collection>"
    (tmp_path / "bad.pvd").write_text(text)
    with pytest.raises(InputError, match="bad.pvd") as e:
        read_pvd(tmp_path / "bad.pvd")
    # one line naming the file and where the XML ends early: the unclosed elements end at column len(text)
    msg = str(e.value)
    assert "\n" not in msg and f"line 1, column {len(text)}" in msg, msg


# -- probe CSV -----------------------------------------------------------------


def test_probe_csv_round_trip_exact(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / "probes.csv"
    table = ProbeTable(path, ["centre", "corner"])
    times = np.cumsum(rng.random(20) * 1e-3)
    vals = rng.standard_normal((20, 2)) * 1e3
    for t, v in zip(times, vals):
        table.append(t, v)
    assert path.read_text().splitlines()[0] == "time,centre,corner"
    t_read, data = read_probes(path)
    np.testing.assert_array_equal(t_read, times)  # %.17g is exact
    np.testing.assert_array_equal(data["centre"], vals[:, 0])
    np.testing.assert_array_equal(data["corner"], vals[:, 1])
    table.append(times[-1] + 1.0, {"corner": 2.0, "centre": 1.0})
    _, data = read_probes(path)
    assert data["centre"][-1] == 1.0 and data["corner"][-1] == 2.0
    with pytest.raises(InputError, match="expected 2"):
        table.append(100.0, [1.0])
    with pytest.raises(InputError, match="before"):
        table.append(0.0, [1.0, 2.0])


def test_probe_resume_truncates_later_rows(tmp_path):
    path = tmp_path / "p.csv"
    table = ProbeTable(path, ["a"])
    for i in range(5):
        table.append(0.1 * i, [float(i)])
    # A crash mid-write leaves an incomplete last line.
    with open(path, "a") as fh:
        fh.write("0.5,12")
    resumed = ProbeTable.resume(path, 0.2, names=["a"])
    assert resumed.last_time == pytest.approx(0.2)
    t, d = read_probes(path)
    np.testing.assert_array_equal(d["a"], [0.0, 1.0, 2.0])
    resumed.append(0.2, [22.0])  # same time: replaces the row
    resumed.append(0.3, [33.0])
    t, d = read_probes(path)
    np.testing.assert_array_equal(t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(d["a"], [0.0, 1.0, 22.0, 33.0])
    with pytest.raises(InputError, match="columns"):
        ProbeTable.resume(path, 0.3, names=["b"])
    with pytest.raises(InputError, match="does not exist"):
        ProbeTable.resume(tmp_path / "missing.csv", 0.0)
    fresh = ProbeTable.resume(tmp_path / "new.csv", 0.0, names=["x", "y"])
    assert fresh.last_time is None
    assert (tmp_path / "new.csv").read_text() == "time,x,y\n"


def test_probe_names_validated(tmp_path):
    with pytest.raises(InputError):
        ProbeTable(tmp_path / "p.csv", ["a,b"])
    with pytest.raises(InputError, match="duplicate"):
        ProbeTable(tmp_path / "p.csv", ["a", "a"])
    with pytest.raises(InputError, match="reserved"):
        ProbeTable(tmp_path / "p.csv", ["time"])


# -- JSON ------------------------------------------------------------------------


def test_json_converts_numpy_and_round_trips(tmp_path):
    path = tmp_path / "summary.json"
    obj = {
        "n": np.int64(3),
        "dt": np.float32(0.5),
        "ok": np.bool_(True),
        "errors": np.array([1e-3, 2.5e-4]),
        "grid": (np.arange(2), [np.float64(1.0)]),
        "path": tmp_path,
        "nested": {"none": None},
    }
    write_json(path, obj)
    text = path.read_text()
    assert text.endswith("\n") and "\n  " in text  # pretty printed
    back = json.loads(text)
    assert back == {
        "n": 3,
        "dt": 0.5,
        "ok": True,
        "errors": [1e-3, 2.5e-4],
        "grid": [[0, 1], [1.0]],
        "path": str(tmp_path),
        "nested": {"none": None},
    }
    assert read_json(path) == back


def test_json_refuses_nan_naming_key(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"old": true}\n')
    with pytest.raises(ValueError, match=r"errors\.L2\[1\]"):
        write_json(path, {"errors": {"L2": np.array([0.1, np.nan])}})
    with pytest.raises(ValueError, match="rate"):
        write_json(path, {"rate": float("inf")})
    assert path.read_text() == '{"old": true}\n'
    assert _temp_leftovers(tmp_path) == []
    with pytest.raises(TypeError, match="obj"):
        write_json(path, {"obj": object()})
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(InputError, match="broken.json"):
        read_json(tmp_path / "broken.json")


# -- checkpoints -----------------------------------------------------------------


def test_checkpoint_round_trip_bit_identical(tmp_path):
    rng = np.random.default_rng(2)
    T = rng.standard_normal(50)
    T[3] = -0.0
    T[7] = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), dtype=np.float64)[0]  # NaN payload
    T[9] = np.inf
    ids = np.arange(12, dtype=np.int32).reshape(3, 4)
    f32 = rng.random(5).astype(np.float32)
    path = tmp_path / "state.chk"  # extension other than .npz on purpose
    save_checkpoint(
        path, T=T, ids=ids, f32=f32, time=0.1 + 0.2, step=42, done=False, name="run-1",
        nstep=np.int64(7), meta={"config": {"h": 0.05}, "hash": "abc"},
    )
    assert not (tmp_path / "state.chk.npz").exists()
    assert _temp_leftovers(tmp_path) == []
    got = load_checkpoint(path)
    assert got["T"].dtype == T.dtype and got["T"].tobytes() == T.tobytes()
    assert got["ids"].dtype == np.int32 and got["ids"].shape == (3, 4)
    np.testing.assert_array_equal(got["ids"], ids)
    assert got["f32"].dtype == np.float32 and got["f32"].tobytes() == f32.tobytes()
    assert type(got["time"]) is float and got["time"] == 0.1 + 0.2
    assert type(got["step"]) is int and got["step"] == 42
    assert got["done"] is False
    assert got["name"] == "run-1"
    assert isinstance(got["nstep"], np.int64) and got["nstep"] == 7
    assert got["meta"] == {"config": {"h": 0.05}, "hash": "abc"}


def test_checkpoint_errors_name_the_path(tmp_path):
    missing = tmp_path / "missing.npz"
    with pytest.raises(InputError, match="missing.npz"):
        load_checkpoint(missing)
    path = tmp_path / "good.npz"
    save_checkpoint(path, T=np.arange(1000.0))
    data = path.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="truncated.npz"):
        load_checkpoint(truncated)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip file at all" * 10)
    with pytest.raises(InputError, match="garbage.npz"):
        load_checkpoint(garbage)
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF  # inside the array payload: CRC mismatch
    bad = tmp_path / "flipped.npz"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(InputError, match="flipped.npz"):
        load_checkpoint(bad)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(InputError, match="foreign.npz"):
        load_checkpoint(foreign)
    with pytest.raises(InputError, match="obj"):
        save_checkpoint(tmp_path / "o.npz", obj=np.array([object()]))
