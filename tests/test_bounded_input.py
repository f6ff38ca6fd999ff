"""Bounded input everywhere (docs/reliability.md): a sweep's base scenario is read like any scenario (a regular
file under 1 MiB, without blocking), the terms of a signal are bounded at load, and a plugin law that fails
at import (sys.exit included) or in reset()/update() is one line naming it, the run's outputs kept."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests_support import ROOT

from hydrosim.cli import main

ELBOW_STEP = ROOT / "scenarios" / "elbow_step.toml"


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    return err


def _sweep(tmp_path: Path, scenario: str) -> Path:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = "s"\nscenario = "{scenario}"\njoint = "elbow"\ncontrollers = ["pid"]\n'
                     '[grid]\n"joints.elbow.gains.kp" = [100.0, 200.0]\n')
    return sweep


@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "big", "directory"])
def test_a_sweeps_base_scenario_is_read_like_any_scenario(kind, tmp_path, capsys):
    if kind == "dev_zero":
        base = "/dev/zero"
    elif kind == "fifo":
        base = str(tmp_path / "fifo.toml")
        os.mkfifo(base)  # no writer: a blocking read would hang for ever
    elif kind == "big":
        base = str(tmp_path / "big.toml")
        Path(base).write_text(ELBOW_STEP.read_text() + "#" * (3 << 20) + "\n")  # 3 MB, valid TOML
    else:
        base = str(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(_sweep(tmp_path, base)), "--out", str(out)]) == 2
    err = _one_line(capsys)
    assert f"sweep.toml: scenario: cannot read the base scenario '{base}': expected " in err, err
    assert ("at most 1048576 bytes" in err) if kind == "big" else ("expected a regular file" in err), err
    assert not out.exists()


def test_the_number_of_signal_terms_is_bounded_at_load(tmp_path, capsys):
    terms = ",".join('{kind="sine",amplitude=0,omega=1}' for _ in range(24_000))
    scen = tmp_path / "many.toml"
    scen.write_text('name = "many"\nduration = 1.0\nphysics_dt = 0.001\n[plant]\nmodel = "mass_damper"\n'
                    f'[joints.link]\ncontroller = "pid"\nreference = {{kind = "sum", terms = [{terms}]}}\n')
    assert 0.75e6 < scen.stat().st_size < 1 << 20  # under the file bound: the terms bound decides
    out = tmp_path / "run"
    assert main(["run", str(scen), "--out", str(out), "--no-record"]) == 2
    err = _one_line(capsys)
    assert "joints.link.reference.terms: expected at most 256 terms in one signal" in err and "got 24000" in err
    assert not out.exists()


LAWS = '''
import sys
from tests_support import NoGains
from controllers.base import Controller


class _Law(Controller):
    name = "law"
    Gains = NoGains

    def __init__(self, gains=None, dt=0.0):
        super().__init__()

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return 0.0


class ResetRaises(_Law):
    def reset(self, t0, y0, y_dot0=0.0):
        raise RuntimeError("reset broke")


class UpdateExits(_Law):
    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if t >= 0.05:
            sys.exit(3)
        return 0.0
'''


@pytest.mark.parametrize("module, law, code, needles", [
    ("exits_at_import", "Law", 2, ["joints.elbow.controller: cannot load controller 'exits_at_import:Law': "
                                   "SystemExit: 3"]),
    ("fails_at_import", "Law", 2, ["joints.elbow.controller: cannot load controller 'fails_at_import:Law': "
                                   "ModuleNotFoundError"]),
    ("laws", "ResetRaises", 1, ["failed at t = 0 s (joint elbow): controller laws:ResetRaises raised in reset: "
                                "RuntimeError: reset broke"]),
    ("laws", "UpdateExits", 1, ["failed at t = 0.05 s (joint elbow): controller laws:UpdateExits raised "
                                "SystemExit: 3"]),
])
@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_a_plugin_that_fails_is_one_line_naming_it(tmp_path, module, law, code, needles):
    (tmp_path / "exits_at_import.py").write_text("import sys\nsys.exit(3)\n")
    (tmp_path / "fails_at_import.py").write_text("import no_such_module_anywhere\n")
    (tmp_path / "laws.py").write_text(LAWS)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT / "tests"), str(ROOT)])}
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", str(ELBOW_STEP), "--out", str(out),
                           "--no-record", "--set", "duration=0.2", "--controller", f"elbow={module}:{law}",
                           "--allow-code"], cwd=tmp_path, env=env, capture_output=True, text=True)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert proc.returncode == code and len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for n in needles:
        assert n in errors[0], proc.stderr
    if code == 2:
        assert not out.exists()
    else:  # the run's outputs so far are kept, marked failed
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["status"] == "failed" and metrics["samples"] == (0 if law == "ResetRaises" else 50)
