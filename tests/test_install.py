"""hydrosim installed from its wheel into a fresh virtual environment, run from outside the checkout.

The wheel is built as ``pip install .`` builds it (pip's isolated build environment, pyproject's build
system). The new environment reuses the test interpreter's installed dependencies through a ``.pth`` file of
plain path lines (so an editable hydrosim of the test interpreter, which needs its own ``.pth`` hook, is not
loaded); hydrosim itself comes from the wheel, and every check asserts that the copy in the new environment is
the one that ran: models, bundled scenarios and the report's paper scenarios found through the installed
package data.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: what the build reads: built from a copy of these, so that no build/ or egg-info is left in the checkout
#: (and no stale build/lib file could slip into the wheel)
SOURCES = ("pyproject.toml", "README.md", "hydrosim", "controllers", "models", "scenarios")
BUNDLED = sorted(p.relative_to(ROOT / "scenarios").with_suffix("").as_posix()
                 for p in (ROOT / "scenarios").rglob("*.toml"))


def _run(cmd, cwd, env, timeout=600):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("install")
    assert not base.resolve().is_relative_to(ROOT)
    src, wheels = base / "src", base / "wheels"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    build = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, src], cwd=base,
                 env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = wheels.glob("hydrosim-*.whl")

    env_dir = base / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", env_dir], cwd=base, env=dict(os.environ))
    assert made.returncode == 0, made.stderr
    py = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "VIRTUAL_ENV"}
    env.update(PYTHONNOUSERSITE="1", PYTHONSAFEPATH="1", PATH=f"{env_dir / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], base, env).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_path(k) for k in ("purelib", "platlib"))
    (site / "_test_dependencies.pth").write_text("".join(f"{d}\n" for d in deps))
    inst = _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-index", "-q", wheel],
                cwd=base, env=env)
    assert inst.returncode == 0, inst.stderr[-3000:]
    work = base / "work"  # the commands' working directory: nothing of the checkout in it
    work.mkdir()
    return {"wheel": wheel, "env_dir": env_dir.resolve(), "py": py, "env": env, "work": work}


def test_wheel_carries_every_model_and_bundled_scenario(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    models = [p.relative_to(ROOT / "models").as_posix() for p in (ROOT / "models").rglob("*")
              if p.is_file() and p.suffix in (".xml", ".md")]
    assert models and all(f"hydrosim/models/{m}" in names for m in models)
    assert all(f"hydrosim/scenarios/{s}.toml" in names for s in BUNDLED)
    assert not any(n.startswith(("models/", "scenarios/", "tests/")) for n in names)


def test_the_wheels_copy_is_what_runs(installed):
    code = ("import hydrosim, hydrosim.bundled as b, hydrosim.core.plants as p; print(hydrosim.__file__); "
            "print(b.models_dir()); print(b.scenarios_dir()); print(p.PLANTS['arm'].xml)")
    proc = _run([installed["py"], "-I", "-c", code], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    paths = [Path(line).resolve() for line in proc.stdout.split("\n") if line]
    assert len(paths) == 4
    for path in paths:
        assert path.is_relative_to(installed["env_dir"]), path
        assert not path.is_relative_to(ROOT)
    assert paths[1].name == "models" and paths[1].parent == paths[0].parent
    assert paths[3].is_file()


def test_run_a_bundled_scenario_by_name(installed):
    out = installed["work"] / "elbow"
    proc = _run(["hydrosim", "run", "elbow_step", "--out", out], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["scenario"] == "elbow_step"
    assert metrics["duration"] > 0 and (out / "recording.rrd").stat().st_size > 0
    bad = _run(["hydrosim", "run", "elbow_stp"], installed["work"], installed["env"])
    err = bad.stderr.strip().splitlines()
    assert bad.returncode == 2 and len(err) == 1 and "elbow_step" in err[0] and "hydrosim list" in err[0]


def test_list_names_the_bundled_scenarios(installed):
    proc = _run(["hydrosim", "list"], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    listed = {line.split()[0] for line in proc.stdout.splitlines() if line.startswith("  ")}
    assert listed == set(BUNDLED)
    folders = [Path(line.rstrip(":").rpartition(", in ")[2]) for line in proc.stdout.splitlines()
               if line.startswith("bundled ")]
    assert len(folders) == 2 and all(f.resolve().is_relative_to(installed["env_dir"]) for f in folders)


def test_quick_report(installed):
    out = installed["work"] / "report"
    proc = _run(["hydrosim", "report", "--quick", "--out", out], installed["work"], installed["env"])
    try:
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert (out / "report.md").stat().st_size > 1000
        claims = json.loads((out / "claims.json").read_text())["claims"]
        assert len(claims) >= 5
        used = {s for c in claims.values() for s in c["scenarios"]}
        assert used and all((ROOT / s).is_file() for s in used), used  # named as in the repository
    finally:
        shutil.rmtree(out / "recordings", ignore_errors=True)  # large; not kept in pytest's temp dirs


def test_gym_make_finds_the_environments_without_an_import(installed):
    """Gymnasium 1.4 loads no plugin entry points: the module-qualified id is the form it supports
    (hydrosim/envs/registration.py); nothing of hydrosim is imported before ``make``."""
    code = ("import sys, gymnasium as gym\n"
            "assert 'hydrosim' not in sys.modules\n"
            "env = gym.make('hydrosim.envs:hydrosim/ElbowTracking-v0', overrides={'duration': 0.01})\n"
            "obs, _ = env.reset(seed=0)\n"
            "venv = gym.make_vec('hydrosim.envs:hydrosim/ElbowTracking-v0', 2, vectorization_mode='vector_entry_point',"
            " overrides={'duration': 0.01})\n"
            "vobs, _ = venv.reset(seed=0)\n"
            "import hydrosim.envs\n"
            "print(hydrosim.envs.__file__, env.spec.max_episode_steps, obs.shape, vobs.shape,"
            " (vobs[0] == obs).all())\n")
    proc = _run([installed["py"], "-I", "-c", code], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    path, steps, *rest = proc.stdout.split()
    assert Path(path).resolve().is_relative_to(installed["env_dir"])
    assert steps == "8000" and rest == ["(4,)", "(2,", "4)", "True"]
