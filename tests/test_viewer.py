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
from hydrosim.outputs.viewer_shots import (
    SMALL,
    axis_labels,
    blueprint_entries,
    headless_viewer,
    show,
    show_view,
    viewer_unavailable,
)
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
                show_view(viewer, matches[0].view_id)  # its tabs active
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
        # the faults view sits in the "actuator & hydraulics" sub-tab: its first frames after the tab is made
        # active may not have its lines yet, so it is captured until they are there (or the time is up)
        active = recording.paths.PALETTE[3]  # faults_active (count), the plot's fourth line: 1 from 1 s
        got = {}

        def drawn() -> bool:
            got["png"], got["state"] = _shot(viewer, "faults [value while on, 0 = off]")
            return _pixels_near(got["png"], active) > 20

        wait_until(drawn, 30.0, "the faults view's lines")
        (tmp_path / "faults.png").write_bytes(got["png"])
        assert len(got["state"].recordings) == 3


def _width(png: bytes) -> int:
    from PIL import Image

    return Image.open(io.BytesIO(png)).size[0]


def _view_shot(viewer, view_id, entries, timeout_s: float = 30.0) -> bytes:
    got: dict = {}

    def painted() -> bool:
        try:
            show_view(viewer, view_id, entries)
            got["png"] = viewer.take_screenshot(view_id)
            return True
        except ConnectionError:
            return False

    wait_until(painted, timeout_s, f"the view {view_id}")
    return got["png"]


@pytest.mark.parametrize("what", ["run", "comparison"])
def test_every_plot_has_readable_time_labels_at_1440x900(tmp_path, what):
    """At 1440x900 every plot, in every tab, labels its time axis along its width (the old four-column grids
    showed "+0s" only, or no label at all). Each view is shown (its tabs made active) and captured alone; the
    labels are the light text in the band under the plot (viewer_shots.axis_labels)."""
    if what == "run":
        r = run_scenario(load(ROOT / "scenarios/three_joint_demo.toml", {"duration": 4.0}))
        rrd = tmp_path / "run.rrd"
        write_recording(rrd, r.trace, scenarios=r.scenario)
    else:
        compare(load(ROOT / "scenarios/elbow_hydraulic_sine.toml", {"duration": 4.0}), "elbow",
                ["smcspo", "pdsmcspo"], matched=True, out=tmp_path / "cmp")
        rrd = tmp_path / "cmp" / "recording.rrd"
    with headless_viewer(SMALL) as viewer:
        show(viewer, rrd, t=3.9)

        def plots() -> list:
            return [v for v in viewer.get_state().views if v.view_class == "TimeSeries"]

        wait_until(lambda: len(plots()) >= 8, 30.0, "the recording's plots")
        entries = blueprint_entries(viewer)
        for view in plots():
            png = _view_shot(viewer, view.view_id, entries)
            width = _width(png)
            labels = axis_labels(png)
            assert len(labels) >= 3, (view.name, labels)  # +0s, +1s, +2s, ...: four seconds on the axis
            assert labels[0][0] < width / 4 and labels[-1][1] > width / 2, (view.name, labels, width)
