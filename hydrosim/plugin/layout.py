"""The C struct layouts the plugin relies on, taken from the installed MuJoCo and checked before use.

- ``mjpPlugin`` (what :func:`mjp_registerPlugin` reads): parsed from the wheel's own
  ``include/mujoco/mjplugin.h``; the field list must be the one this code fills (:data:`PLUGIN_FIELDS`).
- The few ``mjModel`` / ``mjData`` fields the callbacks read or write (:data:`MODEL_FIELDS`,
  :data:`DATA_FIELDS`): their byte offsets are computed with ctypes from ``mujoco.introspect`` (the
  declarations of the installed version's headers) and then checked on a probe model: each pointer field must
  hold the address of the matching numpy view of the bindings, the option fields the probe's values.

Any difference raises :class:`LayoutError` with one line naming the MuJoCo version; nothing is registered then
(docs/plugin.md, "Safe to load").
"""

from __future__ import annotations

import ctypes
import re
import sys
from pathlib import Path

import mujoco


class LayoutError(RuntimeError):
    """The installed MuJoCo's struct layout is not the one this plugin was written for (one line)."""


#: the fields of mjpPlugin this code fills, in header order: (name, kind), kind "int", "ptr" or "fn"
PLUGIN_FIELDS = (
    ("name", "ptr"), ("nattribute", "int"), ("attributes", "ptr"), ("capabilityflags", "int"), ("needstage", "int"),
    ("nstate", "fn"), ("nsensordata", "fn"), ("init", "fn"), ("destroy", "fn"), ("copy", "fn"), ("reset", "fn"),
    ("compute", "fn"), ("advance", "fn"), ("visualize", "fn"), ("actuator_act_dot", "fn"), ("sdf_distance", "fn"),
    ("sdf_gradient", "fn"), ("sdf_staticdistance", "fn"), ("sdf_attribute", "fn"), ("sdf_aabb", "fn"),
)
#: mjModel fields the callbacks read ("opt.timestep" is a field of the embedded mjOption)
MODEL_FIELDS = ("opt.timestep", "opt.integrator", "nu", "nsensor", "actuator_plugin", "actuator_trntype",
                "actuator_gear", "sensor_type", "sensor_plugin", "sensor_adr", "plugin_stateadr")
#: the fields of MODEL_FIELDS (and DATA_FIELDS) that exist only in a model with a plugin (NULL in the probe)
PLUGIN_ONLY = ("plugin_stateadr", "plugin_state", "plugin_data")
#: mjData pointer fields the callbacks read or write
DATA_FIELDS = ("plugin_state", "plugin_data", "ctrl", "actuator_force", "actuator_length", "actuator_velocity",
               "sensordata")


def include_dir() -> Path:
    """The installed MuJoCo's header directory (``site-packages/mujoco/include/mujoco``)."""
    return Path(mujoco.__file__).parent / "include" / "mujoco"


def library_path() -> str:
    """The MuJoCo shared library the bindings use (the one copy in the process)."""
    here = Path(mujoco.__file__).parent
    pattern = {"darwin": "libmujoco*.dylib", "win32": "mujoco*.dll"}.get(sys.platform, "libmujoco.so*")
    found = sorted(here.glob(pattern))
    if not found:
        raise LayoutError(f"MuJoCo {mujoco.__version__}: shared library {pattern} not found in {here}")
    return str(found[0])


def _refuse(why: str) -> LayoutError:
    return LayoutError(f"hydrosim.valve_cylinder refuses MuJoCo {mujoco.__version__}: {why}")


# -- mjpPlugin from the header ---------------------------------------------------------------------------

