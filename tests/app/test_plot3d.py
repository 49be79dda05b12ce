"""3D pictures and notebooks (issue 25, items 4 and 5): ``fossph plot`` slices of a 3D run (the
cube-3d example, few particles), ``--slice`` planes, ``--pyvista`` without pyvista, ``fossph check
--plot``, the summaries of ``fossph.load`` results, HeatModel, Simulation and Result, and the inline
figures of ``fossph.load(DIR).plot()``."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from test_cli import one_line_error

import fossph as fs
from fossph import cli

pytest.importorskip("matplotlib")
pytest.importorskip("meshio")

#: the cube-3d example, small: 7^3 particles, one output (t = 0.02)
CUBE = ["cube-3d", "--set", "domain.n=7", "--set", "time.end=0.02", "--set", "time.output=[0.02]",
        "--set", "time.dt=1e-3", "--set", 'scheme.name="fo-ssph"']


@pytest.fixture(autouse=True)
def _agg(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    """A run of the cube-3d example with 343 particles."""
    out = tmp_path_factory.mktemp("cube") / "run"
    assert cli.main(["run", *CUBE, "-o", str(out), "-q"]) == 0
    return out


def _picture(path):
    """An image that is not a blank canvas: many colours, some contrast."""
    from matplotlib.image import imread

    assert path.is_file() and path.stat().st_size > 10_000
    img = imread(path)[..., :3]
    assert float(img.std()) > 0.05
    assert np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0).shape[0] > 100
    return img


def test_cube_run_draws_slices_and_plot_redraws_named_planes(cube, capsys, monkeypatch):
    from fossph.io import plots

    assert [p.name for p in cube.glob("slices_*.png")] == ["slices_000001.png"]
    before = _picture(cube / "slices_000001.png")
    seen = {}
    real = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.setdefault(path.name, fig) and real(fig, path))
    assert cli.main(["plot", str(cube), "--slice", "x=0.5", "--slice", "z=0.2"]) == 0
    assert f"wrote {cube / 'slices_000001.png'}, {cube / 'probes.png'}" in capsys.readouterr().out
    fig = seen["slices_000001.png"]
    assert [a.get_title() for a in fig.axes if a.get_title()] == ["x = 0.5", "z = 0.2"]
    assert fig.get_suptitle() == "cube-3d: temperature, t = 0.02"
    after = _picture(cube / "slices_000001.png")
    assert after.shape != before.shape  # two panels now, three before


def test_plot_bad_planes_and_pyvista_missing(cube, capsys, monkeypatch):
    for args, message in ((["--slice", "w=1"], "--slice 'w=1': expected AXIS=VALUE"),
                          (["--slice", "y=3"], "slice y = 3 is outside the particles (y from 0 to 1)")):
        assert cli.main(["plot", str(cube), *args]) != 0
        assert message in one_line_error(capsys.readouterr().err)
    monkeypatch.setitem(sys.modules, "pyvista", None)
    assert cli.main(["plot", str(cube), "--pyvista"]) != 0
    assert one_line_error(capsys.readouterr().err) == \
        "fossph: error: --pyvista needs pyvista: pip install 'fossph[plot]'"


def test_check_plot_draws_the_particles(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    from fossph.io import plots

    seen = {}
    real = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.setdefault(path.name, fig) and real(fig, path))
    # a shapes case (two regions of an assembly, two materials)
    assert cli.main(["check", "insulated-wire", "--set", "domain.spacing=0.5", "--plot"]) == 0
    assert "wrote results/insulated-wire-particles.png" in capsys.readouterr().out
    _picture(tmp_path / "results" / "insulated-wire-particles.png")
    walls, materials = (a.get_legend() for a in seen["insulated-wire-particles.png"].axes)
    assert [t.get_text().split(" (")[0] for t in walls.get_texts()] == ["interior", "outer"]
    assert [t.get_text().split(" (")[0] for t in materials.get_texts()] == ["wire", "insulation"]
    assert cli.main(["check", "cube-3d", "--set", "domain.n=5", "--plot"]) == 0
    _picture(tmp_path / "results" / "cube-3d-particles.png")
    assert cli.main(["check", "linear-1d", "--plot"]) != 0
    assert "particle pictures are drawn for 2D and 3D cases" in one_line_error(capsys.readouterr().err)


def test_load_summary_and_inline_figures(cube):
    r = fs.load(cube)
    assert repr(r) == "RunResults(run: cube-3d, status: completed, outputs: 0, 0.02, particles: 343 (3D))"
    page = r._repr_html_()
    assert page.startswith("<div><b>RunResults</b><table>") and "centre, off-centre" in page
    figs = r.plot(planes=["y=0.5"], most=1)
    assert [f.get_suptitle() for f in figs] == ["cube-3d: temperature, t = 0.02", ""]
    assert figs[1].axes[0].get_title() == "cube-3d: probes"
    assert repr(figs).startswith("Figures(2: 'cube-3d: temperature, t = 0.02'")
    assert figs._repr_html_().count("<img src='data:image/png;base64,") == 2


def test_model_simulation_result_summaries():
    p = fs.rectangle(6)
    model = fs.HeatModel(p, fs.Material(k=2.0, rho=1.0, cp=3.0),
                         {"xmin": fs.Dirichlet(1.0), "xmax": fs.Flux(0.0), "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0)},
                         scheme="fo-ssph")
    assert repr(model) == "HeatModel(particles: 36 (2D, spacing 0.2), scheme: fo-ssph, walls: 4, material: k = 2, rho cp = 3)"
    assert "Dirichlet(value=1.0)" in model._repr_html_()
    sim = fs.Simulation(model, initial=0.0)
    assert repr(sim).startswith("Simulation(integrator: pc, dt: ") and "t: 0, steps: 0)" in repr(sim)
    result = sim.run([0.01, 0.02])
    assert repr(result).startswith("Result(outputs: 0.01, 0.02, particles: 36 (2D, spacing 0.2), steps: ")
    assert "T at the last output" in result._repr_html_() and "<table>" in sim._repr_html_()


def test_a_repr_never_raises():
    sim = object.__new__(fs.Simulation)  # nothing set: the summary cannot be read
    assert repr(sim) == "<Simulation object>" and sim._repr_html_() == "&lt;Simulation object&gt;"
