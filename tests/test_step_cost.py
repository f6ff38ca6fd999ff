"""The compiled loop's cost cuts (docs/design.md, "The loop's cost"): what each one promises, checked."""

from __future__ import annotations

import pytest

from controllers.jit import JIT
from hydrosim.core import pipeline as pl

needs_jit = pytest.mark.skipif(not JIT, reason="the compiled pipeline (numba) is off")


@needs_jit
def test_the_loop_is_compiled_without_reference_counts():
    # numba's reference counting of arrays was ~12 % of a hydraulic elbow run (~330 atomic operations per
    # physics step, perf); the loop allocates nothing, so it is compiled without it
    assert pl.advance.targetoptions.get("_nrt") is False
    assert pl.advance.targetoptions.get("nogil") is True  # and still releases the GIL for batches


def test_reference_rows_are_the_signals_values_kept_for_the_next_run():
    from dataclasses import dataclass

    import numpy as np

    from hydrosim.core import signals
    from hydrosim.core.program import reference_rows

    ref = signals.Sum((signals.SmoothStep(0.2, 2.0, time=1.0), signals.Sine(0.5, 1.0)))
    rows = reference_rows(ref, 4000, 0.002)
    expected = np.array(ref.value(np.arange(4000) * 0.002))
    assert rows.shape == (3, 4000) and np.array_equal(rows, expected)  # the same evaluation, bit for bit
    assert not rows.flags.writeable
    # an equal signal (another object) finds the kept rows; other rows are evaluated anew
    assert reference_rows(signals.Sum((signals.SmoothStep(0.2, 2.0, time=1.0), signals.Sine(0.5, 1.0))),
                          4000, 0.002) is rows
    assert reference_rows(ref, 4000, 0.001) is not rows

    @dataclass  # eq without frozen: unhashable, so evaluated each time
    class Ramp2(signals.Signal):
        slope: float

        def value(self, t):
            t = np.asarray(t, dtype=float)
            return self.slope * t, np.full_like(t, self.slope), np.zeros_like(t)

    r = Ramp2(2.0)
    a, b = reference_rows(r, 10, 0.1), reference_rows(r, 10, 0.1)
    assert a is not b and np.array_equal(a[0], 2.0 * np.arange(10) * 0.1)


def test_a_run_fills_the_arrays_it_did_not_zero():
    import numpy as np

    import hydrosim
    from hydrosim.core.simulation import Simulation

    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.2})
    sim = Simulation(sc)
    trace = sim.run()
    prog = sim.program
    # the body poses (np.empty) are MuJoCo's xpos/xquat of every row: a quaternion has unit norm in each row
    assert np.allclose(np.linalg.norm(trace.body_quat, axis=-1), 1.0, atol=1e-9)
    assert prog.BPOS.shape[0] == len(trace) == prog.n_rows
    # and the last row's poses are those MuJoCo had at the start of that row's step: recompute by replaying q
    import mujoco

    d = mujoco.MjData(sim.model)
    d.qpos[:] = sim.data.qpos  # any state works for the check below: poses follow q through mj_kinematics
    for j in sc.joints:
        d.qpos[sim.model.joint(j.name).qposadr[0]] = trace.col(j.name, "q")[-1]
    mujoco.mj_kinematics(sim.model, d)
    assert np.array_equal(trace.body_pos[-1], d.xpos[1:])


def test_the_traces_disturbance_column_is_the_signal_at_the_rows_times():
    # the trace reads its disturbance column from the run's kept rows (program.reference_rows) instead of
    # evaluating the signal again: the same values, bit for bit, in the whole trace and in every streamed chunk,
    # and each trace's column its own array
    import numpy as np
    from tests_support import ELBOW_STEP

    import hydrosim
    from hydrosim.core.simulation import Simulation

    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.3, "joints.elbow.disturbance":
                                    {"kind": "sine", "amplitude": 4.0, "omega": 6.0}})
    signal = sc.joint("elbow").disturbance
    chunks = []
    trace = Simulation(sc).run(on_chunk=chunks.append, chunk_s=0.1)
    col = trace.col("elbow", "disturbance")
    assert np.array_equal(col, signal.value(trace.t)[0]) and np.ptp(col) > 1.0
    assert len(chunks) == 3 and sum(len(c) for c in chunks) == len(trace)
    for c in chunks:
        assert np.array_equal(c.col("elbow", "disturbance"), signal.value(c.t)[0])
    col[:] = 0.0  # writable, and not the kept rows: the next run's trace is unchanged
    again = Simulation(sc).run()
    assert np.array_equal(again.col("elbow", "disturbance"), signal.value(again.t)[0])
