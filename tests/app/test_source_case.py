"""The [source] table's moving heat sources (fossph.app.sources) and the laser-track example."""

import numpy as np
import pytest

import fossph as fs
from fossph.app.case import CaseFile
from fossph.sources.heat import quadrature_weights

BASE = """
[domain]
type = "rectangle"
upper = [1.0, 0.5]
spacing = 0.05
[material]
rho = 1.0
cp = 1.0
k = 1.0
[initial]
T = 0.0
[boundary.xmin]
type = "flux"
[boundary.xmax]
type = "flux"
[boundary.ymin]
type = "flux"
[boundary.ymax]
type = "{top}"
{topkeys}
[time]
end = 0.1
[source]
"""


def case(source: str, top: str = "flux", topkeys: str = "", tmp_path=None) -> CaseFile:
    text = BASE.format(top=top, topkeys=topkeys) + source
    if tmp_path is None:
        return CaseFile.from_text(text)
    f = tmp_path / "case.toml"
    f.write_text(text)
    return CaseFile.load(f)


def test_laser_track_example_runs():
    cf = CaseFile.load("laser-track", overrides=["time.end=0.5", "time.every=0.25"])
    built = cf.build()
    sim = cf.simulation(built)
    assert sim.source_dt == pytest.approx(0.25 * 7.5e-4 / 0.01)
    model = built.model
    w = quadrature_weights(model.particles)
    assert w @ model.source_values(0.3, np.zeros(model.n)) == pytest.approx(0.4 * 1e5, rel=1e-12)
    assert not np.any(model.source_values(1.45, np.zeros(model.n)))  # the travel move: off
    res = sim.run(cf.times)
    assert res.temperatures[-1].max() > 100.0


def test_inline_polyline_and_expression_paths():
    cf = case('type = "goldak"\npower = 2.0\na_f = 0.1\na_r = 0.2\nb = 0.1\n'
              'path = {points = [[0.2, 0.25], [0.8, 0.25]], speed = 2.0}\n')
    m = cf.model()
    assert quadrature_weights(m.particles) @ m.source_values(0.1, np.zeros(m.n)) == pytest.approx(2.0)
    cf = case('type = "gaussian"\nradius = 0.1\npath = {x = "0.2 + t", y = "0.25", end = 0.5}\n')
    assert cf.moving.max_dt() == pytest.approx(0.25 * 0.1 / 1.0, rel=1e-6)


def test_surface_flux_adds_to_the_wall_flux():
    cf = case('type = "gaussian-flux"\nwall = "ymax"\nradius = 0.1\npower = 3.0\n'
              'path = {points = [[0.2, 0.5], [0.8, 0.5]], speed = 1.0}\n', topkeys="value = 2.0")
    m = cf.model()
    p = m.particles
    top = p.walls["ymax"].index
    q = m.boundaries.conditions["ymax"].value(p.x[top], 0.2)
    area = 2 * quadrature_weights(p)[top] / p.spacing[top]
    assert area @ (q - 2.0) == pytest.approx(3.0)


def test_scan_path_file_relative_to_the_case(tmp_path):
    (tmp_path / "scan.csv").write_text("t,x,y,power\n0,0.2,0.25,1\n0.5,0.8,0.25,0\n")
    cf = case('type = "gaussian"\nradius = 0.1\npath = "scan.csv"\n', tmp_path=tmp_path)
    assert cf.moving.path.t.tolist() == [0.0, 0.5]
    (tmp_path / "scan.csv").write_text("t,x,y,power\n0,0.2,0.25,1\n0.5,0.8,0.25,0\n0.4,0.8,0.3,1\n")
    with pytest.raises(fs.InputError, match=r"^source.path \(scan.csv\): times must be strictly increasing; row 2"):
        case('type = "gaussian"\nradius = 0.1\npath = "scan.csv"\n', tmp_path=tmp_path)


POLY = 'path = {points = [[0.2, 0.25], [0.8, 0.25]], speed = 1.0}\n'


@pytest.mark.parametrize("source, message", [
    ('type = "gaussian"\nradius = 0.0\n' + POLY, "source.radius: must be positive, got 0"),
    ('type = "gaussian"\nradius = 0.1\npower = -5\n' + POLY, "source.power: must not be negative, got -5"),
    ('type = "laser"\nradius = 0.1\n' + POLY, "source.type: unknown value 'laser'"),
    ('type = "gaussian"\nradius = 0.1\nG = 3\n' + POLY, "source.G: unknown key"),
    ('type = "gaussian"\nradius = 0.1\n', "source.path: missing"),
    ('type = "gaussian"\nradius = 0.1\npath = {points = [[0.2, 0.25], [0.8, 0.25]], speed = -1.0}\n',
     "source.path.speed: must be positive"),
    ('type = "goldak"\na_f = 0.1\nb = 0.1\n' + POLY, "source.a_r: missing"),
])
def test_bad_sources_name_the_field(source, message):
    with pytest.raises(fs.InputError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        case(source)


@pytest.mark.parametrize("source, top, message", [
    ('type = "gaussian"\nradius = 0.02\n' + POLY, "flux",
     "source.radius: 0.02 is too narrow for the particle spacing 0.05 near the path: it must be >= 0.05 "
     "(or the spacing <= 0.02)"),
    ('type = "gaussian"\nradius = 0.1\npath = {points = [[0.2, 0.25], [1.5, 0.25]], speed = 1.0}\n', "flux",
     "source.path leaves the domain at (1.5, 0.25); set leaves = true if it may"),
    ('type = "gaussian-flux"\nwall = "ymax"\nradius = 0.1\n' + POLY, "dirichlet",
     'source.wall: boundary.ymax must be a flux wall (type = "flux") to take the moving flux, not \'dirichlet\''),
])
def test_sources_checked_on_the_particles(source, top, message):
    cf = case(source, top=top, topkeys="value = 0.0" if top == "dirichlet" else "")
    with pytest.raises(fs.InputError) as err:
        cf.model()
    assert str(err.value) == message


def test_copied_example_takes_its_scan_path(tmp_path, capsys):
    from fossph import cli

    assert cli.main(["examples", "laser-track", str(tmp_path)]) == 0
    assert (tmp_path / "laser-track.csv").is_file()
    cf = CaseFile.load(tmp_path / "laser-track.toml")
    assert cf.moving.path.t.size == 5


def test_run_summary_and_output_hold_the_scan_path(tmp_path):
    import json

    from fossph import cli

    out = tmp_path / "run"
    code = cli.main(["run", "laser-track", "-o", str(out), "--set", "time.end=0.2", "--set", "time.every=0.1",
                     "--set", "output.vtk=false", "--set", "output.plots=false"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dt_source"] == pytest.approx(0.01875) and summary["dt"] <= summary["dt_source"]
    from fossph.app.examples import example_files

    assert (out / "laser-track.csv").read_text() == example_files("laser-track")[0].read_text()
