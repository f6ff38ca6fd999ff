"""The README's tour runs, command by command and in order, from a fresh clone (after what `make demo` does),
and its Python snippet runs as written."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from tests_support import ROOT

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

README = (ROOT / "README.md").read_text()


def _block(after: str, lang: str) -> str:
    start = README.index(after)
    m = re.compile(rf"```{lang}\n(.*?)```", re.S).search(README, start)
    assert m, f"no ```{lang} block after {after!r}"
    return m.group(1)


def _env() -> dict:
    bin_dir = str(Path(sys.executable).parent)  # the environment `make demo` made
    return {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""), "HYDROSIM_VIEW_DRY_RUN": "1"}


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    path = tmp_path_factory.mktemp("readme") / "hydrosim"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(path)], check=True)
    # what `make demo` runs once the environment is set up
    demo = subprocess.run(["hydrosim", "run", "scenarios/three_joint_demo.toml", "--force"], cwd=path, env=_env(),
                          capture_output=True, text=True, timeout=600)
    assert demo.returncode == 0, demo.stderr
    return path


def test_the_quick_start_is_two_commands():
    block = _block("## Quick start", "sh")
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.split("#")[0].strip()]
    assert commands == ["make demo", "make test"]


def test_the_tour_runs_in_order_from_a_fresh_clone(clone):
    lines = [line.split("  #")[0].strip() for line in _block("## A tour", "sh").splitlines()]
    commands = [c for c in lines if c and not c.startswith(". ")]  # the activation: PATH is set instead
    assert len(commands) >= 6
    for cmd in commands:
        proc = subprocess.run(shlex.split(cmd), cwd=clone, env=_env(), capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{cmd}: {proc.stderr}"
        assert "Traceback" not in proc.stderr, cmd
    assert (clone / "runs" / "elbow_step" / "recording.rrd").is_file()
    assert (clone / "runs" / "stiffer" / "metrics.json").is_file()
    assert (clone / "runs" / "report" / "claims.json").is_file()


def test_the_python_snippet_runs_as_written(clone):
    code = _block("From Python", "python")
    proc = subprocess.run([sys.executable, "-c", code], cwd=clone, env=_env(), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    rms, _, status = proc.stdout.strip().splitlines()[0], None, proc.stdout.strip().splitlines()[-1]
    assert float(rms.split()[0]) > 0 and status == "complete"
