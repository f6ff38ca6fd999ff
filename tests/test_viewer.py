"""The recordings in the real Rerun viewer (headless, software Vulkan): a single run then a comparison then a
fault run, opened one after the other in one viewer, each shows its data.

The viewer keeps one layout per application id; each recording's application id names its layout
(hydrosim.outputs.recording), so a layout never hides another recording's entities. Checked from the viewer's
state (the views it shows) and from screenshots of single views (the runs' line colours are on screen).
Needs Debian's mesa-vulkan-drivers (.ci/run installs it); skipped with the reason when it is missing.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from tests_support import ROOT, wait_until

from hydrosim import load, run_scenario
from hydrosim.outputs import recording
from hydrosim.outputs.recording import write_recording
from hydrosim.outputs.viewer_shots import headless_viewer, show, viewer_unavailable
from hydrosim.studies.compare import compare

pytestmark = [pytest.mark.slow, pytest.mark.skipif(viewer_unavailable() is not None,
                                                   reason=str(viewer_unavailable()))]


def _pixels_near(png: bytes, rgb, tol: int = 40) -> int:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return int(np.count_nonzero(np.all(np.abs(img - np.array(rgb)) <= tol, axis=-1)))


def _shot(viewer, name: str, timeout_s: float = 30.0) -> tuple[bytes, object]:
    """(PNG of the view named ``name``, the viewer's state): the views of a recording just opened are made
    on its first frames, so the state is read again until the view is there and can be painted."""
    got: dict = {}

    def painted() -> bool:
        state = viewer.get_state()
        got["state"] = state
        matches = [v for v in state.views if v.name == name]
        try:
            if matches:
                got["png"] = viewer.take_screenshot(matches[0].view_id)
                return True
        except ConnectionError:
            pass  # a view of the layout being replaced
        return False

    wait_until(painted, timeout_s, f"the view {name!r}")
    return got["png"], got["state"]


def test_single_run_then_comparison_then_fault_run_in_one_viewer(tmp_path):
    single = run_scenario(load(ROOT / "scenarios/elbow_step.toml", {"duration": 0.6}))
    write_recording(tmp_path / "single.rrd", single.trace, scenarios=single.scenario)
    compare(load(ROOT / "scenarios/paper_spo_step.toml", {"duration": 0.4}), "link", ["smcspo", "pdsmcspo"],
            out=tmp_path / "cmp")
    faults = run_scenario(load(ROOT / "scenarios/faults/actuator_faults.toml", {"duration": 1.5}))
    write_recording(tmp_path / "faults.rrd", faults.trace, scenarios=faults.scenario)

    with headless_viewer() as viewer:
        show(viewer, tmp_path / "single.rrd", t=0.5)
        png, _ = _shot(viewer, "angle [rad], + = link 3 out")
        (tmp_path / "single_angle.png").write_bytes(png)
        assert _pixels_near(png, recording.run_color(0)) > 20

        show(viewer, tmp_path / "cmp" / "recording.rrd", t=0.3)
        png, state = _shot(viewer, "error q - ref [rad]")
        (tmp_path / "cmp_error.png").write_bytes(png)
        assert len(state.recordings) == 2
        names = {v.name for v in state.views}
        assert "angle [rad], + about the joint axis" in names
        assert "angle [rad], + = link 3 out" not in names  # the single run's layout is not reused
        for run_index in (0, 1):  # both runs' lines, each in its colour
            assert _pixels_near(png, recording.run_color(run_index)) > 20, run_index
        viewer.save_screenshot(str(tmp_path / "comparison.png"))
        assert (tmp_path / "comparison.png").stat().st_size > 10_000

        show(viewer, tmp_path / "faults.rrd", t=1.4)
        png, state = _shot(viewer, "faults [value while on, 0 = off]")
        (tmp_path / "faults.png").write_bytes(png)
        assert len(state.recordings) == 3
        assert _pixels_near(png, recording._PALETTE[0]) > 20  # fault_0_supply_drop, from 1 s
