"""Bad input and faults (issue 13, items 8-15): one line naming the field or file, exit 2 (1 for a
numerical failure), never a traceback, a hang or an out-of-memory kill."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_cli import ENV, ROD, StopAfter, one_line_error, run_cli, write_case  # noqa: F401

from fossph import cli
from fossph.io.atomic import DirectoryLock
from fossph.io.checkpoint import load_checkpoint, save_checkpoint
from fossph.io.vtk import read_pvd

POLYGON = """
name = "poly"
[domain]
type = "polygon"
vertices = [[0, 0], [1, 0], [1, 1], [0, 1]]
spacing = SPACING
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 0.0
[boundary.outer]
type = "dirichlet"
value = 0.0
[time]
end = 0.01
"""


def error_of(run_cli, *args) -> str:
    code, out, err = run_cli(*args)
    assert code == 2, (code, out, err)
    return one_line_error(err)


# -- 8: nesting --------------------------------------------------------------------------------
def test_deeply_nested_toml_is_one_line(tmp_path, run_cli):
    deep = write_case(tmp_path, ROD + "x = " + "[" * 5000 + "]" * 5000 + "\n", "deep.toml")
    assert "nested more than 16 levels deep" in error_of(run_cli, "check", deep)
    tables = write_case(tmp_path, ROD + "y = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "tables.toml")
    assert "nested more than 16 levels deep" in error_of(run_cli, "run", tables, "-o", tmp_path / "o")
    # nesting the parser survives is named where it happens
    mid = write_case(tmp_path, ROD.replace("mid = [0.5]", "mid = " + "[" * 30 + "0.5" + "]" * 30), "mid.toml")
    assert error_of(run_cli, "check", mid).startswith("fossph: error: probes.mid")


# -- 9: size bombs -----------------------------------------------------------------------------
@pytest.mark.parametrize("case, sets, field", [
    ("plate", ["domain.n=7000"], "domain.n: about 4.9e+07 particles"),
    ("cube-3d", ["domain.n=360"], "domain.n: about 4.67e+07 particles"),
    ("plate", ["domain.n=1001", "particles.kernel=\"quintic\"", "particles.smoothing=5"],
     "particles.smoothing: about 1e+06 particles"),
])
def test_size_bombs_are_refused_from_the_estimate(run_cli, monkeypatch, case, sets, field):
    monkeypatch.setenv("FOSSPH_MEMORY_LIMIT", "2G")
    args = [a for s in sets for a in ("--set", s)]
    for command in ("check", "run"):
        t0 = time.perf_counter()
        line = error_of(run_cli, command, case, *args, "-o" if command == "run" else "--set",
                        "/nonexistent/out" if command == "run" else "output.plots=false")
        assert time.perf_counter() - t0 < 10
        assert field in line and "GiB (estimate)" in line and "of the 2 GiB of memory available" in line


def test_absurd_smoothing_is_refused(run_cli):
    assert "particles.smoothing: must be at most 5" in error_of(run_cli, "check", "plate", "--set",
                                                                "particles.smoothing=1e6")


def test_check_answers_large_cases_from_the_estimate(run_cli, monkeypatch):
    import fossph.app.budget as budget

    monkeypatch.setattr(budget, "available_memory", lambda: 1e12)  # as on a large machine
    t0 = time.perf_counter()
    code, out, err = run_cli("check", "plate", "--set", "domain.n=4001")
    assert code == 0, err
    assert time.perf_counter() - t0 < 10
    assert "about 1.6e+07 particles" in out and "not assembled" in out


def test_polygon_size_bomb(tmp_path, run_cli, monkeypatch):
    pytest.importorskip("shapely")
    monkeypatch.setenv("FOSSPH_MEMORY_LIMIT", "4G")
    path = write_case(tmp_path, POLYGON.replace("SPACING", "2.5e-4"))
    t0 = time.perf_counter()
    line = error_of(run_cli, "check", path)
    assert time.perf_counter() - t0 < 10
    assert "domain.spacing: about 1.6e+07 particles" in line


# -- 10: spacing expression reaching zero ------------------------------------------------------
@pytest.mark.parametrize("spacing", ['"0.05*(x - 0.5)"', '"0.05/(x - 0.5)"', '"0.1*sin(2*pi*y)"'])
def test_spacing_expression_not_positive_inside_a_polygon(tmp_path, run_cli, spacing):
    pytest.importorskip("shapely")
    path = write_case(tmp_path, POLYGON.replace("SPACING", spacing))
    line = error_of(run_cli, "check", path)
    assert "domain.spacing: must be positive inside the domain" in line and " at (" in line


# -- 11: step counts ---------------------------------------------------------------------------
def test_absurd_step_count_is_refused(tmp_path, run_cli):
    path = write_case(tmp_path, ROD.replace("dt = 1e-4", "dt = 1e-300"))
    line = error_of(run_cli, "run", path, "-o", tmp_path / "o")
    assert "time.dt: dt = 1e-300 needs 2e+298 steps" in line


def test_absurd_step_count_in_the_api():
    import fossph as fs

    model = fs.HeatModel(fs.interval(11), fs.Material(1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                         scheme="fo-ssph")
    sim = fs.Simulation(model, 0.0, dt=1e-3)
    sim.dt = 1e-200
    with pytest.raises(fs.InputError, match="needs 1e\\+199 steps"):
        sim.run([0.1])


# -- 12: tampered checkpoints ------------------------------------------------------------------
def _interrupted(tmp_path, capsys, text=ROD) -> Path:
    case = cli.CaseFile.from_text(text, "case.toml", "rod")
    out = cli.prepare_output(tmp_path / "run", case.name, False)
    assert cli.run_case(case, out, quiet=True, observers=[StopAfter(50)]) == 130
    capsys.readouterr()
    return out


TAMPER = {
    "T of the wrong shape": (lambda s: s.update(T=s["T"][:-1]), "checkpoint has 20 particles"),
    "T a 2D array": (lambda s: s.update(T=np.zeros((21, 2))), "entry 'T': expected shape (21,)"),
    "T of strings": (lambda s: s.update(T=np.array(["a"] * 21)), "entry 'T': expected numbers"),
    "T with NaN": (lambda s: s.update(T=np.full(21, np.nan)), "entry 'T': holds non-finite values"),
    "missing steps": (lambda s: s.pop("steps"), "entry 'steps' is missing"),
    "segment too short": (lambda s: s.update(segment=np.zeros(3)), "entry 'segment': expected shape (4,)"),
    "dt a string": (lambda s: s.update(dt="fast"), "entry 'dt': expected numbers"),
    "negative dt": (lambda s: s.update(dt=-1.0), "entry 'dt': must be positive"),
    "steps fractional": (lambda s: s.update(steps=2.5), "entry 'steps': expected an integer"),
    "meta restarts a string": (lambda s: s["meta"].update(restarts="x"), "entry meta.restarts must be an integer"),
    "meta last_output a string": (lambda s: s["meta"].update(last_output="x"), "entry meta.last_output"),
}


@pytest.mark.parametrize("kind", list(TAMPER))
def test_tampered_checkpoint_is_refused_naming_the_entry(tmp_path, run_cli, capsys, kind):
    out = _interrupted(tmp_path, capsys)
    state = load_checkpoint(out / "checkpoint.npz")
    tamper, expected = TAMPER[kind]
    tamper(state)
    meta = state.pop("meta")
    save_checkpoint(out / "checkpoint.npz", meta=meta, **state)
    line = error_of(run_cli, "run", "--restart", out)
    assert expected in line and "checkpoint" in line, line
    assert json.loads((out / "summary.json").read_text())["status"] in ("failed", "interrupted")


# -- 13: one directory, one run ----------------------------------------------------------------
def test_output_directory_is_locked_while_a_run_writes_it(tmp_path, run_cli):
    path = write_case(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    with DirectoryLock() as other:
        other.acquire(out)
        line = error_of(run_cli, "run", path, "-o", out, "--force")
        assert f"output directory {out} is in use by another fossph run (pid {os.getpid()})" in line
        assert [p.name for p in out.iterdir()] == [".fossph.lock"]  # nothing was touched
    code, _, err = run_cli("run", path, "-o", out, "--force", "-q")  # released: it runs
    assert code == 0, err
    code, _, err = run_cli("run", path, "-o", out, "--force", "-q")  # and our own run released it too
    assert code == 0, err
    assert ".fossph.lock" not in json.loads((out / "summary.json").read_text())["files"]


def test_lock_is_released_when_the_holder_is_killed(tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    code = ("import sys, time; from fossph.io.atomic import DirectoryLock; "
            f"l = DirectoryLock(); l.acquire({str(out)!r}); print('locked', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    path = write_case(tmp_path)
    assert f"(pid {proc.pid})" in error_of(run_cli, "run", path, "-o", out, "--force", "-q")
    proc.kill()
    proc.wait()
    code, _, err = run_cli("run", path, "-o", out, "--force", "-q")
    assert code == 0, err


# -- 14: interrupted writes, a full disk, two signals -----------------------------------------
def test_stale_temporaries_are_removed_on_restart(tmp_path, run_cli, capsys):
    out = _interrupted(tmp_path, capsys)
    for name in (".probes.tmpab12cd.csv", ".checkpoint.tmpzz99.npz", ".fields_000001.tmpq1.vtu"):
        (out / name).write_bytes(b"partial")
    (out / "mine.tmp.txt").write_text("not ours")
    code, _, err = run_cli("run", "--restart", out)
    assert code == 0, err
    assert "removed 3 temporary file(s)" in err
    assert not list(out.glob(".*.tmp*")) and (out / "mine.tmp.txt").is_file()


def test_disk_full_names_the_file_and_the_summary_says_failed(tmp_path, run_cli, monkeypatch):
    import fossph.io.tables as tables

    if not os.path.isdir("/proc/self/fd"):
        pytest.skip("needs /proc")
    real = os.write
    rows = {"probes": 0}

    class FullDisk:  # os, but a write to probes.csv fails after a few rows (ENOSPC)
        def __getattr__(self, name):
            return getattr(os, name)

        @staticmethod
        def write(fd, data):
            if os.readlink(f"/proc/self/fd/{fd}").endswith("probes.csv"):
                rows["probes"] += 1
                if rows["probes"] > 5:
                    raise OSError(errno.ENOSPC, "No space left on device")
            return real(fd, data)

    monkeypatch.setattr(tables, "os", FullDisk())
    path = write_case(tmp_path, ROD.replace("[output]", "[output]\nprobe_every = 10"))
    line = error_of(run_cli, "run", path, "-o", tmp_path / "out")
    assert f"cannot write {tmp_path / 'out' / 'probes.csv'}: No space left on device" in line
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed" and "No space left" in summary["message"]


def _slow_rod(tmp_path) -> Path:
    # a time-dependent wall keeps the run on the reference (uncompiled) path: seconds of steps
    text = ROD.replace("n = 21", "n = 31").replace("end = 0.02", "end = 0.2").replace("dt = 1e-4", "dt = 2e-5")
    text = text.replace("output = [0.01]", "output = [0.05, 0.1, 0.15]").replace("value = 1.0", 'value = "1 - exp(-50*t)"')
    return write_case(tmp_path, text)


def test_two_quick_interrupts_still_write_the_checkpoint(tmp_path):
    path = _slow_rod(tmp_path)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "fossph", "run", str(path), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    log = out / "fossph.log"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (log.is_file() and "output t = 0:" in log.read_text()):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "checkpoint written" in stderr and "Traceback" not in stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert load_checkpoint(out / "checkpoint.npz")["meta"]["status"] == "interrupted"


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_set_up_exits_with_its_code_and_summary_interrupted(tmp_path, run_cli, monkeypatch, sig, code):
    real = cli.CaseFile.particles

    def slow_particles(self):
        os.kill(os.getpid(), sig)  # arrives while the set-up is under way
        time.sleep(5)  # interrupted at once, not after this
        return real(self)

    monkeypatch.setattr(cli.CaseFile, "particles", slow_particles)
    t0 = time.perf_counter()
    got, _, err = run_cli("run", write_case(tmp_path), "-o", tmp_path / "out")
    assert got == code and time.perf_counter() - t0 < 4
    assert err.strip().splitlines()[-1].startswith("fossph: interrupted") and "set-up" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "set-up" in summary["message"]


def test_sigterm_during_set_up_in_a_subprocess(tmp_path):
    path = write_case(tmp_path, ROD.replace("n = 21", "n = 41"))
    env = {**ENV, "FOSSPH_TEST_SETUP_DELAY": "30"}
    proc = subprocess.Popen([sys.executable, "-c", (
        "import os, sys, time; import fossph.app.case as c; real = c.CaseFile.particles\n"
        "def slow(self):\n    print('set-up', flush=True); time.sleep(30); return real(self)\n"
        "c.CaseFile.particles = slow\nfrom fossph.cli import main\nsys.exit(main(sys.argv[1:]))"),
        "run", str(path), "-o", str(tmp_path / "out")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env)
    assert proc.stdout.readline().strip() == "set-up"
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 143 and "Traceback" not in stderr, stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "interrupted"


# -- 15: text, encodings, odd paths, garbage files ---------------------------------------------
@pytest.mark.parametrize("text, where", [('"bad\\u001b[2Jclear"', "U+001B"), ('"two\\nlines"', "U+000A"),
                                         ('"bell\\u0007"', "U+0007")])
def test_control_characters_in_description_are_refused(tmp_path, run_cli, text, where):
    path = write_case(tmp_path, f"description = {text}\n" + ROD)
    line = error_of(run_cli, "check", path)
    assert line.startswith("fossph: error: description: contains the control character " + where)
    assert "\x1b" not in line and "\x07" not in line


def test_control_characters_in_name_are_refused_escaped(tmp_path, run_cli):
    path = write_case(tmp_path, ROD.replace('name = "rod"', 'name = "rod\\u001b[31m"'))
    line = error_of(run_cli, "check", path)
    assert line.startswith("fossph: error: name: ") and "\x1b" not in line and "\\x1b" in line


def test_utf8_byte_order_mark_is_accepted(tmp_path, run_cli):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + ROD.encode())
    code, out, err = run_cli("run", path, "-o", tmp_path / "out", "-q")
    assert code == 0, err


def test_directory_and_symlink_loop_as_case_file(tmp_path, run_cli):
    (tmp_path / "d.toml").mkdir()
    assert "d.toml is a directory" in error_of(run_cli, "run", tmp_path / "d.toml")
    os.symlink(tmp_path / "a.toml", tmp_path / "b.toml")
    os.symlink(tmp_path / "b.toml", tmp_path / "a.toml")
    assert "a.toml is a symlink loop" in error_of(run_cli, "check", tmp_path / "a.toml")
    os.symlink(tmp_path / "nowhere.toml", tmp_path / "c.toml")
    assert "c.toml is a dangling symlink" in error_of(run_cli, "check", tmp_path / "c.toml")


@pytest.mark.parametrize("content", [np.random.default_rng(3).bytes(3000), b"solid x\n facet \xff\xfe normal\nendsolid\n"],
                         ids=["random-bytes", "bad-ascii"])
def test_garbage_stl_is_one_line(tmp_path, run_cli, content):
    pytest.importorskip("trimesh")
    (tmp_path / "part.stl").write_bytes(b"\xfa" + content)
    text = POLYGON.replace('type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1], [0, 1]]',
                           'type = "surface"\nfile = "part.stl"').replace("SPACING", "0.1")
    text = text.replace("[boundary.outer]", "[boundary.surface]")
    line = error_of(run_cli, "check", write_case(tmp_path, text))
    assert "part.stl" in line and "charset_normalizer" not in line


def test_an_unexpected_error_is_one_line_not_a_traceback(run_cli, monkeypatch):
    def boom(*args, **kwargs):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli.CaseFile, "load", classmethod(boom))
    code, _, err = run_cli("check", "plate")
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert err.startswith("fossph: internal error (a bug") and "ZeroDivisionError" in err
    monkeypatch.setenv("FOSSPH_TRACEBACK", "1")
    with pytest.raises(ZeroDivisionError):
        cli.main(["check", "plate"])


def test_out_of_memory_is_one_line(run_cli, monkeypatch):
    def oom(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(cli.CaseFile, "load", classmethod(oom))
    code, _, err = run_cli("check", "plate")
    assert code == 2 and err.startswith("fossph: error: out of memory") and len(err.strip().splitlines()) == 1


# -- issue 21, item 9: faults seen from outside ------------------------------------------------
def _listing(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


@pytest.mark.parametrize("output", ["", "  "])
def test_blank_output_directory_is_refused_leaving_nothing(tmp_path, run_cli, monkeypatch, output):
    path = write_case(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    line = error_of(run_cli, "run", path, "-o", output)
    assert line.startswith("fossph: error: -o '") and "': the output directory is blank" in line
    assert _listing(work) == []  # no .fossph.lock, no directory named "  "
    (work / "notes.txt").write_text("mine")
    error_of(run_cli, "run", path, "-o", output, "--force")
    assert _listing(work) == ["notes.txt"]


def test_output_directory_with_a_control_character_is_refused(tmp_path, run_cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_case(tmp_path)
    line = error_of(run_cli, "run", path, "-o", "out\nput")
    assert "-o 'out\\nput': the output directory name contains the control character U+000A" in line
    assert _listing(tmp_path) == [path.name]


def test_refused_output_directory_keeps_no_lock_file(tmp_path, run_cli, monkeypatch):
    """``-o .`` is the current directory, under the rules of any other: not empty, it needs --force;
    refused, it is left as it was (no ``.fossph.lock``)."""
    path = write_case(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    monkeypatch.chdir(work)
    line = error_of(run_cli, "run", path, "-o", ".")
    assert "output directory . exists and is not empty" in line
    assert _listing(work) == ["notes.txt"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("1,2\n")
    assert "exists and is not empty" in error_of(run_cli, "run", path, "-o", other)
    assert _listing(other) == ["data.csv"]
    code, _, err = run_cli("run", path, "-o", ".", "--force", "-q")  # with --force it runs here
    assert code == 0, err
    assert json.loads((work / "summary.json").read_text())["status"] == "completed"
    assert (work / "notes.txt").read_text() == "mine"


def test_blank_restart_directory_is_refused(tmp_path, run_cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "--restart '': the run directory is blank" in error_of(run_cli, "run", "--restart", "")


KILL_AFTER_FINAL_CHECKPOINT = """
import os, signal, sys
from fossph.app import observers
real = observers.Checkpointer.save

