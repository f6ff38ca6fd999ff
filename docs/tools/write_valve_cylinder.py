"""Write docs/valve_cylinder.md from the valve-cylinder package's own docstrings and parameter fields, so the
page and the code say the same thing (``tests/test_docs.py`` checks the committed page is what this makes).

    python docs/tools/write_valve_cylinder.py
"""

from __future__ import annotations

import dataclasses
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "valve_cylinder.md"
sys.path.insert(0, str(ROOT))


def render() -> str:
    from hydrosim.core.hydraulics import cylinder, equilibrium, kernel, params, physics

    out = ["# The valve-controlled cylinder: equations, scheme, parameters", "",
           "The project's own account of the servo-valve and cylinder model of the `servo_valve` actuator",
           "(`hydrosim/core/hydraulics/`), assembled from the package's module docstrings by",
           "`docs/tools/write_valve_cylinder.py`, so that the page and the code say the same thing. The hydraulic",
           "power unit that feeds several valves is in [hydraulics.md](hydraulics.md).", ""]
    for title, mod in (("Conventions and equations", physics), ("The discrete step", kernel),
                       ("Coupling to MuJoCo", cylinder), ("Equilibrium and linearisation", equilibrium)):
        out += [f"## {title} (`{mod.__name__}`)", "", textwrap.dedent(mod.__doc__ or "").strip(), ""]
    out += ["## Parameters (`ValveCylinderParams`, SI units; defaults: the elbow)", "",
            "| field | default | meaning |", "|---|---:|---|"]
    src = Path(params.__file__).read_text()
    for f in dataclasses.fields(params.ValveCylinderParams):
        i = src.find(f"    {f.name}: float")
        doc = ""
        if i >= 0:
            j = src.find('"""', i)
            doc = " ".join(src[j + 3: src.find('"""', j + 3)].split())
        out.append(f"| `{f.name}` | {f.default:.6g} | {doc} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    PAGE.write_text(render())
    print(f"written: {PAGE}")
