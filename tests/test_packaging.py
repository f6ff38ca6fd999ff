"""The wheel's package list (pyproject.toml) names every package of the source tree (quick: the install tests that
would catch a missing one build a wheel and are slow)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_folder_is_in_the_wheels_list():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("hydrosim", "controllers")
             for p in (ROOT / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert "hydrosim.core.actuators" in found  # the walk sees nested packages
    assert found - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"
