"""Plots of a run (issue 13, item 2): exact and reference values on probes.png with markers at the
output times, the exact steady profile, unit labels, one legend entry per line style, 1D profiles
without VTK output."""

from __future__ import annotations

import pytest
from test_cli import ROD, write_case

from fossph import cli

pytest.importorskip("matplotlib")
pytest.importorskip("meshio")


@pytest.fixture
def figures(monkeypatch):
    """The matplotlib figures the plots save, by file name."""
    from fossph.io import plots

    seen = {}
    real = plots._save

    def save(fig, path):
        from pathlib import Path

        seen[Path(path).name] = fig
        return real(fig, path)

    monkeypatch.setattr(plots, "_save", save)
    return seen


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_probe_plot_shows_exact_reference_and_output_markers(tmp_path, figures):
    out = tmp_path / "out"
    assert cli.main(["run", "plate", "--set", "domain.n=21", "--set", "time.end=0.1", "--set",
                     "time.output=[0.01, 0.05, 0.1]", "-o", str(out), "-q"]) == 0
    ax = figures["probes.png"].axes[0]
    assert _legend(ax) == ["centre", "fossph at output times", "exact", "paper"]
    assert ax.get_xlabel() == "time t [s]" and ax.get_ylabel() == "temperature T [C]"
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--" and len(ln.get_xdata())]
    assert dashed and len(dashed[0].get_xdata()) > 50  # the exact history, densely
    contours = figures["contours.png"]
    assert any(a.get_ylabel() == "temperature T [C]" for a in contours.axes)  # the colour bar names it
    assert all(a.get_visible() for a in contours.axes if a.get_title())  # no empty panels shown


def test_steady_exact_profile_and_profiles_without_vtk(tmp_path, figures):
    out = tmp_path / "out"
    assert cli.main(["run", "nonlinear-1d-hardening", "--set", "domain.n=21", "-o", str(out), "-q"]) == 0
    assert "steady state (exact)" in _legend(figures["profiles.png"].axes[0])
    text = ROD.replace("plots = false", "plots = true\nvtk = false").replace("n = 21", "n = 11")
    out2 = tmp_path / "novtk"
    assert cli.main(["run", str(write_case(tmp_path, text)), "-o", str(out2), "-q"]) == 0
    assert (out2 / "profiles.png").is_file() and not (out2 / "fields.pvd").exists()
    (out2 / "profiles.png").unlink()
    assert cli.main(["plot", str(out2)]) == 0 and (out2 / "profiles.png").is_file()
    labels = _legend(figures["profiles.png"].axes[0])
    assert labels == ["t = 0.01", "t = 0.02"]  # as drawn from VTK files


def test_exact_drawn_once_in_the_profile_legend(tmp_path, figures):
    assert cli.main(["run", "linear-1d", "--set", "time.end=0.1", "-o", str(tmp_path / "o"), "-q"]) == 0
    labels = _legend(figures["profiles.png"].axes[0])
    assert labels.count("exact") == 1 and labels[-1] == "exact"


def test_units_table_is_checked(tmp_path, run_cli=None):
    import fossph as fs
    from fossph.app.case import CaseFile

    with pytest.raises(fs.InputError, match="units.mass: unknown key"):
        CaseFile.from_text(ROD + '\n[units]\nmass = "kg"\n')
    with pytest.raises(fs.InputError, match="units.length: contains the control character"):
        CaseFile.from_text(ROD + '\n[units]\nlength = "m\\u001b"\n')
    assert CaseFile.from_text(ROD + '\n[units]\nlength = "mm"\n').units == {"length": "mm"}
