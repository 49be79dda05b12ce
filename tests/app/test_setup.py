"""Set-up said out loud (issue 13, item 4): the phases that take time are named while they run,
logged, included in ``check``'s estimate; the growing-mode check can be skipped with its risk said."""

from __future__ import annotations

import io
import json
import time

from test_cli import run_cli, write_case  # noqa: F401

from fossph.app.observers import SetupPhases


def test_a_slow_phase_is_named_while_it_runs_and_timed():
    stream, logged = io.StringIO(), []
    phases = SetupPhases(stream, after=0.05, log=logged.append)
    with phases("neighbours and operators"):
        time.sleep(0.3)
        assert stream.getvalue() == "fossph: neighbours and operators ...\n"  # said during the wait
    with phases("particles"):
        pass  # quick phases are not printed
    lines = stream.getvalue().splitlines()
    assert lines[1].startswith("fossph: neighbours and operators: 0.3 s") and len(lines) == 2
    assert set(phases.times) == {"neighbours and operators", "particles"} and phases.times["particles"] < 0.05
    assert logged[0].startswith("set-up: neighbours and operators 0.3")


def test_run_logs_its_phases_and_check_counts_them(tmp_path, run_cli):
    path = write_case(tmp_path)
    code, _, err = run_cli("run", path, "-o", tmp_path / "out", "-q")
    assert code == 0, err
    log = (tmp_path / "out" / "fossph.log").read_text()
    for phase in ("particles", "neighbours and operators", "stable time step", "growing-mode check"):
        assert f"set-up: {phase}" in log
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["run_info"]["setup_s"] > 0
    code, out, err = run_cli("check", path)
    assert code == 0, err
    row = next(line for line in out.splitlines() if line.strip().startswith("run time"))
    assert "s set-up: particles" in row and "growing-mode check" in row


def test_skip_mode_check_states_the_risk(tmp_path, run_cli):
    path = write_case(tmp_path)
    code, out, err = run_cli("check", path, "--skip-mode-check")
    assert code == 0 and "not checked (--skip-mode-check): a growing mode" in out
    code, _, err = run_cli("run", path, "-o", tmp_path / "out", "--skip-mode-check")
    assert code == 0 and "fossph: note: growing-mode check skipped: a growing mode" in err
    assert "growing-mode check skipped" in (tmp_path / "out" / "fossph.log").read_text()
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["run_info"]["mode_check"] == "skipped" and "growth_rate" not in summary["run_info"]
