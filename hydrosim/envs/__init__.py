"""Gymnasium environments on the step API (:mod:`hydrosim.session`): the same compiled pipeline, actuators,
sensors, faults and outputs as a scenario run. ``pip install hydrosim[gym]``. The conventions (spaces and their
bounds, the reward and its timing, ``info``, the seeded variations and their ranges, rendering, the vector
environment and the SB3 adapter) are in docs/envs.md.

Registered ids (:mod:`hydrosim.envs.registration`; without an import: ``gym.make("hydrosim.envs:<id>")``):
``hydrosim/ElbowTracking-v0``, ``hydrosim/ThreeJoint-v0`` (the seed draws the trial-to-trial variation of the
arm), ``hydrosim/ElbowTracking-Deterministic-v0``, ``hydrosim/ThreeJoint-Deterministic-v0`` (no variation).

The package, one concept a module: :mod:`~hydrosim.envs.registration` (the ids), :mod:`~hydrosim.envs.task`
(what one world computes: spaces, reward, info), :mod:`~hydrosim.envs.variations` (what a seed draws),
:mod:`~hydrosim.envs.env` (the single environment), :mod:`~hydrosim.envs.vector` (N worlds in one
BatchSession), :mod:`~hydrosim.envs.sb3` (a Stable-Baselines3 VecEnv), :mod:`~hydrosim.envs.recorder`
(episodes as run directories), :mod:`~hydrosim.envs.render` (frames through MuJoCo's renderer).
"""

from __future__ import annotations

try:
    import gymnasium  # noqa: F401
except ImportError as exc:  # pragma: no cover - the optional extra
    raise ImportError("hydrosim.envs needs gymnasium: pip install 'hydrosim[gym]'") from exc

from hydrosim.envs.env import HydrosimEnv
from hydrosim.envs.recorder import RecordEpisodes
from hydrosim.envs.registration import (
    ELBOW_TRACKING,
    ELBOW_TRACKING_DETERMINISTIC,
    ENVS,
    THREE_JOINT,
    THREE_JOINT_DETERMINISTIC,
    register_envs,
)
from hydrosim.envs.variations import DEFAULTS
from hydrosim.envs.vector import HydrosimVectorEnv

register_envs()
__all__ = ["DEFAULTS", "ELBOW_TRACKING", "ELBOW_TRACKING_DETERMINISTIC", "ENVS", "THREE_JOINT",
           "THREE_JOINT_DETERMINISTIC", "HydrosimEnv", "HydrosimVectorEnv", "RecordEpisodes", "register_envs"]
