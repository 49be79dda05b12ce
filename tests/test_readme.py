"""README's Python snippets run as written (in a scratch directory), and its opening commands are the
ones CI runs."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from fossph.app.examples import examples_dir

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_opening_commands_are_the_main_job_and_the_ci_test_command():
    first = _blocks("bash")[0].strip().splitlines()
    assert len(first) == 2
    assert first[0].split("#")[0].strip().endswith("fossph run plate")
    test_command = first[1].split("&&")[-1].split("#")[0].strip()
    assert test_command == "python -m pytest"
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1].strip() == test_command


def test_python_api_snippets_run_as_written(tmp_path, monkeypatch):
    """The serial API snippets, in order, in one namespace (the later ones reuse ``p``); the geometry
    snippet reads a user's ``part.stl`` and ``part.msh``, which the test writes first (a closed box, the
    block of the gmsh-block-3d example)."""
    blocks = [b for b in _blocks("python") if "fossph.parallel" not in b]
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)
    geometry = any("shapes" in b for b in blocks)
    if geometry:
        pytest.importorskip("shapely")
        trimesh = pytest.importorskip("trimesh")
        trimesh.creation.box(extents=(0.1, 0.08, 0.06)).export(tmp_path / "part.stl")
        pytest.importorskip("meshio")
        shutil.copy(examples_dir() / "gmsh-block-3d.msh", tmp_path / "part.msh")  # a user's mesh: a block
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    result = namespace["result"]
    centre = result.probe([[0.5, 0.5]])[:, 0]
    import fossph as fs

    exact = np.array([fs.exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in (0.05, 0.1, 0.5, 1.0)])
    assert np.abs(centre - exact).max() <= 0.07  # the README's own claim for the plate
    if geometry:
        assert namespace["part"].dim == 3 and namespace["p"].n > 1000
        assert namespace["pm"].dim == 3 and set(namespace["pm"].walls) == set(namespace["mesh"].wall_names)
        assert (tmp_path / "plate.vtu").is_file()
