"""Radiation walls on the MPI distributed model equal the serial run, and a field below absolute
zero at a radiating wall is refused on every rank in one line (under mpiexec; skipped where mpi4py
or mpiexec is missing, as the other MPI tests)."""

from __future__ import annotations

import json
import sys

from helpers import MPI_SCRIPTS, launch


def test_radiation_walls_parallel_equal_serial(tmp_path):
    out = tmp_path / "report.json"
    proc = launch(2, [sys.executable, "radiation_walls.py", str(out)], cwd=MPI_SCRIPTS)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["ranks"] == 2 and set(report["cases"]) == {"fo-ssph", "positive"}
    for name, case in report["cases"].items():
        assert case["max_rel_diff"] <= 1e-12, (name, case)
        assert case["steps"][0] == case["steps"][1], name
        assert case["moved"] > 1.0, name  # the walls changed the field
    refusals = report["refusals"]
    assert len(refusals) == 2 and all(m is not None and "\n" not in m for m in refusals), refusals
    assert all("wall 'xmax', particle" in m and "T = -300 C is below absolute zero" in m for m in refusals), refusals
