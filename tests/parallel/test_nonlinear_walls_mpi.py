"""A wall condition nonlinear in T on the MPI distributed model equals the serial run (under mpiexec;
skipped where mpi4py or mpiexec is missing, as the other MPI tests)."""

from __future__ import annotations

import json
import sys

import pytest
from helpers import MPI_SCRIPTS, launch


@pytest.mark.parametrize("ranks", [2, 3])
def test_nonlinear_wall_parallel_equals_serial(ranks, tmp_path):
    out = tmp_path / "report.json"
    proc = launch(ranks, [sys.executable, "nonlinear_walls.py", str(out)], cwd=MPI_SCRIPTS)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["ranks"] == ranks and set(report["cases"]) == {"fo-ssph", "positive"}
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-12, (name, case)
        assert case["steps"][0] == case["steps"][1], name
        assert case["why"] is not None, name  # no pre-composed operator: the generic (exchange) rate
        assert case["moved"] > 1e-2, name  # the walls changed the field
