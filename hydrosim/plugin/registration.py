"""Registration of the actuator plugin ``hydrosim.valve_cylinder`` with MuJoCo, and its init callback.

:func:`register` (called by ``import hydrosim.plugin``; once per process, later calls return the same slot):

1. checks the installed MuJoCo (:mod:`hydrosim.plugin.layout`: the header is the library's version, the
   ``mjpPlugin`` fields are the ones filled here, the mjModel/mjData offsets hold on a probe model);
2. registers an inert probe plugin (``hydrosim.layout_probe``: one state slot, callbacks that read nothing)
   and checks, on a model using it, the offsets that exist only with a plugin (``plugin_state``,
   ``plugin_data``, ``plugin_stateadr``), so no callback ever runs on an unchecked offset;
3. compiles the hot callbacks (:mod:`hydrosim.plugin.callbacks`), fills an ``mjpPlugin`` from the header's
   layout and calls ``mjp_registerPlugin``; checks the state size MuJoCo gives it on a small model.

A refusal (:class:`~hydrosim.plugin.layout.LayoutError`, one line naming the version) is final for the process.

The init callback (run by ``mj_makeData``, also once at model compile) is Python (ctypes): it reads the
instance's config attributes, builds the :class:`~hydrosim.core.hydraulics.ValveCylinderParams` (validated as
the scenario's valve table is) and the reset state with :class:`~hydrosim.core.hydraulics.ValveCylinder`, and
hands the callbacks a float64 vector through ``d->plugin_data``. A bad attribute makes it return -1, so the
compile fails; the reason is sent to MuJoCo's warning handler first (one line, ``mju_warning``) and kept in
:func:`last_error`. It never raises into C.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import threading

import mujoco

from hydrosim.core.hydraulics import ParamError, ValveCylinder, ValveCylinderParams
from hydrosim.core.hydraulics.kernel import STATE_SIZE
from hydrosim.plugin import callbacks, layout

NAME = "hydrosim.valve_cylinder"
#: config attributes besides the valve table's keys: the transmission's length at the retracted end (m; y =
#: actuator_length - retracted_length), the piston position (m) and the load (N) the reset state holds
EXTRA_ATTRIBUTES = ("retracted_length", "initial_position", "initial_load")
#: the valve table's keys (docs/scenarios.md): the parameter fields, the diameters and the base set
TABLE_ATTRIBUTES = tuple(f.name for f in dataclasses.fields(ValveCylinderParams)) + (
    "bore_diameter", "rod_diameter", "size")
ATTRIBUTES = TABLE_ATTRIBUTES + EXTRA_ATTRIBUTES
_MJTRN_JOINT, _MJTRN_TENDON = 0, 3
_MJSENS_PLUGIN = int(mujoco.mjtSensor.mjSENS_PLUGIN)

_lock = threading.Lock()
_state: dict = {}       # slot, offsets, the ctypes objects kept alive (MuJoCo keeps pointers to them)
_vectors: dict = {}     # cache key -> the per-instance data vector (read-only for the callbacks, kept for the process)
_errors: list[str] = []


class PluginConfigError(ValueError):
    """A bad config attribute of a plugin instance (the message names the instance, the key, what was expected)."""


def last_error() -> str | None:
    """The reason the last failed init gave (a bad config attribute), or None."""
    return _errors[-1] if _errors else None


def _lib():
    return ctypes.CDLL(layout.library_path())


def _config(lib, m: int, instance: int) -> dict[str, str]:
    get = lib.mj_getPluginConfig
    get.restype, get.argtypes = ctypes.c_char_p, [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p]
    out = {}
    for name in ATTRIBUTES:
        raw = get(m, instance, name.encode())
        if raw:
            out[name] = raw.decode(errors="replace").strip()
    return {k: v for k, v in out.items() if v != ""}


def _number(instance, key: str, text: str, unit: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise PluginConfigError(f"{NAME} instance {instance}: {key}: expected a finite number{unit}, got {text!r}")
    return value


def params_from_config(config: dict[str, str], instance: int | str = 0) -> tuple[ValveCylinderParams, dict[str, float]]:
    """The valve-cylinder parameters and the extra attributes (retracted_length, initial_position, initial_load)
    of a config (attribute -> text), validated: :class:`PluginConfigError` names the key and what was expected."""
    size = config.get("size", "elbow")
    if size not in ("elbow", "shoulder"):
        raise PluginConfigError(f"{NAME} instance {instance}: size: expected 'elbow' or 'shoulder', got {size!r}")
    base = ValveCylinderParams.shoulder() if size == "shoulder" else ValveCylinderParams.elbow()
    values = {k: _number(instance, k, v, "") for k, v in config.items() if k in TABLE_ATTRIBUTES and k != "size"}
    try:
        params = ValveCylinderParams.from_mapping(values, base=base)
    except ParamError as exc:
        raise PluginConfigError(f"{NAME} instance {instance}: {exc.key}: {exc.expected}") from None
    extra = {"retracted_length": 0.0, "initial_position": 0.5 * params.stroke, "initial_load": 0.0}
    units = {"retracted_length": " (m)", "initial_position": " (m)", "initial_load": " (N)"}
    for key in EXTRA_ATTRIBUTES:
        if key in config:
            extra[key] = _number(instance, key, config[key], units[key])
    if not 0.0 <= extra["initial_position"] <= params.stroke:
        raise PluginConfigError(f"{NAME} instance {instance}: initial_position: expected 0 <= initial_position <= "
                                f"stroke ({params.stroke} m), got {extra['initial_position']!r}")
    return params, extra


def _int_array(m: int, name: str, n: int) -> list[int]:
    off = _state["model_off"][name]
    base = layout.read(m + off, ctypes.c_void_p)
    return list((ctypes.c_int * n).from_address(base)) if n and base else []


def _instance_name(m: int, instance: int) -> str:
    name = _state["lib"].mj_id2name
    name.restype, name.argtypes = ctypes.c_char_p, [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    raw = name(m, int(mujoco.mjtObj.mjOBJ_PLUGIN), instance)
    return repr(raw.decode(errors="replace")) if raw else str(instance)


def _instance_vector(m: int, instance: int):
    """The data vector of one instance (cached per config and layout); raises PluginConfigError."""
    mo = _state["model_off"]
    config = _config(_state["lib"], m, instance)
    params, extra = params_from_config(config, _instance_name(m, instance))
    nu = layout.read(m + mo["nu"], ctypes.c_int64)
    nsensor = layout.read(m + mo["nsensor"], ctypes.c_int64)
    instance_name = _instance_name(m, instance)
    acts = [i for i, p in enumerate(_int_array(m, "actuator_plugin", nu)) if p == instance]
    if len(acts) != 1:
        raise PluginConfigError(f"{NAME} instance {instance_name}: expected exactly one actuator using it, "
                                f"got {len(acts)}")
    act = acts[0]
    trn = _int_array(m, "actuator_trntype", nu)[act]
    if trn not in (_MJTRN_JOINT, _MJTRN_TENDON):
        raise PluginConfigError(f"{NAME} instance {instance_name}: actuator {act}: expected a joint (slide) or tendon "
                                f"transmission, got trntype {trn}")
    gear = (ctypes.c_double * 6).from_address(layout.read(m + mo["actuator_gear"], ctypes.c_void_p) + 48 * act)
    if list(gear) != [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]:
        raise PluginConfigError(f"{NAME} instance {instance_name}: actuator {act}: gear: expected 1 (the piston moves "
                                f"with the transmission's length), got {list(gear)[0]!r}")
    stypes = _int_array(m, "sensor_type", nsensor)
    splug = _int_array(m, "sensor_plugin", nsensor)
    sens = [i for i in range(nsensor) if stypes[i] == _MJSENS_PLUGIN and splug[i] == instance]
    if len(sens) > 1:
        raise PluginConfigError(f"{NAME} instance {instance_name}: expected at most one sensor reading it, "
                                f"got {len(sens)}")
    sensadr = _int_array(m, "sensor_adr", nsensor)[sens[0]] if sens else -1
    stateadr = _int_array(m, "plugin_stateadr", instance + 1)[instance]
    dt = layout.read(m + mo["opt.timestep"], ctypes.c_double)
    key = (tuple(sorted(config.items())), act, sensadr, stateadr, dt)
    vec = _vectors.get(key)
    if vec is None:
        cyl = ValveCylinder(params, extra["initial_position"], load_force=extra["initial_load"], jit=True)
        cyl.plan(dt)
        state, consts = cyl.storage
        vec = callbacks.data_vector(act, stateadr, sensadr, extra["retracted_length"], dt, consts, state)
        _vectors[key] = vec
    return vec


def _init(m, d, instance):
    """mjpPlugin.init: set d->plugin_data[instance]; 0, or -1 with the reason warned (never raises)."""
    try:
        vec = _instance_vector(m, instance)
        slots = layout.read(d + _state["data_off"]["plugin_data"], ctypes.c_void_p)
        ctypes.c_size_t.from_address(slots + 8 * instance).value = vec.ctypes.data
        return 0
    except Exception as exc:  # noqa: BLE001 - nothing may raise into MuJoCo's C code
        message = str(exc) if isinstance(exc, PluginConfigError) else f"{NAME} instance {instance}: {exc!r}"
        _errors.append(message)
        try:
            _state["warn"](message.replace("%", "%%").encode())
        except Exception:  # noqa: BLE001, S110 - the reason stays in last_error()
            pass
        return -1


_INIT_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)


def _plugin_struct(struct, lib, name: bytes, attributes, flags: int, funcs: dict, keep: list):
    """An mjpPlugin (the header's layout) with these callbacks; the ctypes objects it points to go into keep."""
    names = [ctypes.c_char_p(a.encode()) for a in attributes]
    attr_array = (ctypes.c_char_p * max(1, len(names)))(*names)
    cname = ctypes.c_char_p(name)
    plugin = struct()
    lib.mjp_defaultPlugin(ctypes.byref(plugin))
    plugin.name = ctypes.cast(cname, ctypes.c_void_p)
    plugin.nattribute = len(names)
    plugin.attributes = ctypes.cast(attr_array, ctypes.c_void_p) if names else None
    plugin.capabilityflags = flags
    plugin.needstage = int(mujoco.mjtStage.mjSTAGE_NONE)
    for field, fn in funcs.items():
        setattr(plugin, field, fn if isinstance(fn, int) else ctypes.cast(fn, ctypes.c_void_p).value)
    keep.extend([names, attr_array, cname, plugin, funcs])
    return plugin


def _registered(lib, name: str) -> int | None:
    get = lib.mjp_getPlugin
    get.restype, get.argtypes = ctypes.c_void_p, [ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
    slot = ctypes.c_int(-1)
    return slot.value if get(name.encode(), ctypes.byref(slot)) else None


def register() -> int:
    """Register ``hydrosim.valve_cylinder`` with MuJoCo (once per process); returns its plugin slot.

    Raises :class:`~hydrosim.plugin.layout.LayoutError` (one line naming the MuJoCo version) if the installed
    MuJoCo's layout is not the one this plugin is written for, or if another plugin holds the name; a refusal
    is final for the process (later calls raise it again)."""
    with _lock:
        if "slot" in _state:
            return _state["slot"]
        if "refused" in _state:
            raise layout.LayoutError(_state["refused"])
        try:
            return _register()
        except layout.LayoutError as exc:
            _state["refused"] = str(exc)
            raise


def _register() -> int:
    layout.check_version()
    struct = layout.plugin_struct()
    model_off, data_off = layout.offsets()
    layout.check_offsets(model_off, data_off)
    lib = _lib()
    lib.mjp_registerPlugin.restype, lib.mjp_registerPlugin.argtypes = ctypes.c_int, [ctypes.c_void_p]
    if _registered(lib, NAME) is not None:
        raise layout.LayoutError(f"{NAME}: a plugin of this name is already registered in this process "
                                 f"(slot {_registered(lib, NAME)}), not by hydrosim.plugin.register()")
    keep: list = []
    _state["keep"] = keep
    # 1. an inert probe plugin (one state slot, callbacks that touch nothing) checks the offsets that exist
    #    only in a model with a plugin, before any callback relies on them
    if _registered(lib, layout.PROBE_NAME) is None:
        flags = int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_ACTUATOR)
        probe = _plugin_struct(struct, lib, layout.PROBE_NAME.encode(), (), flags,
                               {k: f.address for k, f in callbacks.build_probe().items()}, keep)
        lib.mjp_registerPlugin(ctypes.byref(probe))
    m = mujoco.MjModel.from_xml_string(layout.PROBE_PLUGIN_XML)
    layout.check_plugin_fields(m, mujoco.MjData(m), model_off, data_off)
    # 2. the plugin itself
    warn = lib.mju_warning
    warn.restype, warn.argtypes = None, [ctypes.c_char_p]
    funcs = callbacks.build(model_off, data_off, len(_probe_consts()))
    _state.update(lib=lib, model_off=model_off, data_off=data_off, warn=warn, funcs=funcs)
    init = _INIT_TYPE(_init)
    flags = int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_ACTUATOR) | int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_SENSOR)
    table = {k: funcs[k].address for k in ("nstate", "nsensordata", "reset", "compute", "advance")}
    table["init"] = init
    plugin = _plugin_struct(struct, lib, NAME.encode(), ATTRIBUTES, flags, table, keep)
    slot = lib.mjp_registerPlugin(ctypes.byref(plugin))
    m = mujoco.MjModel.from_xml_string(_CHECK_XML)
    if m.plugin_statenum[0] != callbacks.N_STATE or STATE_SIZE + 1 != callbacks.N_STATE:
        raise layout.LayoutError(f"{NAME}: MuJoCo {mujoco.__version__} sized the plugin state "
                                 f"{m.plugin_statenum[0]}, expected {callbacks.N_STATE}")
    _state["slot"] = slot
    return slot


def _probe_consts():
    return ValveCylinder(jit=True).storage[1]


_CHECK_XML = f"""<mujoco><extension><plugin plugin="{NAME}"><instance name="probe"/></plugin></extension>
<worldbody><body><joint name="j" type="slide" range="0 0.47"/><geom size="0.05" mass="10"/></body></worldbody>
<actuator><plugin instance="probe" joint="j"/></actuator><sensor><plugin instance="probe"/></sensor></mujoco>"""
