"""Control laws and observers for hydrosim: pure Python/numpy, no MuJoCo import.

``REGISTRY`` maps a bundled controller name (as used in scenario files) to its class. Other packages add
names through the entry-point group ``hydrosim.controllers`` (:data:`ENTRY_POINT_GROUP`): an entry point
``mylaw = "mypkg.laws:MyLaw"`` makes ``controller = "mylaw"`` work like a bundled name; its module is
imported only when that name is resolved. A bundled name always wins: a plugin registering one is ignored
with a :class:`PluginWarning`. A user's own controller can also be named ``"module:Class"``. :func:`resolve`
turns any of these into the class. A controller class has a ``Gains`` frozen dataclass, is built as
``cls(gains, dt)`` with ``dt`` its sample period in s, and follows :class:`base.Controller`
(docs/controllers.md).
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from importlib import metadata
from typing import TYPE_CHECKING

from controllers.keys import suggest

if TYPE_CHECKING:
    from .base import Controller

#: the bundled controllers: name -> (module of this package, class); imported when first looked up, so that
#: listing names or validating a file's keys does not load the laws' compiled kernels (numba)
_BUNDLED = {
    "hold": ("hold", "Hold"),
    "pid": ("pid", "PID"),
    "spo": ("spo", "SPOController"),
    "smc": ("smc", "SMC"),
    "pdsmc": ("smc", "PDSMC"),
    "smcspo": ("smc", "SMCSPO"),
    "pdsmcspo": ("smc", "PDSMCSPO"),
}
#: the public classes of the package, by the module that defines them (``from controllers import PID``)
_CLASSES = {cls: module for module, cls in _BUNDLED.values()} | {"Controller": "base", "GainError": "base"}


class _Registry(Mapping):
    """``REGISTRY``: bundled name -> class, in the order of :data:`_BUNDLED`; a class is imported on lookup."""

    def __getitem__(self, name: str) -> type[Controller]:
        module, cls = _BUNDLED[name]
        return getattr(importlib.import_module(f"{__name__}.{module}"), cls)

    def __iter__(self) -> Iterator[str]:
        return iter(_BUNDLED)

    def __len__(self) -> int:
        return len(_BUNDLED)


REGISTRY: Mapping[str, type[Controller]] = _Registry()


def __getattr__(name: str):
    if name in _CLASSES:
        return getattr(importlib.import_module(f"{__name__}.{_CLASSES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


ENTRY_POINT_GROUP = "hydrosim.controllers"
_INTERFACE = ("Gains", "reset", "update", "signal_names")


class PluginWarning(UserWarning):
    """A plugin's entry point that is ignored (it registers a bundled controller name)."""


class UnknownController(KeyError):
    """A controller name that is neither bundled, a plugin's, nor ``module:Class``; ``str()`` is the
    message, with the nearest known name suggested."""

    def __init__(self, name: str, message: str):
        super().__init__(name)
        self.name = name
        self.message = message

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class Plugin:
    """A controller registered by an installed distribution through :data:`ENTRY_POINT_GROUP` (not loaded)."""

    name: str
    value: str  # "package.module:Class"
    distribution: str  # "name version", or "?" when unknown

    @property
    def entry_point(self) -> str:
        return f"'{self.name} = {self.value}' (group {ENTRY_POINT_GROUP}, distribution {self.distribution})"


def _entry_points() -> list[metadata.EntryPoint]:
    return list(metadata.entry_points(group=ENTRY_POINT_GROUP))