def save(self, sim, status="running"):
    path = real(self, sim, status)
    if status == "completed":  # the window between the final checkpoint and the final summary
        os.kill(os.getpid(), signal.SIGKILL)
    return path

observers.Checkpointer.save = save
from fossph.cli import main
sys.exit(main(sys.argv[1:]))
"""

VTK_TEMPORARIES = (".fields_000002.tmpk1ll3d.vtu", ".fields.tmpk1ll3d.pvd", ".summary.tmpk1ll3d.json")


def test_restart_after_a_kill_between_the_final_checkpoint_and_the_summary_completes_it(tmp_path, run_cli):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-c", KILL_AFTER_FINAL_CHECKPOINT, "run", str(write_case(tmp_path)),
                           "-o", str(out), "-q"], capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    checkpoint = load_checkpoint(out / "checkpoint.npz")
    assert checkpoint["meta"]["status"] == "completed"
    assert json.loads((out / "summary.json").read_text())["status"] == "running"  # what the kill left
    for name in VTK_TEMPORARIES:  # and what a kill in a write leaves
        (out / name).write_bytes(b"partial")
    code, _, err = run_cli("run", "--restart", out, "-q")
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == int(checkpoint["steps"]) == 200
    assert summary["t"] == pytest.approx(0.02) and summary["restarts"] == 1
    assert summary["probes"]["mid"]["times"] == pytest.approx([0.0, 0.01, 0.02])
    assert not list(out.glob(".*.tmp*")), sorted(p.name for p in out.iterdir())
    assert [t for t, _ in read_pvd(out / "fields.pvd")] == pytest.approx([0.0, 0.01, 0.02])


def test_restart_of_a_completed_run_removes_stale_temporaries(tmp_path, run_cli, capsys):
    path = write_case(tmp_path)
    out = tmp_path / "run"
    code, _, err = run_cli("run", path, "-o", out, "-q")
    assert code == 0, err
    before = json.loads((out / "summary.json").read_text())
    for name in VTK_TEMPORARIES:
        (out / name).write_bytes(b"partial")
    code, stdout, err = run_cli("run", "--restart", out)
    assert code == 0, err
    assert "is complete; nothing to continue" in stdout and "removed 3 temporary file(s)" in err
    assert not list(out.glob(".*.tmp*"))
    assert json.loads((out / "summary.json").read_text()) == before


def test_temporaries_of_every_file_a_run_writes_are_stale_temporaries(tmp_path):
    """What a kill in any atomic write leaves (``.STEM.tmpXXXX.EXT``, as :mod:`fossph.io.atomic` names
    it) is removed, for each file a serial or MPI run writes; files of other names stay."""
    import tempfile

    from fossph.app.run import clean_stale_temporaries

    written = ["case.toml", "summary.json", "probes.csv", "profiles.csv", "checkpoint.npz", "checkpoint.r0003.npz",
               "fields.pvd", "fields_000043.vtu", "fields_000043_0001.vtu", "fields_000043.pvtu", "contours.png",
               "animation.gif"]
    left = []
    for name in written:
        stem, ext = name.rsplit(".", 1)
        fd, tmp = tempfile.mkstemp(dir=tmp_path, prefix=f".{stem}.tmp", suffix=f".{ext}")
        os.close(fd)
        left.append(Path(tmp).name)
    others = ["mine.tmp.txt", ".notes.tmpab.csv", "fields_000043.vtu"]
    for name in others:
        (tmp_path / name).write_text("not a temporary")
    assert sorted(clean_stale_temporaries(tmp_path)) == sorted(left)
    assert _listing(tmp_path) == sorted(others)


PLATE_HEXAGONAL = POLYGON.replace("vertices = [[0, 0], [1, 0], [1, 1], [0, 1]]",
                                  "vertices = [[-1, -1], [1, -1], [1, 1], [-1, 1]]\n"
                                  "holes = [{center = [0, 0], radius = 0.4}]\nlattice = \"hexagonal\"")
PLATE_HEXAGONAL = PLATE_HEXAGONAL.replace("[time]", "[boundary.hole0]\ntype = \"flux\"\nvalue = 0.0\n[time]")


def test_polygon_size_bomb_is_refused_from_the_geometry_before_generating(tmp_path, run_cli, monkeypatch):
    """A square with a round hole on the hexagonal lattice at ~1.6e7 particles: the set-up of generated
    particles needs more per particle than a box lattice's (19 neighbours within 2 d, not 13; measured
    ~2 kB, app.budget), so the estimate of a lattice (~17 GiB) let it through to ~20 s of generation and
    an out-of-memory set-up; it is refused from the estimate, naming the domain, count and memory."""
    pytest.importorskip("shapely")
    import importlib

    import fossph.app.budget as budget

    generate = importlib.import_module("fossph.shapes.generate")  # the module (the package exports the function)

    def no_generation(*args, **kwargs):
        raise AssertionError("particles were generated")

    monkeypatch.setattr(generate, "generate", no_generation)
    monkeypatch.setattr(budget, "available_memory", lambda: 24 * 2**30)
    path = write_case(tmp_path, PLATE_HEXAGONAL.replace("SPACING", "5e-4"))
    for command in ("run", "check"):
        t0 = time.perf_counter()
        line = error_of(run_cli, command, path, *(["-o", tmp_path / "out"] if command == "run" else []))
        assert time.perf_counter() - t0 < 10
        assert ("domain.spacing: about 1.62e+07 particles in the polygon of area 3.497 at spacing 0.0005 "
                "(hexagonal lattice) with ~19 neighbours each need ~30.4 GiB (estimate), more than 80% of the "
                "24 GiB of memory available") in line, line
    assert not (tmp_path / "out").exists()


def test_blank_directory_for_an_example_is_refused(tmp_path, run_cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "fossph examples NAME DIR: '': the output directory is blank" in error_of(run_cli, "examples", "plate", "")
    assert _listing(tmp_path) == []