def parse_plugin_struct(header: str) -> list[tuple[str, str]]:
    """The fields of ``struct mjpPlugin_`` in a copy of mjplugin.h: [(name, kind)], kind "int"/"ptr"/"fn"."""
    match = re.search(r"struct\s+mjpPlugin_\s*\{(.*?)\}\s*mjpPlugin\s*;", header, re.S)
    if match is None:
        raise _refuse("no 'struct mjpPlugin_' in mjplugin.h")
    body = re.sub(r"//[^\n]*", "", match.group(1))
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    out = []
    for decl in (d.strip() for d in body.split(";")):
        if not decl:
            continue
        decl = " ".join(decl.split())
        fn = re.match(r"^[\w\s\*]+\(\s*\*\s*(\w+)\s*\)\s*\(.*\)$", decl)
        if fn:
            out.append((fn.group(1), "fn"))
            continue
        var = re.match(r"^(.*?)(\w+)$", decl)
        if var is None:
            raise _refuse(f"cannot read the mjpPlugin field {decl!r}")
        ctype, name = var.group(1), var.group(2)
        if "*" in ctype:
            out.append((name, "ptr"))
        elif ctype.split() == ["int"]:
            out.append((name, "int"))
        else:
            raise _refuse(f"unexpected mjpPlugin field {decl!r}")
    return out


def plugin_struct() -> type[ctypes.Structure]:
    """A ctypes Structure laid out as the installed header's mjpPlugin (checked against PLUGIN_FIELDS)."""
    path = include_dir() / "mjplugin.h"
    try:
        header = path.read_text()
    except OSError as exc:
        raise _refuse(f"cannot read {path}: {exc.strerror}") from None
    fields = parse_plugin_struct(header)
    if tuple(fields) != PLUGIN_FIELDS:
        got = [n for n, _ in fields]
        raise _refuse(f"its mjpPlugin fields {got} are not the {len(PLUGIN_FIELDS)} this plugin fills")
    kinds = {"int": ctypes.c_int, "ptr": ctypes.c_void_p, "fn": ctypes.c_void_p}
    return type("mjpPlugin", (ctypes.Structure,), {"_fields_": [(n, kinds[k]) for n, k in fields]})


# -- mjModel / mjData offsets from mujoco.introspect, checked on a probe ---------------------------------

_VALUE = {"int": ctypes.c_int, "unsigned int": ctypes.c_uint, "mjtNum": ctypes.c_double, "double": ctypes.c_double,
          "float": ctypes.c_float, "mjtSize": ctypes.c_int64, "size_t": ctypes.c_size_t,
          "uintptr_t": ctypes.c_size_t, "mjtBool": ctypes.c_bool, "mjtByte": ctypes.c_ubyte, "char": ctypes.c_char,
          "uint64_t": ctypes.c_uint64, "int64_t": ctypes.c_int64}


def _ctype(t, structs, enums, cache):
    kind = type(t).__name__
    if kind == "PointerType":
        return ctypes.c_void_p
    if kind == "ArrayType":
        inner = _ctype(t.inner_type, structs, enums, cache)
        n = 1
        for e in t.extents:
            n *= int(e)
        return inner * n
    if kind in ("AnonymousStructDecl", "AnonymousUnionDecl"):
        return _aggregate(t, kind == "AnonymousUnionDecl", structs, enums, cache)
    if kind == "ValueType":
        if t.name in _VALUE:
            return _VALUE[t.name]
        if t.name in enums:
            return ctypes.c_int
        if t.name in structs:
            if t.name not in cache:
                cache[t.name] = _aggregate(structs[t.name], False, structs, enums, cache)
            return cache[t.name]
    raise _refuse(f"no ctypes layout for the field type {t}")


def _aggregate(decl, union, structs, enums, cache):
    fields = []
    for i, f in enumerate(decl.fields):
        name = getattr(f, "name", None) or f"_anon{i}"
        t = f.type if hasattr(f, "type") else f
        fields.append((name, _ctype(t, structs, enums, cache)))
    base = ctypes.Union if union else ctypes.Structure
    return type("S", (base,), {"_fields_": fields})


def _offset(struct, path: str) -> tuple[int, type]:
    off, cls = 0, struct
    for part in path.split("."):
        field = getattr(cls, part)
        off += field.offset
        cls = dict(cls._fields_)[part]
    return off, cls


#: the ctypes type of each MODEL_FIELDS entry (c_void_p for pointers), set by :func:`offsets`
MODEL_TYPES: dict[str, type] = {}


