"""The registered ids (Gymnasium's registry) and how to reach them without an import.

Gymnasium 1.4 loads no third-party plugin (it has no ``gymnasium.envs`` entry-point hook), so an id is known
once its module is imported. The form Gymnasium supports for that is the module-qualified id: ``gym.make(
"hydrosim.envs:hydrosim/ElbowTracking-v0")`` (and ``gym.make_vec`` alike) imports ``hydrosim.envs`` first, which
registers every id below; ``import hydrosim.envs`` does the same. tests/test_envs_install.py checks it from a
wheel installed into a fresh virtual environment.
"""

from __future__ import annotations

import gymnasium

from hydrosim.envs.variations import DEFAULTS

MODULE = "hydrosim.envs"
ELBOW_TRACKING = "hydrosim/ElbowTracking-v0"
ELBOW_TRACKING_DETERMINISTIC = "hydrosim/ElbowTracking-Deterministic-v0"
THREE_JOINT = "hydrosim/ThreeJoint-v0"
THREE_JOINT_DETERMINISTIC = "hydrosim/ThreeJoint-Deterministic-v0"

#: id -> (scenario, external joints, variation table, steps of an episode: duration / control period)
ENVS = {
    ELBOW_TRACKING: ("elbow_hydraulic_sine", ("elbow",), DEFAULTS[ELBOW_TRACKING], 8000),
    ELBOW_TRACKING_DETERMINISTIC: ("elbow_hydraulic_sine", ("elbow",), {}, 8000),
    THREE_JOINT: ("three_joint_demo", ("base", "shoulder", "elbow"), DEFAULTS[THREE_JOINT], 6000),
    THREE_JOINT_DETERMINISTIC: ("three_joint_demo", ("base", "shoulder", "elbow"), {}, 6000),
}


def register_envs() -> None:
    """Register the bundled environments with Gymnasium (idempotent)."""
    registry = gymnasium.envs.registration.registry
    for env_id, (scenario, external, variations, steps) in ENVS.items():
        if env_id not in registry:
            gymnasium.register(env_id, entry_point=f"{MODULE}.env:HydrosimEnv",
                               vector_entry_point=f"{MODULE}.vector:HydrosimVectorEnv",
                               max_episode_steps=steps,
                               kwargs={"scenario": scenario, "external": external, "variations": variations})
