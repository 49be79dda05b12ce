"""docs/extending.md, "Adding a scheme", runs as written: the user's module and case file are written
to a scratch directory, the Python block runs there as a script (second order against the exact
field), and the ``$`` commands run there (``fossph`` as ``python -m fossph``); the run's centre probe
meets the exact value and a flux wall is refused as the text says."""

from __future__ import annotations

import csv
import shlex
import sys

import numpy as np
from test_extending_conditions import blocks, parts, run, section

TITLE = "Adding a scheme"


def test_adding_a_scheme_runs_as_written(tmp_path):
    code = blocks(section(TITLE))
    assert [lang for lang, _ in code] == ["python", "python", "toml", "console"]
    files, scripts, commands = parts(code)
    assert set(files) == {"five_point.py", "square-five-point.toml"}
    for name, text in files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    (script,) = scripts
    (tmp_path / "use_five_point.py").write_text(script, encoding="utf-8")
    out = run([sys.executable, "use_five_point.py"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert "order 2.0" in out.stdout or "order 1.9" in out.stdout, out.stdout  # measured 2.01
    assert [c.split()[:2] for c in commands] == [["fossph", "check"], ["fossph", "run"]]
    outputs = []
    for command in commands:
        out = run([sys.executable, "-m", "fossph", *shlex.split(command)[1:]], tmp_path)
        assert out.returncode == 0, (command, out.stdout, out.stderr)
        outputs.append(out.stdout)
    assert "five-point: 1521 rows at spacing 0.025" in outputs[0]  # the line the text quotes
    with open(tmp_path / "square-five-point" / "probes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    exact = np.exp(-2 * np.pi**2 * 0.05)
    assert f"{exact:.5f}" in section(TITLE)
    assert float(rows[-1]["time"]) == 0.05 and abs(float(rows[-1]["centre"]) - exact) < 1e-3  # measured 1.9e-4
    # a flux wall is refused in one line, as quoted
    case = files["square-five-point.toml"]
    at = case.index("[boundary.ymax]")
    (tmp_path / "flux.toml").write_text(case[:at] + case[at:].replace('"dirichlet"', '"flux"', 1), encoding="utf-8")
    out = run([sys.executable, "-m", "fossph", "check", "flux.toml"], tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1].startswith(
        "fossph: error: boundary.ymax: scheme 'five-point' supports Dirichlet walls only; wall 'ymax' is flux (")
