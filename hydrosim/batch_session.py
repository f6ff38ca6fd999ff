"""The step API over N worlds at once: ``hydrosim.open(..., worlds=N)`` (or :class:`BatchSession` of N scenarios).

    import hydrosim
    with hydrosim.open("elbow_hydraulic_sine", external=["elbow"], worlds=8) as b:
        obs = b.reset(seed=range(8))                  # one Observation per world; world i seeded i
        while not all(o.done for o in obs):
            obs = b.step([{"elbow": 5e4 * (o.joints["elbow"].ref - o.joints["elbow"].y)} if not o.done else {}
                          for o in obs])
        b.reset(seed=42, world=3)                     # one world starts again, the others go on

Each world is a :class:`hydrosim.session.Session` of its own scenario (the worlds may differ: pass a list of
scenarios), with the same rules: ``step`` takes one command set per world (a mapping or a sequence, as
``Session.step``), applies each at its world's current sample and runs that world to its next sample where an
external joint is due. A world whose run has ended is left as it is (its last observation is returned, its
commands are ignored) until ``reset(world=i)`` restarts it. Every world's trace is the one its Session alone
would give (tests/test_batch.py). Bad commands raise before any world is stepped.

This is the Python-level form of the batch: one world after the other, each through its Session's step
boundary (about what one Session costs per sample, times N: docs/performance.md); the scenario runs of
:class:`hydrosim.core.batch.Batch` are the form that uses every core.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from hydrosim.core.scenario import Scenario
from hydrosim.core.trace import Trace
from hydrosim.session import Observation, Session


class BatchSession:
    """N worlds driven step by step together (see the module docstring)."""

    def __init__(self, scenarios: Sequence[Scenario], external: Iterable[str], *, command: str = "torque"):
        scenarios = list(scenarios)
        if not scenarios:
            raise ValueError("worlds: expected at least one")
        external = tuple(external)
        self.sessions = [Session(sc, external, command=command, record=False) for sc in scenarios]
        self._last: list[Observation | None] = [None] * len(scenarios)

    def __len__(self) -> int:
        return len(self.sessions)

    def reset(self, seed: int | Iterable[int] | None = None, world: int | None = None):
        """Start every world again (``seed``: one for all, or one per world), or only ``world`` (its seed an int).
        Returns the list of every world's observation (``world`` given: that world's observation)."""
        n = len(self.sessions)
        if world is not None:
            if isinstance(world, bool) or not isinstance(world, int) or not 0 <= world < n:
                raise ValueError(f"world: expected 0 .. {n - 1}, got {world!r}")
            if seed is not None and not isinstance(seed, int):
                raise TypeError("seed: one world takes one int seed")
            self._last[world] = self.sessions[world].reset(seed)
            return self._last[world]
        seeds = [seed] * n if seed is None or isinstance(seed, int) else list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed: expected one per world ({n}), got {len(seeds)}")
        self._last = [s.reset(sd) for s, sd in zip(self.sessions, seeds, strict=True)]
        return list(self._last)

    def step(self, commands: Sequence[Mapping[str, float] | Iterable[float]]) -> list[Observation]:
        """One command set per world; every running world goes to its next external sample."""
        if any(o is None for o in self._last):
            raise RuntimeError("reset() first")
        commands = list(commands)
        if len(commands) != len(self.sessions):
            raise ValueError(f"commands: expected one entry per world ({len(self.sessions)}), got {len(commands)}")
        for i, (s, c) in enumerate(zip(self.sessions, commands, strict=True)):  # every world's commands valid
            if not self._last[i].done:
                s.check(c)
        for i, (s, c) in enumerate(zip(self.sessions, commands, strict=True)):
            if not self._last[i].done:
                self._last[i] = s.step(c)
        return list(self._last)

    def close(self) -> list[Trace | None]:
        """End every world where it is; their traces."""
        return [s.close() for s in self.sessions]

    def __enter__(self) -> BatchSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_worlds(scenario: Scenario | str | Path | Sequence[Scenario], external: Iterable[str], worlds: int | None,
                *, overrides: Mapping[str, Any] | None = None, command: str = "torque",
                allow_code: bool = False) -> BatchSession:
    """A :class:`BatchSession` of ``worlds`` copies of a scenario (a Scenario, a file or a bundled name), or of
    the given list of scenarios (``worlds`` None or their number)."""
    from hydrosim.core.scenario import load

    if isinstance(scenario, (list, tuple)):
        scenarios = list(scenario)
        if worlds is not None and worlds != len(scenarios):
            raise ValueError(f"worlds: {worlds} given with {len(scenarios)} scenarios")
        if overrides:
            scenarios = [sc.replace(overrides) for sc in scenarios]
    else:
        if isinstance(worlds, bool) or not isinstance(worlds, int) or worlds < 1:
            raise ValueError(f"worlds: expected a whole number >= 1, got {worlds!r}")
        if not isinstance(scenario, Scenario):
            scenario = load(scenario, overrides, allow_code=allow_code)
        elif overrides:
            scenario = scenario.replace(overrides)
        scenarios = [scenario] * worlds
    return BatchSession(scenarios, external, command=command)
