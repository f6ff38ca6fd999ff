"""Control laws and observers for hydrosim: pure Python/numpy, no MuJoCo import.

``REGISTRY`` maps a controller name (as used in scenario files) to its class. A user's own controller is
named ``"module:Class"``; :func:`resolve` imports it. A controller class has a ``Gains`` frozen dataclass,
is built as ``cls(gains, dt)`` with ``dt`` its sample period in s, and follows :class:`base.Controller`.
"""

from __future__ import annotations

import importlib

from .base import Controller, GainError
from .hold import Hold
from .pid import PID
from .smc import PDSMC, PDSMCSPO, SMC, SMCSPO
from .spo import SPOController

REGISTRY: dict[str, type[Controller]] = {
    "hold": Hold,
    "pid": PID,
    "spo": SPOController,
    "smc": SMC,
    "pdsmc": PDSMC,
    "smcspo": SMCSPO,
    "pdsmcspo": PDSMCSPO,
}


def resolve(name: str) -> type[Controller]:
    """The controller class for ``name``: a registry name or ``"package.module:Class"``.

    Raises KeyError (unknown name) or ImportError/AttributeError (a ``module:Class`` that cannot be loaded).
    """
    if name in REGISTRY:
        return REGISTRY[name]
    if ":" in name:
        module_name, _, attr = name.partition(":")
        cls = getattr(importlib.import_module(module_name), attr)
        if not (isinstance(cls, type) and hasattr(cls, "Gains") and hasattr(cls, "update")):
            raise AttributeError(f"{name} is not a controller class (needs Gains, reset, update)")
        return cls
    raise KeyError(name)


__all__ = ["Controller", "GainError", "REGISTRY", "resolve"]