def offsets() -> tuple[dict[str, int], dict[str, int]]:
    """Byte offsets of MODEL_FIELDS in mjModel and DATA_FIELDS in mjData, from mujoco.introspect."""
    try:
        from mujoco.introspect import enums, structs
    except ImportError as exc:
        raise _refuse(f"mujoco.introspect is missing ({exc})") from None
    cache: dict = {}
    model = _aggregate(structs.STRUCTS["mjModel"], False, structs.STRUCTS, enums.ENUMS, cache)
    data = _aggregate(structs.STRUCTS["mjData"], False, structs.STRUCTS, enums.ENUMS, cache)
    try:
        mo = {p: _offset(model, p)[0] for p in MODEL_FIELDS}
        MODEL_TYPES.update({p: _offset(model, p)[1] for p in MODEL_FIELDS})
        do = {p: _offset(data, p)[0] for p in DATA_FIELDS}
        if any(_offset(data, p)[1] is not ctypes.c_void_p for p in DATA_FIELDS):
            raise _refuse("an mjData field the plugin needs is not a pointer")
    except (AttributeError, KeyError) as exc:
        raise _refuse(f"a field the plugin needs is not declared ({exc})") from None
    return mo, do


_PROBE = """<mujoco><option timestep="0.000123456789" integrator="implicitfast"/>
<worldbody><body><joint name="j" type="slide"/><geom size="0.1" mass="1"/></body></worldbody>
<actuator><general joint="j"/></actuator><sensor><jointpos joint="j"/></sensor></mujoco>"""


def read(address: int, ctype: type):
    """The value of a ctypes type at an address."""
    return ctype.from_address(address).value


def _check(obj, offs: dict[str, int], names, types, skip) -> None:
    for name in names:
        if name in skip:
            continue
        want = obj
        for part in name.split("."):
            want = getattr(want, part)
        kind = types.get(name, ctypes.c_void_p)
        got = read(obj._address + offs[name], kind)
        if kind is ctypes.c_void_p:
            ok = got == want.ctypes.data
        else:
            ok = got == (float(want) if kind is ctypes.c_double else int(want))
        if not ok:
            raise _refuse(f"{type(obj).__name__}.{name} is not where its header puts it")


def check_offsets(model_off: dict[str, int], data_off: dict[str, int]) -> None:
    """Check the offsets on a probe model and data of the bindings (raises LayoutError on any mismatch): each
    pointer field holds the address of the bindings' numpy view, each number the probe's value."""
    m = mujoco.MjModel.from_xml_string(_PROBE)
    d = mujoco.MjData(m)
    _check(m, model_off, MODEL_FIELDS, MODEL_TYPES, PLUGIN_ONLY)
    _check(d, data_off, DATA_FIELDS, {}, PLUGIN_ONLY)


#: the inert plugin whose model checks the plugin-only fields (registered once, before the real plugin)
PROBE_NAME = "hydrosim.layout_probe"
PROBE_PLUGIN_XML = f"""<mujoco><extension><plugin plugin="{PROBE_NAME}"><instance name="probe"/></plugin></extension>
<worldbody><body><joint name="j" type="slide"/><geom size="0.1" mass="1"/></body></worldbody>
<actuator><plugin instance="probe" joint="j"/></actuator></mujoco>"""


def check_plugin_fields(m, d, model_off: dict[str, int], data_off: dict[str, int]) -> None:
    """On a model with a plugin and its MjData: the fields that are NULL without a plugin."""
    _check(m, model_off, [n for n in MODEL_FIELDS if n in PLUGIN_ONLY], MODEL_TYPES, ())
    _check(d, data_off, [n for n in DATA_FIELDS if n in PLUGIN_ONLY], {}, ())


def check_version() -> None:
    """The header the layouts come from is the library's own (mjVERSION_HEADER == mj_version())."""
    path = include_dir() / "mujoco.h"
    try:
        text = path.read_text()
    except OSError as exc:
        raise _refuse(f"cannot read {path}: {exc.strerror}") from None
    match = re.search(r"#define\s+mjVERSION_HEADER\s+(\d+)", text)
    if match is None or int(match.group(1)) != mujoco.mj_version():
        raise _refuse(f"its header version ({match.group(1) if match else '?'}) is not the library's "
                      f"({mujoco.mj_version()})")
