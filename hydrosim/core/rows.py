"""The layouts of a run's trace rows, shared by the compiled pipeline (:mod:`hydrosim.core.pipeline`) and the
load-time size check (:mod:`hydrosim.core.budget`), which must not import the pipeline (it is compiled code).

- ``LANE_BASE``: a joint's own lanes of the trace (``LANE[i]``), then its law's signals, its observer's, its
  faults' columns;
- ``PHYS_BASE``: the pipeline's own signals of the physics row (``PHYS[i]``), then the actuator kind's
  ``signals``;
- ``REF_ROWS``: the rows of a joint's reference (``REF[i]``);
- ``BODY_POSE``: per body and row, the position (3) and the orientation quaternion (4) logged.
"""

from __future__ import annotations

from controllers.layout import Layout

LANE_BASE = Layout("lane", ("q", "qd", "y", "u"))
PHYS_BASE = Layout("phys", ("applied", "qdd"))
REF_ROWS = Layout("reference", ("x", "xd", "xdd"))
BODY_POSE = Layout("body.pose", ("x", "y", "z", "qw", "qx", "qy", "qz"))
