"""Changes to a scenario document before it is validated: ``--set key.path=value`` overrides (one key-path
setter, :func:`set_path`, for the command line, :meth:`hydrosim.core.scenario.Scenario.replace`, compare and the
sweeps) and ``--controller joint=name`` swaps with their ``gains_for`` tables (docs/scenarios.md).
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from typing import Any

from hydrosim.core.validate import check_choice
from hydrosim.errors import InputError


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """Split ``key.path=value``; the value is read as a TOML value, else kept as a string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not re.fullmatch(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*", key):
        raise InputError(source, text, "expected KEY.PATH=VALUE (e.g. joints.elbow.gains.kp=40)")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def parse_controller_swap(text: str, source: str = "--controller") -> tuple[str, str]:
    joint, sep, name = text.partition("=")
    if not sep or not joint.strip() or not name.strip():
        raise InputError(source, text, "expected JOINT=CONTROLLER (e.g. elbow=pid)")
    return joint.strip(), name.strip()


def set_path(doc: dict, key: str, value: Any, source: str) -> None:
    """Set ``doc[a][b][c] = value`` for key ``a.b.c``, creating tables on the way; a 0-based integer part
    indexes an array (``joints.link.disturbance.terms.1.amplitude``). The one key-path setter: ``--set``,
    :meth:`Scenario.replace` and the sweeps' overrides and axes."""
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise InputError(source, here, f"expected an array index 0..{len(node) - 1} in {key}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                child = node.get(part)
                if child is None:
                    child = node[part] = {}
                node = child
        else:
            raise InputError(source, ".".join(parts[:i]), f"cannot set {key}: this key is not a table")


def apply_controller_swaps(doc: dict, swaps: Mapping[str, str], source: str, joints) -> None:
    """``joint -> controller``: replace the joint's controller.

    Its gains become the joint's ``gains_for.<controller>`` table if the file has one, else that
    controller's defaults. The gains of the controller swapped out are kept under ``gains_for``.
    """
    for joint, name in swaps.items():
        check_choice(joint, joints, f"joints.{joint}", source, "joint")
        jt = doc.setdefault("joints", {}).setdefault(joint, {})
        if not isinstance(jt, dict):
            raise InputError(source, f"joints.{joint}", "expected a table")
        old = jt.get("controller")
        if old == name:
            continue
        gains_for = jt.get("gains_for", {})
        if not isinstance(gains_for, dict):
            raise InputError(source, f"joints.{joint}.gains_for", "expected a table of controller gains")
        if isinstance(old, str) and "gains" in jt and old not in gains_for:
            gains_for[old] = jt["gains"]
        jt.pop("gains", None)
        if name in gains_for:
            jt["gains"] = gains_for[name]
        if gains_for:
            jt["gains_for"] = gains_for
        jt["controller"] = name
