"""docs/extending.md, "Adding a wall condition", runs as written: its files are written to a
scratch directory, its Python block runs there as a script, and its ``$`` commands run there
(``fossph`` as ``python -m fossph``, PYTHONPATH inherited); the run's probe meets the closed form."""

from __future__ import annotations

import csv
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
FILE_RE = re.compile(r"#\s*([\w.-]+\.(?:py|toml))\s*$")


def section(title: str) -> str:
    """The text of the ``## title`` section (up to the next ``## `` heading)."""
    start = DOC.index(f"\n## {title}\n")
    end = DOC.find("\n## ", start + 1)
    return DOC[start:] if end < 0 else DOC[start:end]


def blocks(text: str) -> list[tuple[str, str]]:
    """``(language, code)`` of each fenced block, in order."""
    return re.findall(r"```(\w+)\n(.*?)```", text, flags=re.S)


def parts(code: list[tuple[str, str]]) -> tuple[dict[str, str], list[str], list[str]]:
    """The files (a block whose first line is a comment naming one), the Python scripts and the
    ``$`` commands of a section's blocks."""
    files, scripts, commands = {}, [], []
    for lang, text in code:
        match = FILE_RE.fullmatch(text.splitlines()[0].strip())
        if match:
            files[match.group(1)] = text
        elif lang == "python":
            scripts.append(text)
        else:
            commands += [line[2:] for line in text.splitlines() if line.startswith("$ ")]
    return files, scripts, commands


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "src"), env.get("PYTHONPATH", "")) if p)
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_adding_a_wall_condition_runs_as_written(tmp_path):
    code = blocks(section("Adding a wall condition"))
    assert [lang for lang, _ in code] == ["python", "python", "toml", "console"]
    files, scripts, commands = parts(code)
    assert set(files) == {"htc_wall.py", "rod-htc.toml"}
    assert "fossph" not in files["htc_wall.py"].split("from fossph.boundary import")[0]  # a user's module
    assert "VariableConvection" not in files["htc_wall.py"]  # not the built-in condition
    for name, text in files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    # the Python use: a script in the directory of the user's module
    (script,) = scripts
    (tmp_path / "use_htc.py").write_text(script, encoding="utf-8")
    out = run([sys.executable, "use_htc.py"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert "closed form 2.358898943541" in out.stdout
    # the case file through the CLI
    assert [c.split()[:2] for c in commands] == [["fossph", "check"], ["fossph", "run"]]
    for command in commands:
        args = shlex.split(command)
        out = run([sys.executable, "-m", "fossph", *args[1:]], tmp_path)
        assert out.returncode == 0, (command, out.stdout, out.stderr)
    with open(tmp_path / "rod-htc" / "probes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    k, T0, h0, h1, t_inf = 1.5, 1.0, 2.0, 0.5, 3.0
    a, b, c = h1, h0 - h1 * t_inf + k, -(h0 * t_inf + k * T0)
    Tw = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert float(rows[-1]["time"]) == 12.0 and abs(float(rows[-1]["wall"]) - Tw) < 1e-9
    assert f"{Tw:.12f}" in section("Adding a wall condition")  # the number the text quotes
    # the misspelt key the text shows is refused by fossph check as quoted
    bad = tmp_path / "rod-htc.toml"
    bad.write_text(files["rod-htc.toml"].replace("h0 = 2.0", "h_0 = 2.0"), encoding="utf-8")
    out = run([sys.executable, "-m", "fossph", "check", "rod-htc.toml"], tmp_path)
    assert out.returncode == 2
    quoted = re.search(r"`(boundary\.xmax\.h_0: [^`]*)`", section("Adding a wall condition")).group(1)
    assert quoted in out.stderr + out.stdout, out.stderr
