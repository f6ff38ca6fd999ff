"""The plugin's hot callbacks as numba ``cfunc`` (nogil, no Python at run time): nstate, nsensordata, reset,
compute (actuator force, sensor) and advance (the valve-cylinder step). docs/plugin.md describes them.

They run the project's own compiled valve-cylinder functions (:func:`hydrosim.core.hydraulics.kernel.jit_kernel`
for the step, :func:`~hydrosim.core.hydraulics.kernel.jit_force` for the force), so the plugin gives the numbers
of :class:`~hydrosim.core.hydraulics.ValveCylinder` bit for bit. The struct offsets they use are built in as
constants by :func:`build` (from :mod:`hydrosim.plugin.layout`, checked before).

Per instance, ``d->plugin_data[instance]`` points at a float64 vector made by the (Python) init callback of
:mod:`hydrosim.plugin.registration`, laid out as :data:`D_ACT` ... (header), then the kernel's constants
(``N_CONSTS``), then the reset state (``STATE_SIZE``). The plugin state is the kernel's state vector followed by
the status slot :data:`STATUS` (0 = fine; otherwise the first error's code, :data:`STATUS_CODES`).
"""

from __future__ import annotations

import numpy as np

from hydrosim.core.hydraulics.kernel import STATE_SIZE, STATE_SLOTS, jit_force, jit_kernel

# header of the per-instance data vector
D_ACT, D_STATEADR, D_SENSADR, D_RETRACTED, D_DT = 0, 1, 2, 3, 4
D_HEADER = 8
#: the plugin state: the kernel's state (STATE_SIZE slots), then the status
STATUS = STATE_SIZE
N_STATE = STATE_SIZE + 1
#: status codes (sticky: the first error stays until mj_resetData)
OK, DIVERGED, BAD_CTRL, TIMESTEP_CHANGED, RK4 = 0, 1, 2, 3, 4
STATUS_CODES = {
    OK: "ok",
    DIVERGED: "the hydraulic state diverged (non-finite pressures): the state was kept as before the step",
    BAD_CTRL: "the spool command (ctrl) was not a number: the step was skipped",
    TIMESTEP_CHANGED: "opt.timestep differs from the one the MjData was made for: make a new MjData",
    RK4: "the RK4 integrator is not supported (use Euler, implicit or implicitfast): the step was skipped",
}
#: the plugin sensor's values, in this order
SENSOR_NAMES = ("spool", "spool_velocity", "p1", "p2", "Q_A", "Q_B", "status")
_SENSOR_SLOTS = tuple(STATE_SLOTS[n] for n in SENSOR_NAMES[:-1])
_MJINT_RK4 = 1
_CAP_ACTUATOR, _CAP_SENSOR = 1, 2


