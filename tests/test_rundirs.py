"""Output directories (docs/reliability.md, "Output directories"), through the command line: an existing one
is refused unless --force (a sweep: --resume or --force), --force replaces it whole (through a symlink, the
directory it points to) and leaves nothing hidden, places no command writes are refused before anything
runs, a second writer is refused while the first holds the place, and the leftovers of a killed writer are
removed (and reported) by the next one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hydrosim.cli import main

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = str(ROOT / "scenarios" / "elbow_step.toml")
FAST = ["--set", "duration=0.2", "--no-record"]
LEFTOVERS = "leftover temporary director"


def writers(out: Path) -> dict[str, list[str]]:
    """Every command that writes, into ``out`` (each would refuse or run quickly)."""
    return {
        "run": ["run", ELBOW_STEP, *FAST, "--out", str(out)],
        "compare": ["compare", ELBOW_STEP, "--joint", "elbow", "--controllers", "pid,smc", *FAST, "--out", str(out)],
        "identify": ["identify", "--out", str(out)],
        "report": ["report", "--quick", "--out", str(out)],
        "sweep": ["sweep", "lambda_grid", "--out", str(out)],
    }


def hidden(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.mark.parametrize("command", ["run", "compare", "identify", "report", "sweep"])
def test_an_existing_directory_is_refused_without_force(command, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    assert main(writers(out)[command]) == 2
    line = one_error_line(capsys)
    assert line.startswith(f"error: --out: {out}: the directory exists") and "--force" in line
    assert ("--resume" in line) == (command == "sweep")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"] and (out / "notes.txt").read_text() == "my notes"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no lock, no temporary directory


RUN_FILES = [".hydrosim-output", "metrics.json", "scenario.toml", "trace.parquet"]


def test_force_replaces_the_directory_whole_and_leaves_nothing_hidden(tmp_path, capsys):
    out = tmp_path / "mine"
    assert main(writers(out)["run"]) == 0  # hydrosim's own directory (it holds the marker)
    (out / "notes.txt").write_text("my notes")
    assert main([*writers(out)["run"], "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]
    assert LEFTOVERS not in capsys.readouterr().err


def test_force_through_a_symlink_replaces_the_directory_it_points_to(tmp_path):
    real = tmp_path / "disk" / "mine"
    assert main(writers(real)["run"]) == 0
    (real / "notes.txt").write_text("my notes")
    link = tmp_path / "links" / "mine"
    link.parent.mkdir()
    link.symlink_to(real)
    assert main(writers(link)["run"]) == 2  # a directory through a link is still an existing one
    assert (real / "notes.txt").exists()
    assert main([*writers(link)["run"], "--force"]) == 0
    assert link.is_symlink() and os.readlink(link) == str(real)  # the link stays, pointing where it did
    assert sorted(p.name for p in real.iterdir()) == RUN_FILES
    assert sorted(p.name for p in (tmp_path / "disk").iterdir()) == ["mine"]  # no .old, no .tmp, no lock
    assert sorted(p.name for p in link.parent.iterdir()) == ["mine"]


def test_a_sweep_needs_resume_or_force_not_both(tmp_path, capsys):
    out = tmp_path / "sw"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    assert main([*writers(out)["sweep"], "--resume", "--force"]) == 2
    assert "not allowed with argument" in one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


NOWHERE = {
    "root": ["--out", "/"],
    "parent of the working directory": ["--out", ".."],
    "working directory": ["--out", "."],
    "output root": ["--out", "runs"],
    "the home directory": ["--out", str(Path.home())],
    "under /proc": ["--out", "/proc/x"],
    "a device": ["--out", "/dev/null"],
    "scenario name .": ["--set", "name=."],
    "scenario name ..": ["--set", "name=.."],
    "hidden name": ["--out", ".mine"],
}


@pytest.mark.parametrize("case", sorted(NOWHERE))
def test_places_no_command_writes_are_input_errors_before_running(case, tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["run", ELBOW_STEP, *FAST, "--force", *NOWHERE[case]]) == 2
    line = one_error_line(capsys)
    assert ("name: expected" in line) if case.startswith("scenario") else line.startswith("error: --out: ")
    assert list(work.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["work"]
    assert capsys.readouterr().out == ""  # nothing ran


def test_a_scenario_file_named_dot_is_refused(tmp_path, monkeypatch, capsys):
    text = Path(ELBOW_STEP).read_text()
    bad = tmp_path / "dot.toml"
    bad.write_text(text.replace('name = "elbow_step"', 'name = "."'))
    assert 'name = "."' in bad.read_text()
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(bad), *FAST, "--force"]) == 2
    assert f"error: {bad}: name: expected" in one_error_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dot.toml"]


def test_leftovers_are_removed_and_reported_but_not_another_targets(tmp_path, capsys):
    out = tmp_path / "mine"
    for name in (".mine.0123abcd.tmp", ".mine.k2_9zzzz.old", ".mine.b.0123abcd.tmp", ".other.0123abcd.tmp"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "trace.parquet").write_bytes(b"partial")
    assert main(writers(out)["run"]) == 0
    err = capsys.readouterr().err
    assert err.count(LEFTOVERS) == 1
    assert f"removed 2 leftover temporary directories of an interrupted earlier run (beside {out})" in err
    # .mine.b.* is a temporary directory of the target "mine.b", .other.* of "other": not this target's
    assert hidden(tmp_path) == [".mine.b.0123abcd.tmp", ".other.0123abcd.tmp"]


def test_the_committed_report_needs_force(capsys):
    report = ROOT / "docs" / "report"
    before = {p.name: p.stat().st_mtime_ns for p in report.iterdir()}
    assert main(["report", "--out", str(report)]) == 2
    assert "--force" in one_error_line(capsys)
    assert {p.name: p.stat().st_mtime_ns for p in report.iterdir()} == before
    assert not [n for n in hidden(report.parent) if n.startswith(".report.")]


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT))


def test_a_second_writer_is_refused_while_the_first_holds_the_place(tmp_path, capsys):
    out = tmp_path / "busy"
    first = subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "run", ELBOW_STEP, "--set", "duration=600",
                              "--progress", "--no-record", "--out", str(out)],
                             cwd=tmp_path, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        line = first.stderr.readline()
        assert line.startswith("simulated "), line  # running: the place is claimed
        os.kill(first.pid, signal.SIGSTOP)  # it holds the lock (and its temporary directory) until killed
        reserved = [n for n in hidden(tmp_path) if n.endswith(".tmp")]
        assert set(hidden(tmp_path)) == {".busy.lock", *reserved} and len(reserved) == 1
        for command, argv in writers(out).items():
            assert main([*argv, "--force"]) == 2, command
            line = one_error_line(capsys)
            assert line.startswith(f"error: --out: {out}: expected a place no other command is writing"), line
            assert f"process {first.pid} is writing there" in line
        assert set(hidden(tmp_path)) == {".busy.lock", *reserved}  # the first one's temporary directory is kept
    finally:
        first.kill()  # SIGKILL, also of a stopped process
        first.wait()
        first.stderr.close()
    assert first.returncode == -signal.SIGKILL
    assert set(hidden(tmp_path)) == {".busy.lock", *reserved} and not out.exists()  # what a killed run leaves
    assert main(writers(out)["run"]) == 0  # the lock died with its holder
    err = capsys.readouterr().err
    assert f"removed 1 leftover temporary directory of an interrupted earlier run (beside {out})" in err
    assert hidden(tmp_path) == [] and (out / "metrics.json").is_file()
