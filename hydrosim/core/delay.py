"""The bound on a joint's computational delay (``joints.<joint>.computation_delay``, in samples).

The scenario validates against it and the sample pipeline keeps that many pending commands per joint: one
number both read, in a module that imports nothing (so that the compiled pipeline is not built from the
scenario layer, nor the scenario layer from the compiled pipeline).
"""

MAX_COMPUTATION_DELAY = 8
"""The largest ``joints.<joint>.computation_delay``, in samples (the pipeline keeps that many commands)."""
