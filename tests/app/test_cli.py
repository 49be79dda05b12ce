"""The command line: end-to-end runs in subprocesses, outputs read back, restarts, bad input."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import dense_eigenvalues

import fossph as fs
from fossph import cli
from fossph.app.case import CaseFile
from fossph.io.tables import read_probes

meshio = pytest.importorskip("meshio")

from fossph.io.vtk import read_series  # noqa: E402

ENV = {**os.environ, "PYTHONWARNINGS": "error::RuntimeWarning"}


def fossph(*args, cwd=None, timeout=120):
    """``fossph ARGS`` in a subprocess (the same interpreter)."""
    return subprocess.run([sys.executable, "-m", "fossph", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=ENV)


@pytest.fixture
def run_cli(capsys):
    """``fossph ARGS`` in this process: (exit code, stdout, stderr)."""
    def call(*args):
        code = cli.main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err
    return call


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fossph: error: ") and "Traceback" not in err
    return lines[0]


ROD = """
name = "rod"
[domain]
type = "interval"
n = 21
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 0.0
[boundary.xmax]
type = "dirichlet"
value = 1.0
[time]
end = 0.02
dt = 1e-4
output = [0.01]
[probes]
mid = [0.5]
[output]
plots = false
"""


def write_case(tmp_path: Path, text: str = ROD, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# -- end to end ---------------------------------------------------------------------------------
def test_main_job_plate_writes_results_and_compares_with_exact_and_paper(tmp_path):
    """``fossph run plate`` (made small with --set) in a subprocess; outputs read back with meshio."""
    sets = ["--set", "domain.n=21", "--set", "time.end=0.1", "--set", "time.output=[0.05, 0.1]"]
    res = fossph("run", "plate", *sets, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    out = res.stdout
    assert "probe centre at (0.5, 0.5)" in out and "paper" in out and "80.69" in out and "154.93" in out
    d = tmp_path / "results" / "plate"
    for name in ("case.toml", "summary.json", "probes.csv", "fields.pvd", "fossph.log", "checkpoint.npz",
                 "contours.png", "probes.png"):
        assert (d / name).is_file(), name
    assert not [p for p in d.iterdir() if ".tmp" in p.name]
    series = read_series(d)
    assert [t for t, _ in series] == pytest.approx([0.0, 0.05, 0.1], rel=1e-12)
    mesh = series[-1][1]
    x, T = mesh.points[:, :2], mesh.point_data["temperature"]
    assert mesh.point_data["heat_flux"].shape == (441, 3) and mesh.point_data["wall_tag"].max() == 0b1010
    centre = int(np.argmin(np.linalg.norm(x - 0.5, axis=1)))
    exact = fs.exact.plate(0.5, 0.5, 0.1)
    assert abs(T[centre] - exact) < 0.5  # 155 C at 21 x 21 particles
    inner = (x.min(axis=1) > 0.2) & (x.max(axis=1) < 0.8)
    np.testing.assert_allclose(T[inner], fs.exact.plate(x[inner, 0], x[inner, 1], 0.1), atol=3.0)
    times, probes = read_probes(d / "probes.csv")
    assert probes["centre"][-1] == T[centre]  # a probe on a particle is that particle's value
    summary = json.loads((d / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["particles"] == 441 and summary["steps"] == 1000
    assert summary["fossph"] == fs.__version__ and summary["case"]["domain"]["n"] == 21
    assert summary["peak_memory_mib"] > 0 and summary["wall_time_s"] > 0 and summary["dt"] == 1e-4
    assert abs(summary["probes"]["centre"]["exact"][-1] - exact) < 1e-9
    # the stored case reproduces the run's case (restart needs nothing else)
    assert CaseFile.from_text((d / "case.toml").read_text()).n == [21, 21]


def test_run_1d_profile_against_exact(tmp_path, run_cli):
    code, out, err = run_cli("run", "linear-1d", "--set", "domain.n=41", "--set", "time.end=0.1", "--set",
                             "time.output=[0.05]", "-o", tmp_path / "out", "-q")
    assert code == 0 and out == "", err
    d = tmp_path / "out"
    assert (d / "profiles.png").is_file()
    times, probes = read_probes(d / "probes.csv")
    assert times.size > 500 and np.all(np.diff(times) > 0)  # a dense history by default
    at = [int(np.flatnonzero(np.isclose(times, t, rtol=0, atol=1e-12))[0]) for t in (0.0, 0.05, 0.1)]
    assert times[at[1]] == 0.05 and times[at[2]] == 0.1  # output times land exactly
    assert "0.05," in (d / "probes.csv").read_text().splitlines()[at[1] + 1]  # written without float noise
    err = np.abs(probes["centre"][at[1:]] - fs.exact.linear_1d(0.5, times[at[1:]]))
    assert err[0] < 1e-3 and err[1] < 1e-4  # the paper's Table 1 at N = 41: 2.3e-4, 3.2e-4
    mesh = read_series(d)[-1][1]
    np.testing.assert_allclose(mesh.point_data["temperature"], fs.exact.linear_1d(mesh.points[:, 0], 0.1),
                               atol=1e-3)


def test_default_directory_is_replaced_only_when_fossph_wrote_it(tmp_path, monkeypatch, run_cli):
    monkeypatch.chdir(tmp_path)
    write_case(tmp_path)
    assert run_cli("run", "case.toml", "-q")[0] == 0
    d = tmp_path / "results" / "rod"
    (d / "mine.txt").write_text("keep me")
    assert run_cli("run", "case.toml", "-q")[0] == 0  # an earlier fossph run: replaced
    assert (d / "mine.txt").read_text() == "keep me"  # only fossph's files are removed
    other = tmp_path / "results" / "other"
    other.mkdir()
    (other / "data.txt").write_text("x")
    write_case(tmp_path, ROD.replace('name = "rod"', 'name = "other"'), "other.toml")
    code, _, err = run_cli("run", "other.toml")
    assert code == 2 and "results/other exists and was not written by fossph" in one_line_error(err)
    code, _, err = run_cli("run", "case.toml", "-o", "results/rod")  # explicit -o: needs --force
    assert code == 2 and "exists and is not empty; use --force" in one_line_error(err)
    assert run_cli("run", "case.toml", "-o", "results/rod", "--force", "-q")[0] == 0
    assert (d / "mine.txt").exists()


class StopAfter(fs.Observer):
    """Raises KeyboardInterrupt at a given step (as Ctrl-C would, at a step boundary)."""

    def __init__(self, step):
        self.step = step

    def on_step(self, sim):
        if sim.steps == self.step:
            raise KeyboardInterrupt


PLATE_2D = """
name = "rod"
[domain]
type = "rectangle"
n = [9, 7]
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 0.0
[boundary.xmax]
type = "dirichlet"
value = 1.0
[boundary.ymin]
type = "flux"
value = "x*t"
[boundary.ymax]
type = "convection"
h = "1 + t"
t_inf = 2.0
[time]
end = 0.02
dt = 1e-4
integrator = "rk4"
output = [0.01]
[probes]
mid = [0.5, 0.5]
corner = [0.9, 0.1]
[output]
plots = false
probe_every = 7
"""

RESTART_CASES = {
    "1d-linear-fast-path": ROD,
    "2d-convection-rk4": PLATE_2D,
    "1d-nonlinear-auto-dt": ROD.replace("k = 1.0", "k = {theta = 1.0, beta = 1.0, gamma = 1.0}")
    .replace("n = 21", "n = 41").replace("dt = 1e-4", 'dt = "auto"'),
    "1d-bdf2": ROD.replace("dt = 1e-4", 'dt = 2e-4\nintegrator = "bdf2"'),
    "1d-crank-nicolson-adaptive": ROD.replace("dt = 1e-4", 'dt = "auto"\nintegrator = "crank-nicolson"'),
}


@pytest.mark.parametrize("name", list(RESTART_CASES))
def test_restart_after_interrupt_is_bit_identical(tmp_path, run_cli, name):
    case = CaseFile.from_text(RESTART_CASES[name], "case.toml", "rod")
    whole = cli.prepare_output(tmp_path / "whole", case.name, False)
    assert cli.run_case(case, whole, quiet=True) == 0
    parts = cli.prepare_output(tmp_path / "parts", case.name, False)
    steps = json.loads((whole / "summary.json").read_text())["steps"]
    assert cli.run_case(case, parts, quiet=True, observers=[StopAfter(steps // 3)]) == 130
    summary = json.loads((parts / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] == steps // 3
    code, out, err = run_cli("run", "--restart", parts)
    assert code == 0, err
    assert "probes at mid" in out
    a, b = read_series(whole), read_series(parts)
    assert [t for t, _ in a] == [t for t, _ in b]
    for (_, ma), (_, mb) in zip(a, b):
        assert np.array_equal(ma.point_data["temperature"], mb.point_data["temperature"])
        assert np.array_equal(ma.point_data["heat_flux"], mb.point_data["heat_flux"])
        assert np.array_equal(ma.point_data["max_temperature"], mb.point_data["max_temperature"])
    assert (whole / "probes.csv").read_text() == (parts / "probes.csv").read_text()
    final = json.loads((parts / "summary.json").read_text())
    balance = json.loads((whole / "summary.json").read_text())["energy_balance"]
    assert final["energy_balance"]["walls"] == pytest.approx(balance["walls"], rel=1e-12, abs=1e-300)
    assert final["energy_balance"]["stored_change"] == balance["stored_change"]
    assert final["status"] == "completed" and final["steps"] == steps and final["restarts"] == 1
    assert "restart 1 of case rod" in (parts / "fossph.log").read_text()
    code, out, _ = run_cli("run", "--restart", parts)  # a complete run: nothing to do
    assert code == 0 and "complete" in out


def test_sigterm_writes_a_checkpoint_and_restart_matches(tmp_path):
    # a time-dependent wall keeps the run on the reference (uncompiled) path: about 1 s of steps
    text = ROD.replace("n = 21", "n = 31").replace("end = 0.02", "end = 0.2").replace("dt = 1e-4", "dt = 2e-5")
    text = text.replace("output = [0.01]", "output = [0.05, 0.1, 0.15]")
    text = text.replace("value = 1.0", 'value = "1 - exp(-50*t)"')
    path = write_case(tmp_path, text)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "fossph", "run", str(path), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    log = out / "fossph.log"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (log.is_file() and "output t = 0:" in log.read_text()):
        time.sleep(0.01)
    time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert "checkpoint written; continue with: fossph run --restart" in stderr and "Traceback" not in stderr
    assert (out / "checkpoint.npz").is_file()
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert not [p for p in out.iterdir() if ".tmp" in p.name]
    res = fossph("run", "--restart", out, "-q")
    assert res.returncode == 0, res.stderr
    whole = cli.prepare_output(tmp_path / "whole", "rod", False)
    assert cli.run_case(CaseFile.load(path), whole, quiet=True) == 0
    final_a = read_series(whole)[-1][1].point_data["temperature"]
    final_b = read_series(out)[-1][1].point_data["temperature"]
    assert np.array_equal(final_a, final_b)
    assert (whole / "probes.csv").read_text() == (out / "probes.csv").read_text()


def test_run_3d_example_small(tmp_path, run_cli):
    code, out, err = run_cli("run", "cube-3d", "--set", "domain.n=11", "--set", "time.output=[0.02]",
                             "--set", "time.dt=1e-3", "--set", 'scheme.name="fo-ssph"', "-o", tmp_path / "cube")
    assert code == 0, err
    assert "probe centre at (0.5, 0.5, 0.5)" in out and "exact" in out
    d = tmp_path / "cube"
    assert (d / "slices_000001.png").is_file() and (d / "probes.png").is_file()
    mesh = read_series(d)[-1][1]
    assert mesh.points.shape == (1331, 3) and mesh.point_data["heat_flux"].shape == (1331, 3)
    exact = fs.exact.cube_mode(mesh.points, 0.05)
    # 0.028 of 0.23 at 11^3 particles (0.0076 at 21^3: second order)
    assert np.max(np.abs(mesh.point_data["temperature"] - exact)) < 0.035
    field = json.loads((d / "summary.json").read_text())["field_error"]
    assert field["particles"] == 729 and field["max_abs"] < 0.035


# -- other commands ----------------------------------------------------------------------------
def test_version_and_usage_errors(run_cli):
    code, out, _ = run_cli("--version")
    assert code == 0 and out.strip() == f"fossph {fs.__version__}"
    code, _, err = run_cli("run", "plate", "--bogus")
    assert code == 2 and "unrecognized arguments: --bogus" in one_line_error(err)
    code, _, err = run_cli("frobnicate")
    assert code == 2 and "invalid choice" in one_line_error(err)


def test_examples_list_print_and_copy(tmp_path, run_cli):
    code, out, _ = run_cli("examples")
    assert code == 0 and "plate" in out and "cube-3d" in out and "nonlinear-1d-hardening" in out
    code, out, _ = run_cli("examples", "linear-1d")
    assert code == 0 and 'exact = "linear-1d"' in out
    code, out, _ = run_cli("examples", "plate", tmp_path / "mine")
    assert code == 0 and (tmp_path / "mine" / "plate.toml").read_text().startswith("# Case 3 of the paper")
    code, _, err = run_cli("examples", "plate", tmp_path / "mine")
    assert code == 2 and "exists; use --force" in one_line_error(err)
    assert run_cli("examples", "plate", tmp_path / "mine", "--force")[0] == 0
    code, _, err = run_cli("examples", "plait")
    assert code == 2 and "did you mean 'plate'" in one_line_error(err)


def test_check_reports_the_cost(run_cli, tmp_path):
    code, out, err = run_cli("check", "plate", "--set", "domain.n=21")
    assert code == 0, err
    for text in ("21 x 21 = 441 particles", "neighbours  min 5, mean", "smallest 0.05", "stable explicit limit",
                 "steps       10000 to t = 1", "memory", "run time", "case OK",
                 "no growing mode (rightmost eigenvalue real part "):
        assert text in out, text
    # the printed rate is the rightmost eigenvalue of a dense eigen-solve (the odd-even mode, -1.43 1/s)
    printed = float(re.search(r"rightmost eigenvalue real part (\S+) 1/s", out).group(1))
    rightmost = dense_eigenvalues(fs.cases.plate(n=21).model)[0].real
    assert rightmost < 0 and printed == pytest.approx(rightmost, abs=0.006), (printed, rightmost)
    code, out, err = run_cli("check", "plate", "--set", "domain.n=41")  # a lattice large enough to screen
    assert code == 0, err
    assert "no growing mode (lattice screen: none grows faster than 4.61 1/s, x100 by t = 1)" in out
    code, out, err = run_cli("check", write_case(tmp_path, ROD.replace("dt = 1e-4", "dt = 0.1")))
    assert code == 1 and "exceeds the stable limit" in err and "case OK" not in out


def test_plot_redraws_from_saved_output(tmp_path, run_cli):
    """A 2D run with an animation; ``fossph plot`` redraws the contour map from the .vtu files."""
    pytest.importorskip("PIL")
    text = PLATE_2D.replace("plots = false", "plots = true\nanimation = true")
    assert run_cli("run", write_case(tmp_path, text), "-o", tmp_path / "out", "-q")[0] == 0
    d = tmp_path / "out"
    assert (d / "animation.gif").read_bytes()[:6] == b"GIF89a"
    for name in ("contours.png", "probes.png"):
        (d / name).unlink()
    code, out, _ = run_cli("plot", d)
    assert code == 0 and "contours.png" in out and (d / "contours.png").stat().st_size > 1000
    assert (d / "probes.png").is_file()
    (tmp_path / "empty").mkdir()
    code, _, err = run_cli("plot", tmp_path / "empty")
    assert code == 2 and "not a fossph run directory" in one_line_error(err)


def test_validate_is_delegated(run_cli, monkeypatch):
    import types

    seen = []
    fake = types.ModuleType("fossph.validate.cli")
    fake.main = lambda argv: seen.append(argv) or 7
    monkeypatch.setitem(sys.modules, "fossph.validate", types.ModuleType("fossph.validate"))
    monkeypatch.setitem(sys.modules, "fossph.validate.cli", fake)
    assert run_cli("validate", "--quick", "-o", "x")[0] == 7 and seen == [["--quick", "-o", "x"]]
    monkeypatch.setitem(sys.modules, "fossph.validate", None)  # as if the module were not there
    monkeypatch.delitem(sys.modules, "fossph.validate.cli")
    code, _, err = run_cli("validate", "--anything")
    assert code == 2 and err.strip() == "fossph validate is not available in this build"


# -- bad input: exit 2, one line naming the field, no traceback --------------------------------
BAD_INPUT = {
    "unknown key": (("k = 1.0", "k = 1.0\nconductivity = 2"), "material.conductivity: unknown key"),
    "did you mean": (("k = 1.0", "kk = 1.0"), "(did you mean 'k'?)"),
    "wrong type": (("n = 21", "n = [21, 3]"), "domain.n: expected one value or 1 values"),
    "missing key": (("rho = 1.0\n", ""), "material.rho: missing"),
    "zero conductivity": (("k = 1.0", "k = 0.0"), "material.k: must be positive, got 0"),
    "negative density": (("rho = 1.0", "rho = -7800"), "material.rho: must be positive, got -7800"),
    "negative heat capacity": (("cp = 1.0", "cp = -1"), "material.cp: must be positive, got -1"),
    "wall without condition": (('[boundary.xmin]\ntype = "dirichlet"\nvalue = 0.0\n', ""),
                               "boundary.xmin: this wall has no boundary condition"),
    "unknown name": (("T = 0.0", 'T = "100 + 50*sin(pi*x)*exp(-tau)"'),
                     "initial.T: name 'tau' is not allowed (did you mean 'tan'?); allowed names: x, pi, e, sin"),
    "reaching python": (("value = 1.0", 'value = "().__class__"'), "boundary.xmax.value: attribute access"),
    "output time outside": (("output = [0.01]", "output = [0.01, 0.5]"),
                            "time.output[1]: 0.5 is outside the run (0, time.end = 0.02]"),
}


@pytest.mark.parametrize("kind", list(BAD_INPUT))
def test_bad_case_exits_2_with_one_line(tmp_path, run_cli, kind):
    (old, new), expected = BAD_INPUT[kind]
    assert old in ROD
    path = write_case(tmp_path, ROD.replace(old, new, 1))
    code, out, err = run_cli("run", path, "-o", tmp_path / "out")
    line = one_line_error(err)
    assert code == 2 and expected in line, line
    assert not (tmp_path / "out").exists()  # nothing written for an invalid case


def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    path = write_case(tmp_path, ROD.replace("[boundary.xmax]", "[boundary.xmaz]"))
    res = fossph("run", path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip() == ("fossph: error: boundary.xmaz: unknown wall (did you mean 'xmax'?); "
                                  "a interval has walls xmin, xmax")


def test_output_directory_that_cannot_be_written(tmp_path, run_cli):
    path = write_case(tmp_path)
    (tmp_path / "file").write_text("not a directory")
    code, _, err = run_cli("run", path, "-o", tmp_path / "file" / "sub")
    assert code == 2 and "cannot create output directory" in one_line_error(err)
    code, _, err = run_cli("run", path, "-o", tmp_path / "file")
    assert code == 2 and "exists and is not a directory" in one_line_error(err)


def test_missing_case_and_restart_errors(tmp_path, run_cli):
    code, _, err = run_cli("run", tmp_path / "nope.toml")
    assert code == 2 and "does not exist" in one_line_error(err)
    code, _, err = run_cli("run", "--restart", tmp_path)
    assert code == 2 and "no case.toml there" in one_line_error(err)
    path = write_case(tmp_path)
    out = tmp_path / "out"
    assert run_cli("run", path, "-o", out, "-q")[0] == 0
    code, _, err = run_cli("run", write_case(tmp_path, ROD.replace("n = 21", "n = 11"), "other.toml"),
                           "--restart", out)
    assert code == 2 and "other.toml is not the case of that run" in one_line_error(err)
    code, _, err = run_cli("run", "--restart", out, "--set", "time.end=1")
    assert code == 2 and "--set / --unset cannot be used with --restart" in one_line_error(err)
    (out / "case.toml").write_text((out / "case.toml").read_text().replace("end = 0.02", "end = 0.03"))
    code, _, err = run_cli("run", "--restart", out)
    assert code == 2 and "case.toml changed after the checkpoint" in one_line_error(err)
    (out / "checkpoint.npz").unlink()
    code, _, err = run_cli("run", "--restart", out)
    assert code == 2 and "no checkpoint.npz" in one_line_error(err)


def test_numerical_failure_exits_1(tmp_path, run_cli):
    text = ROD.replace("k = 1.0", 'k = "2 - T"').replace("[time]", "[source]\nG = 400.0\n[time]")
    text = text.replace("end = 0.02", "end = 0.5").replace("dt = 1e-4", 'dt = "auto"')
    code, _, err = run_cli("run", write_case(tmp_path, text), "-o", tmp_path / "out")
    assert code == 1 and err.startswith("fossph: numerical failure: ") and len(err.strip().splitlines()) == 1
    assert "k(T) <= 0" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed" and "k(T) <= 0" in summary["message"]
    code, _, err = run_cli("run", write_case(tmp_path, ROD.replace("dt = 1e-4", "dt = 0.1")), "-o",
                           tmp_path / "out2")
    assert code == 1 and "time.dt: dt = 0.1 exceeds the stable limit" in err


def test_field_error_of_a_large_run_uses_an_even_subset(run_cli, tmp_path, monkeypatch):
    import json

    from fossph.app import session

    monkeypatch.setattr(session, "MAX_ERROR_POINTS", 100)
    out = tmp_path / "o"
    code, text, err = run_cli("run", "plate", "--set", "domain.n=21", "--set", "time.end=0.01",
                              "--set", "time.output=[0.01]", "--set", "output.plots=false", "-o", out, "-q")
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    field = summary["field_error"][-1] if isinstance(summary.get("field_error"), list) else summary["field_error"]
    assert field["subset_of"] == 19 * 19 and 50 <= field["particles"] <= 100


# -- --set / --unset as README shows them ------------------------------------------------------
def test_set_end_drops_later_outputs_with_a_note(tmp_path, run_cli):
    out = tmp_path / "out"
    code, text, err = run_cli("run", "linear-1d", "-o", out, "--set", "time.end=0.2", "--set", "output.plots=false")
    assert code == 0, err
    assert "fossph: note: time.output: " in err and "beyond time.end = 0.2 dropped" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["output_times"][-1] == 0.2 and all(t <= 0.2 for t in summary["output_times"])
    assert "note: time.output" in (out / "fossph.log").read_text()
    stored = CaseFile.from_text((out / "case.toml").read_text(), str(out / "case.toml"))  # restartable as stored
    assert stored.times == tuple(summary["output_times"])
    # an explicit list that is outside the run is still an error
    code, _, err = run_cli("check", "linear-1d", "--set", "time.end=0.2", "--set", "time.output=[0.1, 0.5]")
    assert code == 2 and "time.output[1]: 0.5 is outside the run" in one_line_error(err)


def test_unset_removes_a_key(run_cli):
    assert CaseFile.load("linear-1d").exact is not None
    case = CaseFile.load("linear-1d", ["~exact"])
    assert case.exact is None and "exact" not in case.data and "--unset exact" in case.text
    code, out, err = run_cli("check", "linear-1d", "--unset", "exact")
    assert code == 0, err
    assert "exact" not in out.split("outputs", 1)[1]
    code, _, err = run_cli("check", "linear-1d", "--unset", "time.nothing")
    assert code == 2 and "--unset time.nothing: the case has no such key" in one_line_error(err)


def test_set_spacing_replaces_n_and_back():
    case = CaseFile.load("linear-1d", ["domain.spacing=0.025"])
    assert case.n == [41] and "n" not in case.data["domain"]
    case = CaseFile.load(case.text and "linear-1d", ["domain.spacing=0.025", "domain.n=11"])
    assert case.n == [11] and "spacing" not in case.data["domain"]


def test_exact_that_no_longer_fits_lapses_with_a_note(run_cli):
    case = CaseFile.load("plate", ["domain.upper=2", "domain.n=21"])
    assert case.exact is None and any(n.startswith("exact: no longer fits") for n in case.notes)
    assert "exact" not in case.data
    code, out, err = run_cli("check", "plate", "--set", "domain.upper=2", "--set", "domain.n=21")
    assert code == 0 and "fossph: note: exact: no longer fits the edited case" in err
    # an edit of the exact solution itself is checked as given
    with pytest.raises(fs.InputError, match="exact.t_top"):
        CaseFile.load("plate", ["domain.upper=2", "exact.t_top=\"hot\""])
