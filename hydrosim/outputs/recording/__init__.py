"""Rerun output: Traces as a Rerun recording (.rrd file or live viewer), laid out for a control engineer.

Everything here is a pure function of the Trace(s) (and, when given, their scenarios, read into a
:class:`~hydrosim.outputs.recording.context.RunContext`: facts, gains, limits, the observer's nominal plant) and
is never called inside the simulation step loop. Temporal data is logged in batches with ``send_columns`` (one
call per entity), never per sample. The layout is in docs/recordings.md. One concept a module:

- :mod:`~hydrosim.outputs.recording.paths`: entity paths, the ``sim_time`` timeline, colours, batched series;
- :mod:`~hydrosim.outputs.recording.geometry`: the 3D arm and cylinders, the 3D view's eye;
- :mod:`~hydrosim.outputs.recording.series`: which joints get which plots, and a run's series;
- :mod:`~hydrosim.outputs.recording.views`: the default layout, the application id, the name;
- :mod:`~hydrosim.outputs.recording.writing`: one file, in this process (properties, events, atomic write);
- :mod:`~hydrosim.outputs.recording.sinks`: :func:`write_recording` (the writer process or here) and
  :class:`LiveViewer`;
- :mod:`~hydrosim.outputs.recording.context`: what a recording needs of a scenario, as plain data.

Every recording is a comparison: a single run is a comparison of one, labelled ``run``. Under each run's root
``/<label>`` (escaped): ``joints/<joint>/<plot>`` (and ``.../given``, ``.../limits``, ``.../faults``,
``joints/<joint>/diff``: see :mod:`~hydrosim.outputs.recording.series`), ``world/arm/<body>``,
``world/cylinders/barrel`` and ``.../rod``, ``events``. Recording properties: ``scenario`` and ``runs/<label>``.

Importing this package does not import Rerun: the names below load their module on first use, and
:func:`write_recording` imports Rerun only when it writes in this process.
"""

from __future__ import annotations

import importlib

_NAMES = {
    "SINGLE_LABEL": "paths", "TIMELINE": "paths", "PALETTE": "paths", "entity_root": "paths",
    "joint_entity": "paths", "sim_time_ns": "paths", "changing_rows": "paths", "run_color": "paths",
    "time_column": "paths", "send_series": "paths",
    "POSE_PERIOD_S": "geometry", "GHOST_ALPHA": "geometry", "FLOOR_MARGIN": "geometry", "pose_rows": "geometry",
    "site_positions": "geometry", "tendons": "geometry", "camera_eye": "geometry", "workspace_radius": "geometry",
    "log_trace": "series", "plan": "series", "shared_inputs": "series",
    "blueprint": "views", "layout_application_id": "views", "recording_name": "views",
    "write_here": "writing", "release_streams": "writing",
    "write_recording": "sinks", "begin_recording": "sinks", "PendingRecording": "sinks", "start_writer": "sinks",
    "stop_writer": "sinks", "writer_pid": "sinks",
    "LiveViewer": "sinks",
    "RunContext": "context", "run_context": "context",
}
_MODULES = ("paths", "geometry", "series", "views", "writing", "sinks", "context")

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _NAMES:
        value = getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_NAMES) | set(_MODULES))
