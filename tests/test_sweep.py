"""Sweeps: case generation, the executors give the same table, resume, failing cases, bad sweep files."""

from __future__ import annotations

import multiprocessing
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from tests_support import NoGains

from controllers.base import Controller
from hydrosim.errors import InputError
from hydrosim.studies.sweep import (
    SweepInterrupted,
    batches,
    build_case_scenario,
    default_workers,
    load_sweep,
    main,
    read_results,
    run_sweep,
    set_key_path,
    summary_markdown,
    write_report,
)

ROOT = Path(__file__).resolve().parents[1]
SINE = (ROOT / "scenarios" / "paper_spo_sine.toml").as_posix()

SMALL = f"""
name = "small"
scenario = "{SINE}"
joint = "link"
controllers = ["smcspo", "pdsmcspo"]
seed = 7
samples = 3
[overrides]
"duration" = 0.3
[grid]
"joints.link.gains.lam" = [20.0, 30.0]
[mc."plant.J"]
dist = "uniform"
low = 0.7
high = 1.3
[mc."joints.link.disturbance.terms.1.omega"]
dist = "log-uniform"
low = 1.0
high = 10.0
"""


class ExplodingController(Controller):
    """A controller whose constructor raises (imported by the workers as ``test_sweep:ExplodingController``)."""

    name = "exploding"
    Gains = NoGains

    def __init__(self, gains=None, dt=0.0):
        raise ValueError("exploding constructor")

    def reset(self, t0, y0, y_dot0=0.0):  # pragma: no cover
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):  # pragma: no cover
        return 0.0


class CrashingController(ExplodingController):
    """Kills its worker process (as a crash in native code would)."""

    def __init__(self, gains=None, dt=0.0):
        os._exit(3)


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("sweep") / "small.toml", SMALL)


@pytest.fixture(scope="module")
def pool_run(small, tmp_path_factory):
    """The small sweep through the default process pool on 2 workers."""
    out = tmp_path_factory.mktemp("pool") / "out"
    res = run_sweep(small, workers=2, out=out)
    return res, pq.read_table(out / "results.parquet")


def forkserver_pool(n=2) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("forkserver"))


# ------------------------------------------------------------------------------------------------------
# Cases, without running anything


def test_cases_are_the_grid_times_the_draws_times_the_controllers(small):
    spec = load_sweep(small)
    cases = spec.cases()
    assert spec.n_cases == len(cases) == 2 * 3 * 2
    assert [c.label for c in cases[:4]] == ["smcspo", "pdsmcspo", "smcspo", "pdsmcspo"]
    assert [c.grid_point for c in cases] == [0] * 6 + [1] * 6
    assert [c.draw for c in cases[:6]] == [0, 0, 1, 1, 2, 2]
    # draws: default_rng(seed), the [mc] axes in file order, one vector of `samples` each
    rng = np.random.default_rng(7)
    J = rng.uniform(0.7, 1.3, 3)
    omega = np.exp(rng.uniform(np.log(1.0), np.log(10.0), 3))
    for c in cases:
        assert c.values["plant.J"] == J[c.draw] and c.values["joints.link.disturbance.terms.1.omega"] == omega[c.draw]
        assert all(type(v) is float for v in c.values.values())
        assert list(c.values) == ["joints.link.gains.lam", "plant.J", "joints.link.disturbance.terms.1.omega"]
    assert len({c.id for c in cases}) == len(cases)
    assert [c.id for c in load_sweep(small).cases()] == [c.id for c in cases]  # reproducible
    other = write(small.with_name("other_seed.toml"), SMALL.replace("seed = 7", "seed = 8"))
    assert not {c.id for c in load_sweep(other).cases()} & {c.id for c in cases}


