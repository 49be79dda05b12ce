"""Run observers: probe interpolation, VTK fields, checkpoints, progress bar, interrupt guard."""

from __future__ import annotations

import io
import os
import signal

import numpy as np
import pytest

import fossph as fs
from fossph.app.observers import (
    Checkpointer,
    InterruptGuard,
    LogObserver,
    ProbeInterpolator,
    ProbeRecorder,
    ProgressBar,
    RunLog,
    StopRequested,
    VTKWriter,
)
from fossph.io.checkpoint import load_checkpoint
from fossph.io.tables import read_probes


def small_model():
    p = fs.rectangle((9, 7), smoothing=1.2)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Flux(0.5), "ymin": fs.Dirichlet(0.0), "ymax": fs.Robin(1.0)}
    return fs.HeatModel(p, fs.Material(k=[1.0, 2.0]), walls, scheme="fo-ssph")


def test_probe_interpolator_is_first_order_and_matches_the_model():
    model = small_model()
    pts = np.array([[0.31, 0.47], [0.5, 0.5], [1.0, 0.0], [0.07, 0.93]])
    x = model.particles.x
    linear = 2.0 + 3.0 * x[:, 0] - 1.5 * x[:, 1]
    interp = ProbeInterpolator(model, pts)
    np.testing.assert_allclose(interp(linear), 2.0 + 3.0 * pts[:, 0] - 1.5 * pts[:, 1], rtol=0, atol=1e-12)
    T = np.sin(3 * x[:, 0]) * np.cos(2 * x[:, 1])
    np.testing.assert_allclose(interp(T), model.interpolate(T, pts), rtol=0, atol=1e-14)


def test_vtk_writer_and_probe_recorder(tmp_path):
    meshio = pytest.importorskip("meshio")
    from fossph.io.vtk import read_series

    model = small_model()
    sim = fs.Simulation(model, initial=0.5)
    probes = ProbeRecorder(tmp_path / "probes.csv", model, {"a": (0.5, 0.5), "b": (0.25, 0.75)}, every=3)
    vtk = VTKWriter(tmp_path, model)
    sim.run([0.0, 2 * sim.dt, 7 * sim.dt], [vtk, probes])
    series = read_series(tmp_path)
    assert [t for t, _ in series] == pytest.approx([0.0, 2 * sim.dt, 7 * sim.dt], rel=1e-14)
    mesh = series[-1][1]
    assert isinstance(mesh, meshio.Mesh)
    np.testing.assert_array_equal(mesh.point_data["temperature"], sim.T)
    np.testing.assert_allclose(mesh.point_data["heat_flux"][:, :2], model.flux(sim.t, sim.T))
    np.testing.assert_array_equal(mesh.point_data["wall_tag"], model.particles.wall_tags())
    np.testing.assert_array_equal(mesh.point_data["normal"][:, :2], model.particles.normals())
    times, values = read_probes(tmp_path / "probes.csv")
    # t = 0, step 2 (output), step 3, step 6, step 7 (output)
    assert times.size == 5 and times[-1] == sim.t
    np.testing.assert_array_equal(values["a"][-1], model.interpolate(sim.T, [[0.5, 0.5]])[0])


def test_checkpointer_every_steps_and_log(tmp_path):
    model = small_model()
    sim = fs.Simulation(model, initial=0.0)
    log = RunLog(tmp_path / "fossph.log")
    ck = Checkpointer(tmp_path / "checkpoint.npz", lambda: {"name": "x"}, steps=4, log=log)
    sim.run([5 * sim.dt, 10 * sim.dt], [ck, LogObserver(log)])
    state = load_checkpoint(tmp_path / "checkpoint.npz")
    assert state["steps"] == 8 and state["meta"] == {"name": "x", "status": "running", "last_output": 5 * sim.dt}
    text = (tmp_path / "fossph.log").read_text()
    assert "checkpoint at t" in text and "output t = " in text and "finished at t" in text


def test_progress_bar_reports_time_and_rate():
    pytest.importorskip("tqdm")
    out = io.StringIO()
    model = small_model()
    sim = fs.Simulation(model, initial=0.0)
    bar = ProgressBar(end=50 * sim.dt, enabled=True, delay=0.0, file=out, interval=0.0)
    sim.run([50 * sim.dt], [bar])
    text = out.getvalue()
    assert "steps/s" in text and "t = " in text and bar.bar is None
    quiet = io.StringIO()
    fs.Simulation(model, initial=0.0).run([sim.dt], [ProgressBar(end=1.0, enabled=False, file=quiet)])
    assert quiet.getvalue() == ""


def test_interrupt_guard_stops_at_a_step_boundary():
    model = small_model()
    sim = fs.Simulation(model, initial=0.0)
    old = signal.getsignal(signal.SIGINT)

    class Kill(fs.Observer):
        def on_step(self, s):
            if s.steps == 3:
                os.kill(os.getpid(), signal.SIGTERM)

    with InterruptGuard() as guard:
        with pytest.raises(StopRequested) as info:
            sim.run([100 * sim.dt], [Kill(), guard])
    assert info.value.exit_code == 143 and sim.steps in (3, 4)
    assert sim._segment[3] == sim.steps  # consistent state: restartable
    assert signal.getsignal(signal.SIGINT) is old
