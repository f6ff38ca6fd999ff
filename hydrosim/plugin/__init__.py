"""The valve-cylinder as a MuJoCo actuator plugin, ``hydrosim.valve_cylinder`` (docs/plugin.md).

``import hydrosim.plugin`` registers it (once per process); then any MJCF may use
``<extension><plugin plugin="hydrosim.valve_cylinder">...`` and plain MuJoCo (``mj_step``, ``mujoco.rollout``,
``mujoco.batch``) steps the hydraulics inside its own step.
"""

from __future__ import annotations

from hydrosim.plugin.callbacks import N_STATE, SENSOR_NAMES, STATUS, STATUS_CODES
from hydrosim.plugin.layout import LayoutError
from hydrosim.plugin.registration import ATTRIBUTES, NAME, PluginConfigError, last_error, params_from_config, register

SLOT = register()

__all__ = ["ATTRIBUTES", "NAME", "N_STATE", "SENSOR_NAMES", "STATUS", "STATUS_CODES", "SLOT", "LayoutError",
           "PluginConfigError", "last_error", "params_from_config", "register"]
