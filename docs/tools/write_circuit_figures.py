"""Write docs/circuit_figures.json, the figures docs/hydraulics.md quotes (run from the checkout's root).

The figures are what the checks of tests/test_circuit.py measure (the circuit against Radau, closed forms and
conservation; the supply's sag). This runs those tests in the mode that writes what they measure
(``HYDROSIM_WRITE_FIGURES=1``); without it, the same tests check the committed file (to 1e-4).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

if __name__ == "__main__":
    env = {**os.environ, "HYDROSIM_WRITE_FIGURES": "1"}
    sys.exit(subprocess.call([sys.executable, "-m", "pytest", "-q", str(ROOT / "tests" / "test_circuit.py")],
                             cwd=ROOT, env=env))
