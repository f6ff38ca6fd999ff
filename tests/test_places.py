"""Where outputs may go and what ``--force`` may replace (docs/reliability.md, "Output directories"), through the
command line: system directories, the interpreter's prefix and the program's own files are refused before
anything runs, also with --force; --force replaces only a directory hydrosim wrote (its marker); a mount
point, a disk that fills while the outputs are written and a replaced directory that cannot be deleted are
each one line, the outputs kept where the line says."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from tests_support import ELBOW_STEP, MountUnavailable, tmpfs

import controllers
import hydrosim
from hydrosim.cli import main
from hydrosim.outputs.places import MARKER

ROOT = Path(__file__).resolve().parents[1]
FAST = ["--set", "duration=0.2", "--no-record"]


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def run(out, *extra) -> list[str]:
    return ["run", ELBOW_STEP, *FAST, "--out", str(out), *extra]


SYSTEM = ["/etc", "/usr", "/usr/share/hydrosim-x", "/var", "/var/tmp/hydrosim-x", "/opt", "/opt/x", "/boot", "/srv",
          "/srv/x", "/bin", "/sbin", "/lib", "/lib/x", "/tmp", "/root", "/home", "/run/x"]


@pytest.mark.parametrize("place", SYSTEM)
def test_system_directories_are_refused_also_with_force(place, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    existed = Path(place).exists()
    assert main(run(place, "--force")) == 2
    line = one_error_line(capsys)
    assert line.startswith(f"error: --out: {place}: expected ") and ("system" in line or "of its own" in line), line
    assert Path(place).exists() == existed and capsys.readouterr().out == ""  # nothing ran, nothing made


def own_places() -> dict[str, Path]:
    return {"the venv (sys.prefix)": Path(sys.prefix), "inside sys.prefix": Path(sys.prefix) / "x",
            "sys.base_prefix": Path(sys.base_prefix), "the hydrosim package": Path(hydrosim.__file__).parent,
            "inside the controllers package": Path(controllers.__file__).parent / "x",
            "the checkout's root": ROOT, "the bundled scenarios": ROOT / "scenarios"}


@pytest.mark.parametrize("case", sorted(own_places()))
def test_the_programs_own_files_are_refused_also_with_force(case, tmp_path, monkeypatch, capsys):
    place = own_places()[case]
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in place.iterdir()) if place.is_dir() else None
    assert main(run(place, "--force")) == 2
    line = one_error_line(capsys)
    assert "expected a place away from" in line, line
    assert (sorted(p.name for p in place.iterdir()) if place.is_dir() else None) == before


def test_force_replaces_only_a_directory_hydrosim_wrote(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    assert main(run(mine, "--force")) == 2
    line = one_error_line(capsys)
    assert f"--force replaces only a directory hydrosim wrote (it holds {MARKER})" in line
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]
    # a marker that is not hydrosim's JSON does not count, nor one that is a FIFO (never read: no blocking)
    (mine / MARKER).write_text("not json")
    assert main(run(mine, "--force")) == 2 and "only a directory hydrosim wrote" in one_error_line(capsys)
    (mine / MARKER).unlink()
    os.mkfifo(mine / MARKER)
    assert main(run(mine, "--force")) == 2 and "only a directory hydrosim wrote" in one_error_line(capsys)
    assert (mine / "thesis.tex").read_text() == "years of work"


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
@pytest.mark.parametrize("command", ["run", "compare", "identify"])
def test_every_writer_leaves_the_marker_and_force_replaces_its_own(command, tmp_path, capsys):
    out = tmp_path / "out"
    argv = {"run": run(out),
            "compare": ["compare", ELBOW_STEP, "--joint", "elbow", "--controllers", "pid,hold", *FAST,
                        "--out", str(out)],
            "identify": ["identify", "--out", str(out)],
            }[command]
    assert main(argv) in (0, 1)
    assert json.loads((out / MARKER).read_text())["written_by"] == "hydrosim"
    capsys.readouterr()
    assert main([*argv, "--force"]) in (0, 1)
    assert (out / MARKER).is_file()


def test_a_mount_point_is_refused_and_a_mount_inside_is_never_deleted(tmp_path, capsys):
    place = tmp_path / "mnt"
    try:
        with tmpfs(place, "1m"):
            assert main(run(place, "--force")) == 2
            assert "it is a mount point" in one_error_line(capsys)
            # a directory of hydrosim's that holds a mount point: --force would delete into the other file system
            out = tmp_path / "run"
            assert main(run(out)) == 0
            with tmpfs(out / "mounted", "1m") as inner:
                (inner / "precious").write_text("on another file system")
                capsys.readouterr()
                assert main(run(out, "--force")) == 2
                assert "--force would delete a directory holding a mount point" in one_error_line(capsys)
                assert (inner / "precious").read_text() == "on another file system"
    except MountUnavailable as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")


def test_a_disk_that_fills_while_the_outputs_are_written_keeps_them_elsewhere(tmp_path, capsys):
    place = tmp_path / "small"
    try:
        with tmpfs(place, "300k"):
            out = place / "run"
            code = main(["run", ELBOW_STEP, "--set", "duration=3", "--out", str(out)])  # a recording > 300 kB
            err = capsys.readouterr().err.strip().splitlines()
            leftovers = sorted(p.name for p in place.iterdir())
    except MountUnavailable as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith(f"error: --out: {out}: cannot write the outputs (") and \
        "No space left on device" in err[0], err
    kept = Path(err[0].split("the outputs are kept whole in ")[1].split("/ (")[0])
    try:
        assert leftovers == []  # nothing half-written, no temporary directory, no lock
        metrics = json.loads((kept / "metrics.json").read_text())
        assert metrics["status"] == "complete" and metrics["samples"] == 3000
        assert sorted(p.name for p in kept.iterdir()) == [MARKER, "metrics.json", "recording.rrd", "scenario.toml",
                                                          "trace.parquet"]
    finally:
        shutil.rmtree(kept)


def test_a_replaced_directory_that_cannot_be_deleted_is_kept_visibly_and_said(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(run(out)) == 0
    stuck = out / "stuck.txt"
    stuck.write_text("immutable")
    if subprocess.run(["chattr", "+i", str(stuck)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here")
    try:
        capsys.readouterr()
        assert main(run(out, "--force")) == 0  # the new run is in place
        err = capsys.readouterr().err.strip().splitlines()
        warn = [w for w in err if w.startswith("warning: ")]
        assert len(warn) == 1 and "the directory it replaced could not be deleted entirely" in warn[0], err
        kept = [p for p in tmp_path.iterdir() if p.name.startswith("run.replaced-")]
        assert len(kept) == 1 and str(kept[0]) in warn[0]
        assert (kept[0] / "stuck.txt").read_text() == "immutable"
        assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # nothing hidden left
        assert json.loads((out / "metrics.json").read_text())["status"] == "complete"
        assert not (out / "stuck.txt").exists()
    finally:
        for p in tmp_path.rglob("stuck.txt"):
            subprocess.run(["chattr", "-i", str(p)], check=False)
