"""The one check of a table's keys (a scenario's gains, a valve's or the circuit's parameters, any table of the
scenario format): every key must be one the table knows, the way python-control checks its keyword arguments.

:func:`check_known` raises ``error(key, expected)`` for the first unknown key, ``expected`` being
``"unknown <noun> (did you mean '<nearest>'?); expected one of: <the known keys>"``; the caller's error class
names the place (a :class:`~controllers.base.GainError`, a valve's ``ParamError``, or the scenario loader's
one-line ``InputError`` with the file and the key path: docs/scenarios.md).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def suggest(name: str, choices) -> str | None:
    """The known name nearest to ``name`` (case-insensitive), or None."""
    by_lower = {c.lower(): c for c in reversed(list(choices))}
    near = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.5)
    return by_lower[near[0]] if near else None


def check_known(values: Mapping[str, Any], allowed: Iterable[str], error: Callable[[str, str], Exception],
                noun: str = "key") -> None:
    """Raise ``error(key, expected)`` for the first key of ``values`` not in ``allowed`` (nearest name suggested)."""
    allowed = list(allowed)
    for key in values:
        if key not in allowed:
            near = suggest(str(key), allowed)
            hint = f" (did you mean '{near}'?)" if near else ""
            raise error(str(key), f"unknown {noun}{hint}; expected one of: {', '.join(allowed)}")
