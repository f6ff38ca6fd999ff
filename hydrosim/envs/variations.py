"""What a registered environment draws from its seed at every reset: the trial-to-trial variation of a real arm.

Each registered id has a table ``key.path -> entry`` (:data:`DEFAULTS`); an entry is a distribution table as in a
sweep's ``[mc]`` table (``{"dist": "uniform", "low": ..., "high": ...}``, ``normal``: ``mean``, ``sigma``;
``loguniform``) drawn at each reset, or a fixed value (a number or a string) set in every episode. The ranges
and why they are what they are: docs/envs.md, "Seeds that matter". ``variations=`` replaces the whole table
(``{}``: none; the ``-Deterministic-`` ids are registered with ``{}``).

The draws come from the environment's generator (``reset(seed=...)``) in the table's order, then the scenario's
own ``seed`` (sensor noise, faults): one seed gives one episode, bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrosim.core.distributions import parse_distribution  # the sweeps' distributions, shared
from hydrosim.errors import InputError

LPM = 1e-3 / 60.0  # 1 L/min in m^3/s


def _u(low: float, high: float) -> dict[str, Any]:
    return {"dist": "uniform", "low": low, "high": high}


def _valve(joint: str) -> dict[str, Any]:
    """Valve and cylinder tolerances of a servo_valve joint about the elbow set (docs/envs.md)."""
    a = f"joints.{joint}.actuator"
    return {
        f"{a}.supply_pressure": _u(200e5, 220e5),           # Pa: 210 bar +- 10 bar (compensator setting)
        f"{a}.bulk_modulus": _u(1.0e9, 1.4e9),              # Pa: 1.2 GPa +- 17% (oil temperature, air)
        f"{a}.rated_flow": _u(36.0 * LPM, 44.0 * LPM),      # m^3/s: 40 L/min +- 10% (valve tolerance)
        f"{a}.coulomb_friction": _u(600.0, 1000.0),         # N: 800 N +- 25% (seal wear, temperature)
        f"{a}.viscous_friction": _u(1500.0, 2500.0),        # N s/m: 2000 +- 25%
    }


def _elbow_tracking() -> dict[str, Any]:
    return {
        "joints.elbow.initial.q": _u(-0.05, 0.05),              # rad, about the reference's start (0)
        "joints.elbow.initial.qd": _u(0.4, 0.6),                 # rad/s, about the reference's 0.5
        "joints.elbow.reference.amplitude": _u(0.4, 0.6),        # rad, about 0.5
        "joints.elbow.reference.phase": _u(-0.2, 0.2),           # rad
        "joints.elbow.disturbance.kind": "constant",
        "joints.elbow.disturbance.value": _u(-500.0, 500.0),     # N m: an unknown payload's moment
        "joints.elbow.sensor.noise_sd": 2e-4,                    # rad: encoder noise, its draws seeded
        **_valve("elbow"),
    }


def _three_joint() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for joint, amplitude, load in (("base", 0.4, 500.0), ("elbow", 0.4, 500.0)):
        out.update({
            f"joints.{joint}.initial.q": _u(-0.05, 0.05),
            f"joints.{joint}.reference.amplitude": _u(0.8 * amplitude, 1.2 * amplitude),
            f"joints.{joint}.reference.phase": _u(-0.2, 0.2),
            f"joints.{joint}.disturbance.kind": "constant",
            f"joints.{joint}.disturbance.value": _u(-load, load),
            f"joints.{joint}.sensor.noise_sd": 2e-4,
        })
    out.update({
        "joints.shoulder.initial.q": _u(-0.05, 0.05),
        "joints.shoulder.reference.amplitude": _u(0.24, 0.36),   # rad, the step's 0.3 +- 20%
        "joints.shoulder.disturbance.kind": "constant",
        "joints.shoulder.disturbance.value": _u(-1000.0, 1000.0),
        "joints.shoulder.sensor.noise_sd": 2e-4,
    })
    return out


#: the default variation table of each registered id (the -Deterministic- ids: none)
DEFAULTS: dict[str, dict[str, Any]] = {
    "hydrosim/ElbowTracking-v0": _elbow_tracking(),
    "hydrosim/ThreeJoint-v0": _three_joint(),
}


#: why each kind of key varies as it does (docs/envs.md quotes :func:`markdown_table`)
REASONS = {
    "initial.q": "rad: where the arm is left at the start of a trial, about the reference's start",
    "initial.qd": "rad/s: about the reference's initial rate (0.5 rad/s)",
    "reference.amplitude": "rad: the task itself varies, +-20 % about the scenario's",
    "reference.phase": "rad: where in the cycle the trial starts",
    "disturbance.kind": "the load below is a constant torque ...",
    "disturbance.value": "N m: ... an unknown payload's moment at the joint",
    "sensor.noise_sd": "rad: encoder noise, below one step of a 14-bit encoder (2 pi / 2^14); its draws follow "
                       "the seed",
    "actuator.supply_pressure": "Pa: the pump compensator's setting, 210 bar +- 10 bar",
    "actuator.bulk_modulus": "Pa: effective oil stiffness with temperature and entrained air, 1.2 GPa +- 17 %",
    "actuator.rated_flow": "m^3/s: servo valve rated flow, 40 L/min +- 10 % (a valve's catalogue tolerance)",
    "actuator.coulomb_friction": "N: seal friction with wear and temperature, +- 25 % (kept below breakaway)",
    "actuator.viscous_friction": "N s/m: +- 25 %",
}


def _describe(entry: Any) -> str:
    if isinstance(entry, Mapping):
        a, b = (entry["low"], entry["high"]) if entry["dist"] != "normal" else (entry["mean"], entry["sigma"])
        return f"{entry['dist']} {a:.4g} .. {b:.4g}" if entry["dist"] != "normal" else f"normal {a:.4g} +- {b:.4g}"
    return f"fixed {entry!r}" if isinstance(entry, str) else f"fixed {entry:.4g}"


def markdown_table(env_id: str) -> list[str]:
    """The rows of docs/envs.md's table of ``env_id``'s default variations (tests/test_envs.py checks them)."""
    rows = ["| key | drawn at each reset | unit, why |", "|---|---|---|"]
    for key, entry in DEFAULTS[env_id].items():
        reason = next((v for k, v in REASONS.items() if key.endswith(k)), "")
        rows.append(f"| `{key}` | {_describe(entry)} | {reason} |")
    return rows


@dataclass(frozen=True)
class Variations:
    """A checked variation table: :meth:`draw` gives one episode's overrides (the scenario's seed included)."""

    entries: tuple[tuple[str, Any], ...]  # key -> Distribution or a fixed value, in the table's order

    @classmethod
    def parse(cls, table: Mapping[str, Any] | None) -> Variations:
        if table is None:
            return cls(())
        if not isinstance(table, Mapping):
            raise InputError("variations", repr(table), "expected a mapping key.path -> distribution table or value")
        out = []
        for key, v in table.items():
            if not isinstance(key, str) or not key:
                raise InputError("variations", repr(key), "expected a key path such as 'joints.elbow.initial.q'")
            if isinstance(v, Mapping):
                out.append((key, parse_distribution(dict(v), f"variations.{key}", "")))
            elif isinstance(v, (str, int, float)) and not isinstance(v, bool):
                out.append((key, v))
            else:
                raise InputError(f"variations.{key}", repr(v), "expected a distribution table or a number or string")
        return cls(tuple(out))

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's overrides: each distribution drawn once from ``rng`` (in order), then ``seed``; an
        empty table draws nothing ({}: every episode is the scenario as it is, its own seed)."""
        if not self.entries:
            return {}
        out: dict[str, Any] = {}
        for key, v in self.entries:
            out[key] = float(v.draw(rng, 1)[0]) if hasattr(v, "draw") else v
        out["seed"] = int(rng.integers(0, 2**31 - 1))
        return out

    def as_table(self) -> dict[str, Any]:
        """The table as given (distributions as ``{"dist": ..., ...}``)."""
        return {k: (v.to_dict() if hasattr(v, "draw") else v) for k, v in self.entries}
