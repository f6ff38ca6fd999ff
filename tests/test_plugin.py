"""The valve-cylinder as a MuJoCo actuator plugin (hydrosim.plugin, docs/plugin.md), driven by plain MuJoCo.

- the plugin's boom (models/boom/boom.xml) under mj_step against hydrosim's own ValveCylinder driving a twin
  model (a <general> actuator on the same tendon, force = ValveCylinder.force): bit-identical pressures,
  spool and angle over a run with saturation, reversals and an end-stop hit;
- mujoco.rollout on 2 threads == 1 thread == serial mj_step (bitwise); mujoco.batch == mj_step;
- bad config attributes: the compile fails with a message naming the key and what was expected;
- errors inside the callbacks (NaN command, changed timestep, RK4) set the status slot, the process goes on;
- a header whose mjpPlugin differs is refused with one line naming the MuJoCo version.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

if os.environ.get("HYDROSIM_NO_JIT"):
    pytest.skip("the plugin runs the compiled kernel: HYDROSIM_NO_JIT is set", allow_module_level=True)

import hydrosim.plugin as hp  # noqa: E402
from hydrosim.core.hydraulics import ValveCylinder  # noqa: E402
from hydrosim.core.hydraulics.kernel import STATE_SLOTS  # noqa: E402
from hydrosim.plugin import layout  # noqa: E402

BOOM = Path(__file__).resolve().parents[1] / "models" / "boom" / "boom.xml"
RETRACTED, Y0, LOAD = 0.63, 0.234763, 7000.0   # the boom's config attributes (models/boom/boom.xml)


def boom():
    m = mujoco.MjModel.from_xml_path(str(BOOM))
    return m, mujoco.MjData(m)


def twin():
    """The boom with a plain force actuator on the tendon instead of the plugin (no plugin in it)."""
    xml = BOOM.read_text()
    xml = re.sub(r"<extension>.*?</extension>", "", xml, flags=re.S)
    xml = re.sub(r"<plugin name=\"hydraulics\"[^>]*/>", "", xml)
    xml = re.sub(r"<plugin name=\"cylinder\"[^>]*/>",
                 '<general name="cylinder" tendon="cylinder" gainprm="1" biasprm="0 0 0"/>', xml)
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nplugin == 0 and m.nu == 1
    return m, mujoco.MjData(m)


def commands(n: int, seed: int = 0) -> np.ndarray:
    """Spool commands: steps of random size (some beyond the spool limit), held 50-300 ms."""
    rng = np.random.default_rng(seed)
    out, k = np.zeros(n), 0
    while k < n:
        hold = int(rng.integers(50, 300))
        out[k:k + hold] = rng.uniform(-1.3, 1.3)
        k += hold
    return out


def test_plugin_is_bit_identical_to_hydrosims_valve_cylinder():
    m, d = boom()
    mt, dt_ = twin()
    cyl = ValveCylinder(hp.params_from_config({"size": "elbow", "supply_pressure": "210e5"})[0], Y0,
                        load_force=LOAD)
    dt = m.opt.timestep
    u = commands(4000)
    sens = m.sensor("hydraulics").adr[0]
    ns = len(hp.SENSOR_NAMES)
    worst = dict(q=0.0, p1=0.0, p2=0.0, x=0.0)
    hits = 0
    for k in range(len(u)):
        d.ctrl[0] = u[k]
        mujoco.mj_step(m, d)
        mujoco.mj_step1(mt, dt_)
        y, v = dt_.actuator_length[0] - RETRACTED, dt_.actuator_velocity[0]
        cyl.step(dt, y, v, u[k])
        dt_.ctrl[0] = cyl.force(y, v)
        mujoco.mj_step2(mt, dt_)
        s = d.plugin_state
        x, _, p1, p2 = cyl.state
        worst["q"] = max(worst["q"], abs(d.qpos[0] - dt_.qpos[0]))
        worst["p1"] = max(worst["p1"], abs(s[STATE_SLOTS["p1"]] - p1))
        worst["p2"] = max(worst["p2"], abs(s[STATE_SLOTS["p2"]] - p2))
        worst["x"] = max(worst["x"], abs(s[STATE_SLOTS["spool"]] - x))
        hits = int(s[STATE_SLOTS["stop_hits"]])
    assert worst == dict(q=0.0, p1=0.0, p2=0.0, x=0.0), worst
    # the run is not trivial: it saturated the spool, hit an end stop and moved the boom both ways
    counts = cyl.counts
    assert counts.saturated_steps > 100 and counts.stop_hits >= 1 and hits == counts.stop_hits
    assert np.ptp([d.qpos[0], dt_.qpos[0]]) == 0.0
    # the sensor reads the state at the start of the last step (MuJoCo's convention for sensors after mj_step)
    mujoco.mj_forward(m, d)
    assert list(d.sensordata[sens:sens + ns - 1]) == [d.plugin_state[STATE_SLOTS[n]] for n in hp.SENSOR_NAMES[:-1]]
    assert d.sensordata[sens + ns - 1] == 0.0


def test_mj_forward_does_not_advance_the_hydraulics():
    m, d = boom()
    d.ctrl[0] = 0.5
    mujoco.mj_step(m, d)
    before = d.plugin_state.copy()
    for _ in range(3):
        mujoco.mj_forward(m, d)
    assert np.array_equal(before, d.plugin_state)
    mujoco.mj_resetData(m, d)
    fresh = mujoco.MjData(m)
    assert np.array_equal(d.plugin_state, fresh.plugin_state)


def test_rollout_two_threads_equals_one_thread_and_serial_steps():
    from mujoco import rollout

    m, d = boom()
    nroll, nstep = 4, 600
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    init = np.zeros((nroll, mujoco.mj_stateSize(m, spec)))
    for r in range(nroll):
        d.qpos[0] = 0.1 * r
        mujoco.mj_getState(m, d, init[r], spec)
    ctrl = np.stack([commands(nstep, seed=r) for r in range(nroll)])[:, :, None]
    one, sens1 = rollout.rollout(m, [mujoco.MjData(m)], init, ctrl)
    two, sens2 = rollout.rollout(m, [mujoco.MjData(m) for _ in range(2)], init, ctrl)
    assert np.array_equal(one, two) and np.array_equal(sens1, sens2)
    ref = np.zeros_like(one)
    for r in range(nroll):
        dd = mujoco.MjData(m)
        mujoco.mj_setState(m, dd, init[r], spec)
        for k in range(nstep):
            dd.ctrl[0] = ctrl[r, k, 0]
            mujoco.mj_step(m, dd)
            mujoco.mj_getState(m, dd, ref[r, k], spec)
    assert np.array_equal(one, ref)
    # the pressures moved (the plugin state is part of the rolled-out state)
    p1 = one[:, :, -hp.N_STATE + STATE_SLOTS["p1"]]
    assert np.ptp(p1) > 10e5


def test_batch_equals_mj_step():
    batch = pytest.importorskip("mujoco.batch")
    m, _ = boom()
    b = batch.Batch(m, nsim=2, nthread=2)
    b.reset()
    ctrl = np.stack([commands(400, seed=5), commands(400, seed=6)])[:, :, None]
    out = b.rollout(400, control=ctrl, record=["qpos", "plugin_state"])
    for r in range(2):
        d = mujoco.MjData(m)
        qs, ps = [], []
        for k in range(400):
            d.ctrl[0] = ctrl[r, k, 0]
            mujoco.mj_step(m, d)
            qs.append(d.qpos.copy())
            ps.append(d.plugin_state.copy())
        assert np.array_equal(np.array(qs), out["qpos"][r])
        assert np.array_equal(np.array(ps), out["plugin_state"][r])


@pytest.mark.parametrize("key, value, expected", [
    ("supply_pressure", "-5", "supply_pressure: expected > tank_pressure"),
    ("supply_pressure", "abc", "supply_pressure: expected a finite number, got 'abc'"),
    ("size", "huge", "size: expected 'elbow' or 'shoulder', got 'huge'"),
    ("initial_position", "0.9", "initial_position: expected 0 <= initial_position <= stroke (0.47 m)"),
    ("bore_diameter", "0.063", "rod_diameter: expected with bore_diameter"),
])
def test_bad_config_attribute_gives_a_clear_compile_error(key, value, expected):
    xml = re.sub(rf'<config key="{key}" value="[^"]*"/>', "", BOOM.read_text())
    xml = xml.replace('<instance name="boom_cylinder">',
                      f'<instance name="boom_cylinder"><config key="{key}" value="{value}"/>')
    with pytest.raises(ValueError) as info:
        mujoco.MjModel.from_xml_string(xml)
    assert f"hydrosim.valve_cylinder instance 'boom_cylinder': {expected}" in str(info.value)
    assert expected in hp.last_error()


def test_a_model_edited_through_mjspec_runs_the_plugin():
    m, d = boom()
    spec = mujoco.MjSpec.from_file(str(BOOM))
    ms = spec.compile()
    ds = mujoco.MjData(ms)
    for dd in (d, ds):
        dd.ctrl[0] = 0.2
    mujoco.mj_step(m, d, 300)
    mujoco.mj_step(ms, ds, 300)
    assert np.array_equal(d.plugin_state, ds.plugin_state) and d.qpos[0] == ds.qpos[0] > 0.05


def test_unknown_attribute_and_a_bad_transmission_are_refused():
    xml = BOOM.read_text().replace('key="supply_pressure"', 'key="suply_pressure"')
    with pytest.raises(ValueError, match="unrecognized attribute 'plugin:suply_pressure'"):
        mujoco.MjModel.from_xml_string(xml)
    spec = mujoco.MjSpec.from_file(str(BOOM))
    spec.actuator("cylinder").gear[0] = 2.0
    with pytest.raises(ValueError, match="gear: expected 1"):
        spec.compile()


def test_errors_in_callbacks_set_the_status_and_the_process_goes_on():
    m, d = boom()
    d.ctrl[0] = 0.2
    mujoco.mj_step(m, d, 10)
    d.ctrl[0] = np.nan
    before = d.plugin_state[:hp.STATUS].copy()
    mujoco.mj_step(m, d)   # MuJoCo warns (BADCTRL); the plugin skips the step and sets status 2
    assert d.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number >= 1 and d.plugin_state[hp.STATUS] == 2
    assert np.array_equal(before, d.plugin_state[:hp.STATUS])  # the step was skipped
    m2, d2 = boom()
    m2.opt.timestep = 0.002
    mujoco.mj_step(m2, d2)
    assert d2.plugin_state[hp.STATUS] == 3 and "timestep" in hp.STATUS_CODES[3]
    m3, d3 = boom()
    m3.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    frozen = d3.plugin_state[:hp.STATUS].copy()
    mujoco.mj_step(m3, d3)
    assert d3.plugin_state[hp.STATUS] == 4 and np.array_equal(frozen, d3.plugin_state[:hp.STATUS])
    mujoco.mj_resetData(m3, d3)
    assert d3.plugin_state[hp.STATUS] == 0


def test_a_different_header_is_refused_with_one_line(tmp_path, monkeypatch):
    header = (layout.include_dir() / "mjplugin.h").read_text()
    assert tuple(layout.parse_plugin_struct(header)) == layout.PLUGIN_FIELDS
    # a MuJoCo whose mjpPlugin has one more field, or whose header is another version than its library
    (tmp_path / "mjplugin.h").write_text(header.replace("  int needstage;", "  int needstage;\n  int nextra;"))
    mj_h = (layout.include_dir() / "mujoco.h").read_text()
    (tmp_path / "mujoco.h").write_text(re.sub(r"#define mjVERSION_HEADER \d+", "#define mjVERSION_HEADER 3001000",
                                              mj_h))
    monkeypatch.setattr(layout, "include_dir", lambda: tmp_path)
    for check in (layout.plugin_struct, layout.check_version):
        with pytest.raises(layout.LayoutError) as info:
            check()
        message = str(info.value)
        assert "\n" not in message
        assert message.startswith(f"hydrosim.valve_cylinder refuses MuJoCo {mujoco.__version__}: ")
    assert "nextra" in str(pytest.raises(layout.LayoutError, layout.plugin_struct).value)
    assert hp.register() == hp.SLOT  # registered once per process; the checks ran before it


@pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="no display: the passive viewer needs one (docs/plugin.md)")
def test_passive_viewer_runs_the_plugin():  # pragma: no cover - needs a display
    import mujoco.viewer

    m, d = boom()
    with mujoco.viewer.launch_passive(m, d) as viewer:
        for _ in range(100):
            d.ctrl[0] = 0.3
            mujoco.mj_step(m, d)
            viewer.sync()
    assert d.plugin_state[hp.STATUS] == 0 and d.qpos[0] > 0.0


def test_the_docs_cost_block_is_generated_from_the_benchmark_results():
    import json
    import sys

    sys.path.insert(0, str(BOOM.parents[2] / "benchmarks"))
    import bench_plugin

    results = json.loads(bench_plugin.RESULTS.read_text())
    page = bench_plugin.DOC.read_text()
    start, stop = page.index(bench_plugin.BEGIN), page.index(bench_plugin.END) + len(bench_plugin.END)
    assert page[start:stop] == bench_plugin.render(results)
    # what the page says of these figures: the target (<= 1.2x the pipeline's valve step) is met, and the plugin
    # costs about what the pipeline's own valve step costs (nothing to gain by stepping the pipeline through it)
    assert results["plugin_cost_us"] > 0.0 and results["pipeline_valve_in_loop_us"] > 0.0
    assert 0.9 <= results["ratio_plugin_vs_pipeline"] <= 1.2


def test_the_docs_mjcf_snippet_is_the_boom_model():
    page = (BOOM.parents[2] / "docs" / "plugin.md").read_text()
    snippet = page[page.index("```xml") + len("```xml"):]
    snippet = snippet[:snippet.index("```")]
    model = [line.strip() for line in BOOM.read_text().splitlines()]
    lines = [line.strip() for line in snippet.splitlines() if line.strip() and line.strip() != "..."]
    assert lines and all(line in model for line in lines)
