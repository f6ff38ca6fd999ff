"""The pipeline's components, each declared once in its own module (docs/design.md, "Recipes").

A component is data (its kind, code, named layouts, the trace column it changes) and its functions (compiled
per-sample or per-step ones, or a Python one called between rows). The sample pipeline
(:mod:`hydrosim.core.pipeline`) reads the declarations and dispatches by code; a component module never imports
the pipeline. Fault kinds: :mod:`.fault_kinds` (the one table: kind, code, where it acts, value, state,
validator), declared in :mod:`.sensor_faults`, :mod:`.command_faults` and :mod:`.edge_faults`.
"""

from hydrosim.core.components import command_faults, edge_faults, fault_kinds, sensor_faults

__all__ = ["command_faults", "edge_faults", "fault_kinds", "sensor_faults"]
