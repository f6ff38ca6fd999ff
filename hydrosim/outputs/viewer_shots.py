"""Screenshots of recordings in the real Rerun viewer, headless (for docs/tools/render_recordings.py and
tests/test_viewer.py).

Needs a Vulkan driver: on Debian, ``apt-get install mesa-vulkan-drivers`` (lavapipe, software; about 1 s a
frame on 2 cores). :func:`viewer_unavailable` says why the viewer cannot run here, or None.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path

LAVAPIPE = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
WINDOW = (1920, 1080)


def viewer_unavailable() -> str | None:
    """Why a headless viewer cannot run here (no software Vulkan driver), or None."""
    if not Path(LAVAPIPE).is_file() and "VK_ICD_FILENAMES" not in os.environ:
        return f"no Vulkan driver: {LAVAPIPE} is missing (apt-get install -y mesa-vulkan-drivers)"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def headless_viewer(size: tuple[int, int] = WINDOW):
    """A spawned headless ``rr.Viewer`` (software Vulkan), quit on exit."""
    import rerun as rr

    if Path(LAVAPIPE).is_file():
        os.environ.setdefault("VK_ICD_FILENAMES", LAVAPIPE)
    os.environ.setdefault("RERUN_ANALYTICS", "false")
    exe = Path(sys.executable).with_name("rerun")  # the venv's viewer, also when the venv is not on PATH
    viewer = rr.Viewer.spawn(headless=True, port=free_port(), hide_welcome_screen=True,
                             executable_path=str(exe) if exe.is_file() else None,
                             extra_args=["--window-size", f"{size[0]}x{size[1]}"])
    try:
        yield viewer
    finally:
        viewer.quit()


def wait_loaded(viewer, timeout_s: float = 60.0):
    """The viewer's state once it is no longer loading."""
    deadline = time.monotonic() + timeout_s
    state = viewer.get_state()
    while getattr(state, "loading", False) and time.monotonic() < deadline:
        time.sleep(0.2)
        state = viewer.get_state()
    return state


def show(viewer, rrd: str | Path, t: float | None = None):
    """Open ``rrd``, wait for it, pause at ``t`` seconds (default: the end); return the viewer's state."""
    viewer.open(str(Path(rrd).resolve()))
    state = wait_loaded(viewer)
    if t is not None:
        viewer.set_time("sim_time", duration=float(t), play_state="paused")
    else:
        viewer.set_time("sim_time", play_state="paused")
    return state