def _distribution(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return f"{dist.name} {dist.version}" if dist is not None else "?"


def plugins() -> dict[str, list[tuple[Plugin, metadata.EntryPoint]]]:
    """The plugin controllers installed now, by name (reads the distributions' metadata, imports nothing).

    A name registered by several distributions has several entries (resolving it is then an error).
    Entry points that register a bundled name are left out, with a :class:`PluginWarning`.
    """
    found: dict[str, list[tuple[Plugin, metadata.EntryPoint]]] = {}
    for ep in _entry_points():
        plugin = Plugin(ep.name, ep.value, _distribution(ep))
        if ep.name in REGISTRY:
            bundled = REGISTRY[ep.name]
            warnings.warn(f"controller plugin {plugin.entry_point} ignored: '{ep.name}' is the bundled "
                          f"controller {bundled.__module__}.{bundled.__qualname__}", PluginWarning, stacklevel=2)
            continue
        found.setdefault(ep.name, []).append((plugin, ep))
    return found


def names() -> dict[str, str]:
    """Every controller name a scenario can use, bundled first, then the plugins' in alphabetical order:
    name -> ``"bundled"`` or ``"plugin: <distribution> <version>"``."""
    out = {name: "bundled" for name in REGISTRY}
    for name, entries in sorted(plugins().items()):
        out[name] = "plugin: " + ", ".join(p.distribution for p, _ in entries)
    return out


def is_controller_class(obj) -> bool:
    """Whether ``obj`` is a class with the controller interface (``Gains``, ``reset``, ``update``,
    ``signal_names``)."""
    return isinstance(obj, type) and all(hasattr(obj, a) for a in _INTERFACE)


def _load_plugin(name: str, entries: list[tuple[Plugin, metadata.EntryPoint]]) -> type[Controller]:
    if len(entries) > 1:
        raise LookupError(f"controller '{name}' is registered by several plugins: "
                          + "; ".join(p.entry_point for p, _ in entries))
    plugin, ep = entries[0]
    try:
        cls = ep.load()
    except Exception as exc:
        raise ImportError(f"controller plugin {plugin.entry_point} cannot be loaded: "
                          f"{type(exc).__name__}: {exc}") from exc
    if not is_controller_class(cls):
        missing = [a for a in _INTERFACE if not hasattr(cls, a)] if isinstance(cls, type) else []
        what = f"lacks {', '.join(missing)}" if missing else f"is {type(cls).__name__} {cls!r}, not a class"
        raise TypeError(f"controller plugin {plugin.entry_point} is not a controller class: it {what} "
                        f"(a controller class has {', '.join(_INTERFACE)})")
    return cls


class CodeNotAllowed(PermissionError):
    """A ``"package.module:Class"`` name without the opt-in to import code named by a scenario file."""

    def __init__(self, name: str):
        super().__init__(name)
        self.name = name
        self.message = (f"'{name}' names Python code outside the registry (bundled and installed plugin laws); "
                        "it is imported only if you allow it: hydrosim ... --allow-code (Python: allow_code=True)")

    def __str__(self) -> str:
        return self.message


def resolve(name: str, *, allow_code: bool = False) -> type[Controller]:
    """The controller class for ``name``: a bundled name, a plugin's name or ``"package.module:Class"``.

    A ``module:Class`` name is imported only with ``allow_code=True`` (a scenario file is data: the person
    running it opts in to the code it names); otherwise :class:`CodeNotAllowed` is raised and nothing is
    imported. Raises :class:`UnknownController` (a KeyError) for an unknown name, ImportError/AttributeError
    for a ``module:Class`` or plugin that cannot be loaded, TypeError for a plugin whose object is not a
    controller class, LookupError for a name that several plugins register.
    """
    if name in REGISTRY:
        return REGISTRY[name]
    if ":" in name:
        if not allow_code:
            raise CodeNotAllowed(name)
        module_name, _, attr = name.partition(":")
        cls = getattr(importlib.import_module(module_name), attr)
        if not (isinstance(cls, type) and hasattr(cls, "Gains") and hasattr(cls, "update")):
            raise AttributeError(f"{name} is not a controller class (needs Gains, reset, update)")
        return cls
    found = plugins()
    if name in found:
        return _load_plugin(name, found[name])
    known = list(REGISTRY) + sorted(found)
    near = suggest(name, known)
    hint = f" (did you mean '{near}'?)" if near else ""
    listed = ", ".join(list(REGISTRY) + [f"{n} (plugin)" for n in sorted(found)])
    raise UnknownController(name, f"unknown controller '{name}'{hint}; expected one of: {listed}"
                                  " (or package.module:Class)")


__all__ = ["ENTRY_POINT_GROUP", "CodeNotAllowed",
           "Controller", "GainError", "Hold", "PID", "PDSMC", "PDSMCSPO", "SMC", "SMCSPO",
           "SPOController", "Plugin", "PluginWarning", "REGISTRY", "UnknownController",
           "is_controller_class", "names", "plugins", "resolve", "suggest"]
