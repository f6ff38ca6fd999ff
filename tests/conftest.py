"""Session set-up: the compiled pipeline is loaded (or compiled, once) before the first test.

Tests start real ``hydrosim`` processes and read what they print; with the compiled-code cache warm, none of
them compiles, so none prints the one-time "compiling the pipeline" lines (hydrosim.precompile).
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _compiled_pipeline():
    from hydrosim.precompile import prepare

    prepare()


@pytest.fixture
def python_sigint():
    """SIGINT raising KeyboardInterrupt (Python's default handler) for the test, whatever the process was started
    with: a shell's background job starts with SIGINT ignored, and Python then installs no handler."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