def test_gain_axes_address_the_running_controller_and_plant_axes_only_the_plant(tmp_path):
    path = write(tmp_path / "m.toml", SMALL.replace('controllers = ["smcspo", "pdsmcspo"]',
                                                    'controllers = ["smcspo", "pdsmcspo"]\nmatched = true'))
    spec = load_sweep(path)
    cases = [c for c in spec.cases() if c.draw == 1 and c.grid_point == 0]
    sc = {c.label: build_case_scenario(c.payload(spec)) for c in cases}
    assert set(sc) == {"smcspo", "pdsmcspo", "smcspo_matched"}
    J = cases[0].values["plant.J"]
    for label, s in sc.items():
        g = s.joint("link").gains
        assert s.plant_params["J"] == J and s.duration == 0.3
        assert g.J == 1.0 and g.B == 0.0  # the laws keep their nominal plant
        assert s.joint("link").controller == ("pdsmcspo" if label == "pdsmcspo" else "smcspo")
    assert sc["smcspo"].joint("link").gains.lam == 20.0
    pd = sc["pdsmcspo"].joint("link").gains
    assert pd.lam == 20.0 and pd.kd == 0.5  # gains_for.pdsmcspo, with the axis applied after the swap
    m = sc["smcspo_matched"].joint("link").gains
    assert m.K == pytest.approx(pd.K / pd.kd) and m.c == pytest.approx(pd.kp / pd.kd) and m.k1 == pd.k1


def test_overrides_and_gains_for_axes_apply_after_the_swap(tmp_path):
    text = f"""
name = "gains_for"
scenario = "{SINE}"
joint = "link"
controllers = ["smcspo", "pdsmcspo"]
matched = true
[overrides]
"joints.link.gains.eps_c" = 2.0          # every law's gains (the scenario's smcspo, and pdsmcspo's gains_for)
[grid]
"joints.link.gains_for.pdsmcspo.kd" = [0.25]   # PDSMCSPO's kd only
"joints.link.gains_for.smcspo.lam" = [25.0]    # SMCSPO (the scenario's own controller) only
"""
    spec = load_sweep(write(tmp_path / "gf.toml", text))
    sc = {c.label: build_case_scenario(c.payload(spec)) for c in spec.cases()}
    smc, pd, m = (sc[k].joint("link").gains for k in ("smcspo", "pdsmcspo", "smcspo_matched"))
    assert smc.eps_c == 2.0 and smc.lam == 25.0
    assert pd.eps_c == 2.0 and pd.kd == 0.25 and pd.lam == 30.0
    assert m.eps_c == pytest.approx(2.0 / 0.25) and m.K == pytest.approx(pd.K / 0.25)


def test_key_paths_may_index_arrays():
    doc = {"joints": {"link": {"disturbance": {"kind": "sum", "terms": [{"value": 1.0}, {"amplitude": 2.0}]}}}}
    set_key_path(doc, "joints.link.disturbance.terms.1.amplitude", 5.0, "s")
    set_key_path(doc, "plant.J", 2.0, "s")
    assert doc["joints"]["link"]["disturbance"]["terms"][1] == {"amplitude": 5.0} and doc["plant"] == {"J": 2.0}
    with pytest.raises(InputError, match=r"terms\.2: expected an array index 0\.\.1"):
        set_key_path(doc, "joints.link.disturbance.terms.2.amplitude", 5.0, "s")


@pytest.mark.parametrize("name, cases, labels", [
    ("mismatch_mc", 600, ["smcspo", "pdsmcspo", "smcspo_matched"]),
    ("lambda_grid", 18, ["smcspo", "pdsmcspo", "smcspo_matched"]),
])
def test_bundled_sweeps_validate(name, cases, labels):
    spec = load_sweep(ROOT / "scenarios" / "sweeps" / f"{name}.toml")
    assert spec.n_cases == cases and [lab for lab, _, _ in spec.labels] == labels


# ------------------------------------------------------------------------------------------------------
# Running


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_results_as_the_process_pool(pool_run, small, tmp_path):
    from dask.distributed import LocalCluster

    res, pool_table = pool_run
    assert res.ran == 12 and res.counts == {"complete": 12}
    assert pool_table.column("case").to_pylist() == list(range(12))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run_sweep(small, scheduler=cluster.scheduler_address, out=tmp_path / "dask", report=False)
    dask_table = pq.read_table(tmp_path / "dask" / "results.parquet")
    assert dask_table.equals(pool_table, check_metadata=True)
    run_sweep(small, dask_local=2, out=tmp_path / "dask_local", report=False)  # the --dask-local branch
    assert pq.read_table(tmp_path / "dask_local" / "results.parquet").equals(pool_table, check_metadata=True)
    run_sweep(small, workers=1, out=tmp_path / "one", report=False)
    assert pq.read_table(tmp_path / "one" / "results.parquet").equals(pool_table, check_metadata=True)


