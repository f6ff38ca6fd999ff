"""Tests of controllers.jit: the compiled-code cache is keyed per compiled unit on the sources it is built from,
deletes only what it made, and survives a corrupt entry."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controllers import jit

ROOT = Path(__file__).resolve().parents[1]
UNITS = ("controllers.kernels", "hydrosim.core.hydraulics.kernel", "hydrosim.core.pipeline")


def test_a_unit_is_built_from_what_it_imports_and_nothing_else():
    pipeline = set(jit.unit_sources("hydrosim.core.pipeline"))
    assert {"hydrosim.core.pipeline", "controllers.kernels", "controllers.law_layouts",
            "hydrosim.core.hydraulics.kernel", "hydrosim.core.hydraulics.physics"} <= pipeline
    # the command line, the studies, the outputs and the docs are not compiled into anything
    for unit in UNITS:
        assert not [m for m in jit.unit_sources(unit) if m.startswith(("hydrosim.cli", "hydrosim.studies",
                                                                       "hydrosim.outputs", "hydrosim.serve"))]
    assert "controllers.kernels" not in jit.unit_sources("hydrosim.core.hydraulics.kernel")


def _hashes(root: Path) -> dict[str, str]:
    code = f"from controllers import jit; import json; print(json.dumps({{u: jit.unit_hash(u) for u in {UNITS!r}}}))"
    out = subprocess.run([sys.executable, "-c", code], cwd=root, env={**os.environ, "PYTHONPATH": str(root)},
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_an_edit_recompiles_only_the_units_built_from_the_edited_file(tmp_path):
    for pkg in ("controllers", "hydrosim"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    before = _hashes(tmp_path)
    cli = tmp_path / "hydrosim" / "cli.py"
    cli.write_text(cli.read_text() + "\n# an edited comment\n")
    assert _hashes(tmp_path) == before  # an edit to the command line recompiles nothing
    kernels = tmp_path / "controllers" / "kernels.py"
    kernels.write_text(kernels.read_text() + "\n# an edited comment\n")
    after = _hashes(tmp_path)
    changed = {u for u in UNITS if after[u] != before[u]}
    assert changed == {"controllers.kernels", "hydrosim.core.pipeline"}  # the laws and the loop that calls them


def test_pruning_deletes_only_directories_the_cache_marked(tmp_path, monkeypatch):
    monkeypatch.setenv("HYDROSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(jit, "_opened", {})
    import numba

    prefix = f"numba-{numba.__version__}-controllers.kernels-"
    users = tmp_path / f"{prefix}users-own"  # a folder of the user's with a name like the cache's
    (users / "data").mkdir(parents=True)
    (users / "data" / "keep.txt").write_text("mine")
    old = []
    for i in range(jit.KEEP + 2):
        d = tmp_path / f"{prefix}old{i}"
        d.mkdir()
        (d / jit.MARKER).write_text("")
        os.utime(d / jit.MARKER, (1000 + i, 1000 + i))
        old.append(d)
    target = jit.cache_dir("controllers.kernels")
    assert target is not None and (Path(target) / jit.MARKER).is_file()
    assert (users / "data" / "keep.txt").read_text() == "mine"
    kept = sorted(p.name for p in old if p.exists())
    assert kept == sorted(p.name for p in old[-(jit.KEEP - 1):])  # the newest, with the current one: KEEP


def test_a_corrupt_index_is_discarded_with_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("HYDROSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(jit, "_opened", {})
    import numba

    d = tmp_path / f"numba-{numba.__version__}-controllers.kernels-{jit.unit_hash('controllers.kernels')}" / "sub"
    d.mkdir(parents=True)
    (d / "kernels._pid_law-1.py311.nbi").write_bytes(b"\x80\x04garbage, truncated")
    (d / "kernels._pid_law-1.py311.1.nbc").write_bytes(b"also garbage")
    with pytest.warns(RuntimeWarning, match="could not be read .* discarded"):
        jit.cache_dir("controllers.kernels")
    assert not list(d.glob("*.nb?"))


@pytest.mark.slow
@pytest.mark.skipif(not jit.JIT, reason="numba is off")
def test_a_run_on_a_corrupt_cache_entry_warns_recompiles_and_gives_the_same_numbers(tmp_path):
    """The valve-cylinder kernel's cache entry (copied from this process's) truncated: the next run says so on
    one line, compiles that unit again and gives the same trace as a run on the intact cache."""
    from hydrosim.core.hydraulics import jit_kernel

    jit_kernel()  # this process's cache of the unit exists
    src = Path(jit.cache_dir("hydrosim.core.hydraulics.kernel"))
    dst = tmp_path / "cache" / src.name
    shutil.copytree(src, dst)
    code = textwrap.dedent("""
        import hashlib, hydrosim
        sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.05})
        print(hashlib.md5(hydrosim.run(sc).col("elbow", "p1").tobytes()).hexdigest())
    """)
    env = {**os.environ, "HYDROSIM_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        return subprocess.run([sys.executable, "-W", "default", "-c", code], env=env, capture_output=True,
                              text=True, timeout=900)

    intact = run()
    assert intact.returncode == 0 and "corrupt" not in intact.stderr, intact.stderr
    for nbc in dst.rglob("*.nbc"):
        nbc.write_bytes(nbc.read_bytes()[: 100])
    broken = run()
    assert broken.returncode == 0, broken.stderr
    assert broken.stderr.count("could not be read (truncated or corrupt)") == 1
    assert broken.stdout == intact.stdout
