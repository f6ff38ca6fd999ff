"""The step path's warm-up: the compiled step boundary loaded in this process before a Session's first step
(:func:`warm_step_path`; every :class:`hydrosim.session.Session` calls it when it is made)."""

from __future__ import annotations

import numpy as np

#: the warm-up's scenario: a few samples of the unit plant under SMCSPO (this step path's warm-up, and the
#: sweep's forkserver, :mod:`hydrosim.warmup`)
SCENARIO = {
    "name": "warmup",
    "duration": 0.005,
    "physics_dt": 0.001,
    "plant": {"model": "mass_damper", "J": 1.0, "B": 0.0},
    "joints": {"link": {"controller": "smcspo", "control_dt": 0.001,
                        "gains": {"lam": 30.0, "eps0": 1.0, "eps_c": 1.0, "J": 1.0, "B": 0.0},
                        "reference": {"kind": "sine", "amplitude": 1.0, "omega": 1.0}}},
}

_STEP_PATH_WARM = False


def warm_step_path(session_cls) -> None:
    """Load the compiled step boundary in this process (:func:`hydrosim.core.stepping.hold` and numba's typed
    List that carries its worlds): about 1.5 s on the first call in a process even from the on-disk cache. A
    Session does it when it is made, so its first step costs what the next ones do (a served client's first
    measurement is answered within its window). By a few samples of the unit plant with an external joint;
    nothing is written. A failure here only loses the warm-up. ``session_cls``: :class:`hydrosim.session.Session`
    (handed in: the Session module imports this one)."""
    global _STEP_PATH_WARM
    from controllers.jit import JIT

    if _STEP_PATH_WARM or not JIT:
        return
    _STEP_PATH_WARM = True
    from hydrosim.core.scenario import from_dict

    try:
        with session_cls(from_dict({**SCENARIO, "name": "warmup_step"}), ["link"], record=False) as s:
            s.reset()
            s.step(np.zeros(1), k=2)
            s.step(np.zeros(1))  # the one-sample thin path (its compiled entry: stepping.one_world)
    except Exception:  # noqa: BLE001, S110 - an optimisation: never a reason to fail the caller's session
        pass