class _Wrapped(Future):
    def __init__(self, owner):
        super().__init__()
        self.owner = owner

    def result(self, timeout=None):
        owner = self.owner
        if owner.stop_after is not None and owner.delivered >= owner.stop_after and not owner.stopped:
            owner.stopped = True
            raise KeyboardInterrupt  # as if Ctrl-C arrived while the sweep waits for this result
        owner.delivered += 1
        return super().result(timeout)


class CountingExecutor(Executor):
    """Counts the cases submitted; with ``stop_after`` k, raises KeyboardInterrupt at the (k+1)-th result."""

    def __init__(self, inner: Executor, stop_after: int | None = None):
        self.inner, self.stop_after = inner, stop_after
        self.submitted = self.delivered = 0
        self.stopped = False

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        outer = _Wrapped(self)
        inner = self.inner.submit(fn, *args, **kwargs)

        def relay(f):
            if f.cancelled():
                outer.cancel()
                outer.set_running_or_notify_cancel()
            elif f.exception() is not None:
                outer.set_exception(f.exception())
            else:
                outer.set_result(f.result())

        inner.add_done_callback(relay)
        return outer


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_resume_after_an_interrupted_sweep_runs_only_the_missing_cases(pool_run, small, tmp_path):
    _, full = pool_run
    out = tmp_path / "out"
    with forkserver_pool() as inner:
        with pytest.raises(SweepInterrupted) as info:
            run_sweep(small, out=out, executor=CountingExecutor(inner, stop_after=4))
        inner.shutdown(wait=True, cancel_futures=True)
    partial = pq.read_table(out / "results.parquet")
    n = partial.num_rows
    assert 4 <= n < 12 and info.value.done == n and info.value.total == 12
    assert not (out / "summary.md").exists()
    by_id = {r["case_id"]: r for r in full.to_pylist()}
    assert all(r == by_id[r["case_id"]] for r in partial.to_pylist())  # finished cases kept as they were

    with forkserver_pool() as inner:
        counter = CountingExecutor(inner)
        res = run_sweep(small, out=out, resume=True, executor=counter, report=False)
    assert res.ran == 12 - n and res.skipped == n
    assert counter.submitted == len(batches(list(range(12 - n)), 2, default_workers()))  # the rest, in batches
    assert pq.read_table(out / "results.parquet").equals(full, check_metadata=True)
    with forkserver_pool() as inner:  # everything done: nothing runs, nothing changes
        counter = CountingExecutor(inner)
        again = run_sweep(small, out=out, resume=True, executor=counter, report=False)
    assert again.ran == 0 and again.skipped == 12 and counter.submitted == 0
    assert pq.read_table(out / "results.parquet").equals(full, check_metadata=True)


@pytest.mark.slow
@pytest.mark.parametrize("signum, group", [(signal.SIGINT, True), (signal.SIGTERM, False)], ids=["ctrl-c", "sigterm"])
def test_a_signal_keeps_the_finished_cases_and_exits_128_plus_it(signum, group, tmp_path):
    path = write(tmp_path / "long.toml", SMALL.replace('"duration" = 0.3', '"duration" = 3.0')
                 .replace("samples = 3", "samples = 10"))  # 40 cases of about 0.1 s
    out = tmp_path / "out"
    code = "import sys; from hydrosim.studies.sweep import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, str(path), "--workers", "2", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    err: list[str] = []
    four_done = threading.Event()

    def read_stderr() -> None:  # sets four_done when the progress bar shows 4 cases finished
        for ch in iter(lambda: proc.stderr.read(1), ""):
            err.append(ch)
            if ch == "/" and any(int(m) >= 4 for m in re.findall(r"\| *(\d+)/$", "".join(err[-40:]))):
                four_done.set()
        four_done.set()  # the stream ended: the process is gone, the assertions below say how

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    assert four_done.wait(timeout=60), "the sweep did not finish 4 cases within 60 s"
    if group:
        os.killpg(proc.pid, signum)  # what a terminal's Ctrl-C does: the whole process group
    else:
        os.kill(proc.pid, signum)  # what a job scheduler does: the parent only
    assert proc.wait(timeout=60) == 128 + signum
    reader.join(timeout=10)
    assert f"interrupted ({signal.Signals(signum).name})" in "".join(err) and "--resume" in "".join(err)
    n = pq.read_table(out / "results.parquet").num_rows
    assert 4 <= n < 40
    res = run_sweep(path, out=out, resume=True, workers=2, report=False)
    assert res.ran == 40 - n and res.counts == {"complete": 40}


