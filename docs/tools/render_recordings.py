"""Render the bundled recordings in the real Rerun viewer, headless, into docs/images/*.png.

    PYTHONPATH=. python docs/tools/render_recordings.py [--out docs/images] [--only NAME ...]

Each recording is written from a fresh run (:func:`hydrosim.run_scenario`, :func:`hydrosim.studies.compare.compare`),
then all are opened one after the other in one headless viewer (``rr.Viewer.spawn(headless=True)``, Debian's
``mesa-vulkan-drivers`` software Vulkan), paused at the end of the run and saved with the viewer's
``save_screenshot``: ``<name>.png`` at 1920x1080 and, for the entries of :data:`SMALL_TOO`,
``<name>_1440x900.png`` at 1440x900 (the smallest window the layout is made for). Opening them in one viewer is
also the check that no recording's layout hides another's data.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hydrosim import load, run_scenario  # noqa: E402
from hydrosim.outputs.recording import write_recording  # noqa: E402
from hydrosim.outputs.viewer_shots import SMALL, WINDOW, headless_viewer, show, viewer_unavailable  # noqa: E402
from hydrosim.studies.compare import compare  # noqa: E402

# name -> (scenario, None for a single run or (joint, controllers, matched) for a comparison)
RECORDINGS = {
    "three_joint_demo": ("scenarios/three_joint_demo.toml", None),
    "elbow_hydraulic_sine_compare": ("scenarios/elbow_hydraulic_sine.toml", ("elbow", ["smcspo", "pdsmcspo"], True)),
    "actuator_faults": ("scenarios/faults/actuator_faults.toml", None),
    "paper_smc_vs_pdsmc_compare": ("scenarios/paper_smc_vs_pdsmc.toml", ("link", ["smc", "pdsmc"], False)),
}


SMALL_TOO = ("elbow_hydraulic_sine_compare", "actuator_faults")


def write(name: str, tmp: Path) -> tuple[Path, float]:
    """The recording of one entry, and its end time (s)."""
    path, how = RECORDINGS[name]
    sc = load(ROOT / path)
    if how is None:
        r = run_scenario(sc)
        rrd = tmp / f"{name}.rrd"
        write_recording(rrd, r.trace, scenarios=r.scenario)
        return rrd, float(r.trace.t[-1])
    joint, controllers, matched = how
    results = compare(sc, joint, controllers, matched=matched, out=tmp / name)
    return tmp / name / "recording.rrd", float(next(iter(results.values())).trace.t[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "docs" / "images"))
    p.add_argument("--only", action="append", choices=list(RECORDINGS))
    args = p.parse_args(argv)
    why = viewer_unavailable()
    if why:
        print(f"cannot render: {why}", file=sys.stderr)
        return 1
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.only or list(RECORDINGS)
    with tempfile.TemporaryDirectory() as d:
        files = {name: write(name, Path(d)) for name in names}
        for size, suffix, which in ((WINDOW, "", names), (SMALL, "_1440x900", [n for n in names if n in SMALL_TOO])):
            if not which:
                continue
            with headless_viewer(size) as viewer:
                time.sleep(6.0)  # the viewer's start-up notice fades out
                for name in which:
                    rrd, t_end = files[name]
                    show(viewer, rrd, t=t_end)
                    time.sleep(2.0)
                    png = out / f"{name}{suffix}.png"
                    viewer.save_screenshot(str(png))
                    print(f"{png.relative_to(ROOT) if png.is_relative_to(ROOT) else png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
