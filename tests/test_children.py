"""Child processes and sweeps (docs/reliability.md): children import nothing from the current directory,
workers and the forkserver end with their parent (even SIGKILL), a read-only or full output place is one
line and exit 2, with the last good results.parquet kept and ``--resume`` continuing from it."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from tests_support import MountUnavailable, StderrWatch, descendants, fill_disk, tmpfs, wait_exits

from hydrosim.children import PACKAGE_DIR, child_sys_path

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

ROOT = Path(__file__).resolve().parents[1]
SINE = (ROOT / "scenarios" / "paper_spo_sine.toml").as_posix()

SWEEP = f"""
name = "kids"
scenario = "{SINE}"
joint = "link"
controllers = ["smcspo", "pdsmcspo"]
seed = 7
samples = 10
[overrides]
"duration" = 3.0
[grid]
"joints.link.gains.lam" = [20.0, 30.0]
[mc."plant.J"]
dist = "uniform"
low = 0.7
high = 1.3
"""  # 40 cases of about 0.1 s

SHADOW = """import os
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "MARKER"), "a") as f:
    f.write(f"{os.getpid()} imported {__name__} from the current directory\\n")
raise ImportError("a module of the current directory")
"""


@pytest.fixture
def hydrosim_cmd(tmp_path):
    """The ``hydrosim`` command as pip installs it: a script (so the parent's own sys.path starts with the
    script's directory, not the current one), hydrosim from this checkout (PYTHONPATH)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    script = bin_dir / "hydrosim"
    script.write_text("import sys\nfrom hydrosim.cli import main\nif __name__ == '__main__':\n    sys.exit(main())\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONSAFEPATH", None)
    return [sys.executable, str(script)], env


def sweep_file(tmp_path, text=SWEEP, name="kids.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def mounted(path, size, readonly=False):
    try:
        return tmpfs(path, size, readonly)
    except MountUnavailable as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"cannot mount a tmpfs here ({exc})")


def test_child_sys_path_drops_the_current_directory_and_puts_hydrosim_after_the_stdlib(tmp_path):
    std = os.path.dirname(os.__file__)
    path = ["", str(tmp_path), PACKAGE_DIR, std, "/elsewhere", "__editable__.x.finder.__path_hook__"]
    assert child_sys_path(path, cwd=str(tmp_path), pythonpath="") == [
        std, PACKAGE_DIR, "/elsewhere", "__editable__.x.finder.__path_hook__"]
    # the current directory named in PYTHONPATH is the user's choice: kept (absolute)
    assert child_sys_path(["", "."], cwd=str(tmp_path), pythonpath=".") == [str(tmp_path), PACKAGE_DIR]


@pytest.mark.parametrize("executor", [["--workers", "2"], ["--dask-local", "2"]], ids=["process-pool", "dask-local"])
def test_no_child_imports_from_the_current_directory(executor, hydrosim_cmd, tmp_path):
    cmd, env = hydrosim_cmd
    work = tmp_path / "work"
    work.mkdir()
    for name in ("dataclasses", "numpy"):
        (work / f"{name}.py").write_text(SHADOW)
    path = sweep_file(tmp_path, SWEEP.replace("samples = 10", "samples = 2").replace("3.0", "0.3"))
    res = subprocess.run([*cmd, "sweep", str(path), *executor, "--out", str(tmp_path / "out")], cwd=work, env=env,
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    assert not (work / "MARKER").exists(), (work / "MARKER").read_text()
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.num_rows == 8 and set(table.column("status").to_pylist()) == {"complete"}
    run = subprocess.run([*cmd, "run", SINE, "--no-record", "--out", str(tmp_path / "run")], cwd=work, env=env,
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    assert not (work / "MARKER").exists()
    # with a recording: its writer is a child process too (hydrosim.outputs.recording.sinks)
    run = subprocess.run([*cmd, "run", SINE, "--out", str(tmp_path / "recorded")], cwd=work, env=env,
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "recorded" / "recording.rrd").stat().st_size > 0
    assert not (work / "MARKER").exists()


def test_workers_and_the_forkserver_end_when_the_parent_is_killed(hydrosim_cmd, tmp_path):
    cmd, env = hydrosim_cmd
    path = sweep_file(tmp_path)
    proc = subprocess.Popen([*cmd, "sweep", str(path), "--workers", "2", "--out", str(tmp_path / "out")],
                            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, bufsize=0)
    err = StderrWatch(proc.stderr)
    try:
        assert err.wait_for(r"\| *[2-9]/40 |\| *[1-3]\d/40 ", timeout=120), err.text
        kids = descendants(proc.pid)
        pidfds = {p: os.pidfd_open(p) for p in kids}
        # the forkserver, the resource tracker and the two workers
        assert len(kids) >= 3, kids
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
        assert wait_exits(pidfds, timeout=20) == []
    finally:
        for p in descendants(proc.pid) if proc.poll() is None else []:
            os.kill(p, signal.SIGKILL)
        proc.kill()
        proc.wait()


def test_a_worker_responds_to_sigterm(hydrosim_cmd, tmp_path):
    cmd, env = hydrosim_cmd
    path = sweep_file(tmp_path)
    proc = subprocess.Popen([*cmd, "sweep", str(path), "--workers", "2", "--out", str(tmp_path / "out")],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
    err = StderrWatch(proc.stderr)
    try:
        assert err.wait_for(r"\| *[2-9]/40 |\| *[1-3]\d/40 ", timeout=120), err.text
        forkserver_kids = [p for p in descendants(proc.pid) if int(Path(f"/proc/{p}/stat").read_text()
                                                                    .rsplit(")", 1)[1].split()[1]) != proc.pid]
        assert forkserver_kids
        worker = forkserver_kids[0]
        fd = os.pidfd_open(worker)
        os.kill(worker, signal.SIGTERM)
        assert wait_exits({worker: fd}, timeout=10) == []
    finally:
        proc.kill()
        proc.wait()


def test_a_read_only_output_place_is_one_line_and_exit_2(hydrosim_cmd, tmp_path):
    cmd, env = hydrosim_cmd
    path = sweep_file(tmp_path, SWEEP.replace("samples = 10", "samples = 1").replace("3.0", "0.3"))
    with mounted(tmp_path / "ro", "2m", readonly=True) as ro:
        res = subprocess.run([*cmd, "sweep", str(path), "--workers", "1", "--out", str(ro / "out")], cwd=tmp_path,
                             env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    # refused when the place is claimed, before any case runs (hydrosim.outputs.rundir.claim_output)
    assert len(lines) == 1 and lines[0].startswith(f"error: --out: {ro / 'out'}: expected a writable place")


def test_a_full_disk_keeps_the_last_checkpoint_and_resume_finishes_elsewhere(hydrosim_cmd, tmp_path):
    cmd, env = hydrosim_cmd
    path = sweep_file(tmp_path)
    with mounted(tmp_path / "small", "300k") as small:
        out = small / "out"
        proc = subprocess.Popen([*cmd, "sweep", str(path), "--workers", "2", "--out", str(out)], cwd=tmp_path,
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
        err = StderrWatch(proc.stderr)
        try:
            # checkpoints after 1, 2, 4, 8, ... cases: the one of 4 is written before the bar shows 4
            assert err.wait_for(r"\| *[4-9]/40 |\| *[1-2]\d/40 ", timeout=120), err.text
            fill_disk(small)
            reader = err.drain()
            assert proc.wait(timeout=120) == 2
            reader.join(timeout=10)
        finally:
            proc.kill()
            proc.wait()
        text = err.text.replace("\r", "\n")
        errors = [line for line in text.splitlines() if line.startswith("error:")]
        assert "Traceback" not in text
        assert len(errors) == 1 and errors[0].startswith(f"error: {out / 'results.parquet'}: cannot write (No space")
        assert "--resume" in errors[0]
        kept = pq.read_table(out / "results.parquet")
        assert 4 <= kept.num_rows < 40 and f"keeps the {kept.num_rows} cases" in errors[0]
        assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
        big = tmp_path / "big"
        shutil.copytree(out, big)
    res = subprocess.run([*cmd, "sweep", str(path), "--workers", "2", "--out", str(big), "--resume"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    full = pq.read_table(big / "results.parquet")
    assert full.num_rows == 40 and set(full.column("status").to_pylist()) == {"complete"}
    by_id = {r["case_id"]: r for r in full.to_pylist()}
    assert all(by_id[r["case_id"]] == r for r in kept.to_pylist())