def test_failing_cases_are_recorded_and_the_sweep_goes_on(tmp_path):
    text = f"""
name = "failing"
scenario = "{SINE}"
joint = "link"
controllers = ["smcspo", "tests_support:RaisingController", "test_sweep:ExplodingController"]
seed = 3
samples = 4
[overrides]
"duration" = 0.5
[mc."plant.J"]          # some draws are negative: the loader rejects those cases
dist = "normal"
mean = 0.3
sigma = 0.5
"""
    draws = np.random.default_rng(3).normal(0.3, 0.5, 4)
    assert (draws <= 0).any() and (draws > 0).any()
    res = run_sweep(write(tmp_path / "failing.toml", text), workers=2, out=tmp_path / "out", allow_code=True)
    rows = read_results(tmp_path / "out" / "results.parquet")[0].to_pylist()
    assert len(rows) == 12 and res.ran == 12
    for r in rows:
        if r["plant.J"] <= 0:
            assert r["status"] == "invalid" and "plant.J" in r["error"], r
        elif r["controller"] == "smcspo":
            assert r["status"] == "complete" and r["error"] is None and r["rms_error"] > 0
        elif r["controller"] == "tests_support:RaisingController":
            assert r["status"] == "failed" and "deliberate failure" in r["error"] and r["t_end"] < 0.5
        else:
            # a class that cannot be built is bad input of the case (as `hydrosim run` says: exit 2)
            assert r["status"] == "invalid" and r["error"].endswith(
                "joints.link.controller: cannot build controller test_sweep:ExplodingController: "
                "ValueError: exploding constructor"), r
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "## Failed cases" in summary and "failures: 4 (failed" in summary