def build(model_off: dict[str, int], data_off: dict[str, int], n_consts: int) -> dict:
    """Compile the callbacks for these struct offsets; returns {name: numba CFunc}."""
    import numba
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def f64_ptr(typingctx, addr):
        sig = types.CPointer(types.float64)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

        return sig, codegen

    @intrinsic
    def i64_ptr(typingctx, addr):
        sig = types.CPointer(types.intp)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.intp)))

        return sig, codegen

    @intrinsic
    def i32_ptr(typingctx, addr):
        sig = types.CPointer(types.int32)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int32)))

        return sig, codegen

    kernel = jit_kernel()
    force = jit_force()
    if kernel is None or force is None:
        raise RuntimeError("the compiled valve-cylinder kernel is unavailable (numba missing or HYDROSIM_NO_JIT set)")
    carray = numba.carray
    o_dt, o_integ = model_off["opt.timestep"], model_off["opt.integrator"]
    o_pstate, o_pdata = data_off["plugin_state"], data_off["plugin_data"]
    o_ctrl, o_force = data_off["ctrl"], data_off["actuator_force"]
    o_len, o_vel, o_sens = data_off["actuator_length"], data_off["actuator_velocity"], data_off["sensordata"]
    ns, nc, hdr, status = STATE_SIZE, n_consts, D_HEADER, STATUS
    s_x, s_w, s_p1, s_p2, s_qa, s_qb = _SENSOR_SLOTS
    s_div = STATE_SLOTS["diverged"]
    nd = hdr + nc + ns
    n_sens = len(SENSOR_NAMES)

    @numba.njit(inline="always")
    def ptr(addr):  # the pointer stored at an address
        return carray(i64_ptr(addr), 1)[0]

    @numba.njit(inline="always")
    def data_address(d, instance):  # d->plugin_data[instance]
        return carray(i64_ptr(ptr(d + o_pdata)), instance + 1)[instance]

    sig_nstate = types.int32(types.intp, types.int32)

    def nstate(m, instance):
        return N_STATE

    def nsensordata(m, instance, sensor_id):
        return len(SENSOR_NAMES)

    def reset(m, plugin_state, plugin_data, instance):
        if plugin_data == 0:
            return
        dd = carray(f64_ptr(plugin_data), nd)
        st = carray(f64_ptr(plugin_state), N_STATE)
        for i in range(ns):
            st[i] = dd[hdr + nc + i]
        st[status] = 0.0

    def compute(m, d, instance, capability):
        base = data_address(d, instance)
        dd = carray(f64_ptr(base), nd)
        sadr = int(dd[D_STATEADR])
        st = carray(f64_ptr(ptr(d + o_pstate) + 8 * sadr), ns)
        if capability & _CAP_ACTUATOR:
            act = int(dd[D_ACT])
            y = carray(f64_ptr(ptr(d + o_len)), act + 1)[act] - dd[D_RETRACTED]
            v = carray(f64_ptr(ptr(d + o_vel)), act + 1)[act]
            c = carray(f64_ptr(base + 8 * hdr), nc)
            carray(f64_ptr(ptr(d + o_force)), act + 1)[act] = force(st, c, y, v)
        if capability & _CAP_SENSOR:
            adr = int(dd[D_SENSADR])
            if adr >= 0:
                out = carray(f64_ptr(ptr(d + o_sens) + 8 * adr), n_sens)
                out[0] = st[s_x]
                out[1] = st[s_w]
                out[2] = st[s_p1]
                out[3] = st[s_p2]
                out[4] = st[s_qa]
                out[5] = st[s_qb]
                out[6] = carray(f64_ptr(ptr(d + o_pstate) + 8 * sadr), N_STATE)[status]

    def advance(m, d, instance):
        base = data_address(d, instance)
        dd = carray(f64_ptr(base), nd)
        sadr = int(dd[D_STATEADR])
        full = carray(f64_ptr(ptr(d + o_pstate) + 8 * sadr), N_STATE)
        st = carray(f64_ptr(ptr(d + o_pstate) + 8 * sadr), ns)
        dt = carray(f64_ptr(m + o_dt), 1)[0]
        code = OK
        if dt != dd[D_DT]:
            code = TIMESTEP_CHANGED
        elif carray(i32_ptr(m + o_integ), 1)[0] == _MJINT_RK4:
            code = RK4
        else:
            act = int(dd[D_ACT])
            x_cmd = carray(f64_ptr(ptr(d + o_ctrl)), act + 1)[act]
            if x_cmd != x_cmd:
                code = BAD_CTRL
            else:
                y = carray(f64_ptr(ptr(d + o_len)), act + 1)[act] - dd[D_RETRACTED]
                v = carray(f64_ptr(ptr(d + o_vel)), act + 1)[act]
                c = carray(f64_ptr(base + 8 * hdr), nc)
                out = kernel(st, c, dt, y, v, x_cmd)
                if out[0] != out[0] and st[s_div] != 0.0:
                    st[s_div] = 0.0
                    code = DIVERGED
        if code != OK and full[status] == 0.0:
            full[status] = float(code)

    opts = dict(nopython=True, nogil=True, cache=False)
    return {
        "nstate": numba.cfunc(sig_nstate, **opts)(nstate),
        "nsensordata": numba.cfunc(types.int32(types.intp, types.int32, types.int32), **opts)(nsensordata),
        "reset": numba.cfunc(types.void(types.intp, types.intp, types.intp, types.int32), **opts)(reset),
        "compute": numba.cfunc(types.void(types.intp, types.intp, types.int32, types.int32), **opts)(compute),
        "advance": numba.cfunc(types.void(types.intp, types.intp, types.int32), **opts)(advance),
    }


def build_probe() -> dict:
    """The callbacks of the layout probe plugin (layout.PROBE_NAME): one state slot, no effect, no offsets used."""
    import numba
    from numba import types

    opts = dict(nopython=True, nogil=True, cache=False)

    def nstate(m, instance):
        return 1

    def init(m, d, instance):
        return 0

    def reset(m, plugin_state, plugin_data, instance):
        return

    def compute(m, d, instance, capability):
        return

    return {
        "nstate": numba.cfunc(types.int32(types.intp, types.int32), **opts)(nstate),
        "init": numba.cfunc(types.int32(types.intp, types.intp, types.int32), **opts)(init),
        "reset": numba.cfunc(types.void(types.intp, types.intp, types.intp, types.int32), **opts)(reset),
        "compute": numba.cfunc(types.void(types.intp, types.intp, types.int32, types.int32), **opts)(compute),
    }


def data_vector(act: int, stateadr: int, sensadr: int, retracted: float, dt: float, consts: np.ndarray,
                state0: np.ndarray) -> np.ndarray:
    """The per-instance data vector the callbacks read (header, constants, reset state)."""
    head = np.zeros(D_HEADER)
    head[D_ACT], head[D_STATEADR], head[D_SENSADR], head[D_RETRACTED], head[D_DT] = (
        act, stateadr, sensadr, retracted, dt)
    state = np.asarray(state0, dtype=np.float64)
    return np.ascontiguousarray(np.concatenate([head, np.asarray(consts, dtype=np.float64), state]))
