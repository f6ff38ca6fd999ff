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
SMALL = (1440, 900)  # the smallest window the layout is made for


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


def blueprint_entries(viewer) -> dict:
    bp = viewer.get_blueprint()
    return dict(bp.blueprint)


def tab_chain(entries: dict, view_id) -> list[tuple[str, str]]:
    """(Tabs container path, its child on the way) from the root down to the view ``view_id``: the tabs to make
    active to show it. ``entries``: the viewer's blueprint (``get_blueprint``), keyed by entity path."""
    parent: dict[str, str] = {}
    kind: dict[str, str] = {}
    for path, value in entries.items():
        c = value.get("ContainerBlueprint") if isinstance(value, dict) else None
        if not c:
            continue
        key = path.lstrip("/")
        kind[key] = c.get("container_kind", "")
        contents = c.get("contents") or []
        for child in [contents] if isinstance(contents, str) else contents:
            parent[child] = key
    chain, node = [], f"view/{view_id}"
    while node in parent:
        up = parent[node]
        if kind.get(up) == "Tabs":
            chain.append((up, node))
        node = up
    return chain[::-1]


def show_view(viewer, view_id, entries: dict | None = None) -> None:
    """Make the tabs above the view active, so that it is on screen."""
    entries = blueprint_entries(viewer) if entries is None else entries
    for container, child in tab_chain(entries, view_id):
        viewer.set_blueprint({f"/{container}": {"ContainerBlueprint": {"active_tab": child}}}, of="recording",
                             mode="partial")


def axis_labels(png: bytes, band_px: int = 24, min_gap_px: int = 6, min_width_px: int = 6) -> list[tuple[int, int]]:
    """The text labels under a time series view's time axis, as (first, last) pixel columns, from the view's
    own screenshot (``take_screenshot(view_id)``): the bottom ``band_px`` rows hold the tick labels, light text
    on the dark background (brighter than the grid lines, below the plot frame). Columns with text pixels are
    grouped into labels separated by at least ``min_gap_px`` empty columns; groups narrower than
    ``min_width_px`` (the time cursor, a grid line) are not text. A plot whose time axis reads has several labels
    along its width; one too narrow shows ``+0s`` only, or none."""
    import io

    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("L")).astype(int)
    band = img[-band_px:]
    background = int(np.median(band))
    text = band > background + 90  # tick labels: light grey on a near-black background
    cols = np.flatnonzero(text.any(axis=0))
    labels: list[list[int]] = []
    for c in cols:
        if labels and c - labels[-1][1] <= min_gap_px:
            labels[-1][1] = int(c)
        else:
            labels.append([int(c), int(c)])
    return [(a, b) for a, b in labels if b - a + 1 >= min_width_px]