def test_a_case_that_kills_its_worker_is_isolated_and_the_others_complete(tmp_path):
    text = (SMALL.replace('"pdsmcspo"]', '"test_sweep:CrashingController"]')
            .replace('[grid]\n"joints.link.gains.lam" = [20.0, 30.0]\n', ""))
    res = run_sweep(write(tmp_path / "crash.toml", text), workers=2, out=tmp_path / "out", report=False,
                    allow_code=True)
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert res.ran == 6 and res.counts == {"complete": 3, "crashed": 3}
    assert all((r["status"] == "complete") == (r["controller"] == "smcspo") for r in rows)
    assert all("died" in r["error"] for r in rows if r["status"] == "crashed")


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_summary_and_plots_are_pure_functions_of_the_results(pool_run, tmp_path):
    res, table = pool_run
    summary = (res.out / "summary.md").read_text()
    table2, meta = read_results(res.out / "results.parquet")
    assert summary == summary_markdown(table2, meta)
    for label in ("smcspo", "pdsmcspo"):
        assert f"## {label}\n\n6 cases, 6 complete, failures: 0." in summary
    assert "| rms_error | " in summary and "| `joints.link.gains.lam` |" in summary
    plots = sorted(p.name for p in (res.out / "plots").iterdir())
    assert plots == ["max_abs_error.png", "rms_error.png", "u_peak.png", "u_total_variation_per_s.png"]
    assert all((res.out / "plots" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in plots)
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(res.out / "results.parquet", copy / "results.parquet")
    write_report(copy)
    assert (copy / "summary.md").read_text() == summary
    assert sorted(p.name for p in (copy / "plots").iterdir()) == plots


# ------------------------------------------------------------------------------------------------------
# Bad input: exit 2, one line naming the file and the key


BAD = [
    ("unknown_top_key", SMALL.replace("seed = 7", "sed = 7"),
     r"sed: unknown key \(did you mean 'seed'\?\)"),
    ("unknown_grid_path", SMALL.replace('"joints.link.gains.lam"', '"joints.link.gains.lamda"'),
     r'grid\."joints\.link\.gains\.lamda": smcspo: .*paper_spo_sine\.toml: joints\.link\.gains\.lamda: unknown gain'),
    ("unknown_mc_path", SMALL.replace('[mc."plant.J"]', '[mc."plant.JJ"]'),
     r'mc\."plant\.JJ": smcspo: .*plant\.JJ: unknown key \(did you mean \'J\'\?\)'),
    ("unknown_override", SMALL.replace('"duration" = 0.3', '"durtion" = 0.3'),
     r'overrides\."durtion": .*durtion: unknown key \(did you mean \'duration\'\?\)'),
    ("empty_axis", SMALL.replace("[20.0, 30.0]", "[]"),
     r'grid\."joints\.link\.gains\.lam": expected at least one value \(the axis is empty\)'),
    ("bad_gain_value", SMALL.replace("[20.0, 30.0]", "[20.0, -1.0]"),
     r'grid\."joints\.link\.gains\.lam": smcspo: .*joints\.link\.gains\.lam: '),
    ("bad_distribution", SMALL.replace('dist = "uniform"', 'dist = "gauss"'),
     r'mc\."plant\.J"\.dist: unknown distribution \'gauss\''),
    ("low_not_below_high", SMALL.replace("low = 0.7", "low = 1.3"),
     r'mc\."plant\.J"\.high: expected high > low, got low = 1\.3, high = 1\.3'),
    ("sigma_not_positive", SMALL.replace('dist = "uniform"\nlow = 0.7\nhigh = 1.3',
                                         'dist = "normal"\nmean = 1.0\nsigma = 0.0'),
     r'mc\."plant\.J"\.sigma: expected sigma > 0'),
    ("normal_with_uniform_keys", SMALL.replace('dist = "uniform"', 'dist = "normal"'),
     r'mc\."plant\.J"\.low: unknown key'),
    ("loguniform_low_not_positive", SMALL.replace("low = 1.0\nhigh = 10.0", "low = 0.0\nhigh = 10.0"),
     r'mc\."joints\.link\.disturbance\.terms\.1\.omega"\.low: expected low > 0'),
    ("unknown_controller", SMALL.replace('"pdsmcspo"]', '"pdsmcpso"]'),
     r"controllers\[1\]: unknown controller 'pdsmcpso' \(did you mean 'pdsmcspo'\?\)"),
    ("unknown_metric", SMALL.replace("seed = 7", 'seed = 7\nmetrics = ["rms_eror"]'),
     r"metrics\[0\]: unknown metric 'rms_eror' \(did you mean 'rms_error'\?\)"),
    ("missing_samples", SMALL.replace("samples = 3\n", ""), r"samples: missing value"),
    ("array_index_out_of_range", SMALL.replace("terms.1.omega", "terms.5.omega"),
     r'mc\."joints\.link\.disturbance\.terms\.5\.omega": smcspo: .*terms\.5: expected an array index 0\.\.2'),
    ("unknown_joint", SMALL.replace('joint = "link"', 'joint = "elbow"'), r"joint: unknown joint of the base"),
    ("controller_as_axis", SMALL.replace('"duration" = 0.3', '"duration" = 0.3\n"joints.link.controller" = "pid"'),
     r'overrides\."joints\.link\.controller": the joint\'s controller is set by `controllers`'),
    ("mixed_grid_types", SMALL.replace("[20.0, 30.0]", '[20.0, "x"]'),
     r'grid\."joints\.link\.gains\.lam": expected values of one type'),
    ("missing_scenario", SMALL.replace(SINE, "nowhere.toml"), r"scenario: cannot read the base scenario"),
]


@pytest.mark.parametrize("text, message", [(t, m) for _, t, m in BAD], ids=[i for i, _, _ in BAD])
def test_a_bad_sweep_file_exits_2_naming_the_key(text, message, tmp_path, capsys):
    path = write(tmp_path / "bad.toml", text)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {path}: "), err
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, message", [
    (["--workers", "0"], r"error: --workers: expected a whole number >= 1"),
    (["--workers", "2", "--dask-local", "2"], r"error: --workers: sets the process pool's size"),
    (["--scheduler", "tcp://x:1", "--dask-local", "2"], r"not allowed with argument"),
])
def test_bad_options_exit_2(argv, message, small, capsys):
    assert main([str(small), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(message, err), err


def test_hydrosim_cli_sweep_exits_2_on_a_bad_file(tmp_path, capsys):
    from hydrosim import cli

    path = write(tmp_path / "bad.toml", SMALL.replace("[20.0, 30.0]", "[]"))
    assert cli.main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'grid."joints.link.gains.lam": expected at least one value' in err
