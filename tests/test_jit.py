"""Tests of controllers.jit: the compiled-code cache is keyed per compiled unit on the sources it is built from,
deletes only what it made, and survives a corrupt entry."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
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
def test_a_first_run_says_it_compiles_and_a_corrupt_entry_is_recompiled_to_the_same_numbers(tmp_path):
    """On a cache holding only the valve-cylinder kernel (copied from this process's), ``hydrosim run`` says on
    one line that it compiles the rest, and how long it took, and its simulated-time line does not count it. Then
    the kernel's entry is truncated: the next run says so on one line, compiles that unit again and writes the
    same trace."""
    import pyarrow.parquet as pq

    from hydrosim.core.hydraulics import jit_kernel

    jit_kernel()  # this process's cache of the unit exists
    src = Path(jit.cache_dir("hydrosim.core.hydraulics.kernel"))
    dst = tmp_path / "cache" / src.name
    shutil.copytree(src, dst)
    env = {**os.environ, "HYDROSIM_CACHE_DIR": str(tmp_path / "cache")}

    def run(out):
        proc = subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", "elbow_hydraulic_sine", "--set",
                               "duration=0.05", "--no-record", "--out", str(tmp_path / out)], env=env,
                              capture_output=True, text=True, timeout=900, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        return proc, pq.read_table(tmp_path / out / "trace.parquet").column("elbow/p1").to_numpy()

    first, p1 = run("a")
    lines = first.stderr.splitlines()
    assert lines[0].startswith("compiling the pipeline, once: ") and lines[1].startswith("compiled in "), lines
    compile_s = float(lines[1].split()[2])
    simulated_in = float(first.stdout.split(" s simulated in ")[1].split()[0])
    assert simulated_in < compile_s / 5  # the compile is not counted as simulation
    again, p1_again = run("b")
    assert "compil" not in again.stderr and (p1_again == p1).all()  # loaded from the cache
    for nbc in dst.rglob("*.nbc"):
        nbc.write_bytes(nbc.read_bytes()[: 100])
    broken, p1_broken = run("c")
    assert broken.stderr.count("could not be read (truncated or corrupt)") == 1, broken.stderr
    assert (p1_broken == p1).all()
