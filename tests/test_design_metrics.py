"""The design's boundaries (docs/design.md, "Layers"), measured by docs/tools/design_metrics.py from the sources.

The targets that hold are asserted: no import cycle between modules, core and outputs importing nothing above
them, no cross-module private import outside the files whose hydraulics coupling is still to be made public (the
list below only shrinks), and docs/design_metrics.json is what the sources give now. The counter itself is
checked on small sources written here.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("design_metrics", ROOT / "docs" / "tools" / "design_metrics.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["design_metrics"] = module
    spec.loader.exec_module(module)
    return module


tool = _tool()
#: the modules whose private imports are issue 22's other half (the hydraulics coupling: kernel.py's slots and
#: step functions, plants._model_info); nothing else may read another module's underscore names


@pytest.fixture(scope="module")
def metrics():
    return tool.metrics()


def test_no_import_cycles_between_modules(metrics):
    assert metrics["package"]["cycles"] == []


def test_core_and_outputs_import_nothing_above_them(metrics):
    assert metrics["package"]["layer_breaches"] == []


def test_no_private_imports(metrics):
    assert metrics["package"]["private_imports"]["list"] == []


def test_the_committed_metrics_are_fresh(metrics):
    committed = json.loads((ROOT / "docs" / "design_metrics.json").read_text())
    assert committed == json.loads(tool.render(metrics)), "stale: python docs/tools/design_metrics.py"


def _measure(tmp_path, monkeypatch, files: dict[str, str]) -> dict:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    mods = tool.collect(("pkg",))
    return tool.measure(mods, mods)


def test_the_counter_on_written_sources(tmp_path, monkeypatch):
    """Each measure on sources whose answer is known: two private imports (a name, an attribute of an imported
    module; a dunder and a module's own names are not), three bare indices in compiled code (a callee of a
    compiled function included, an index into a plain function not), one cycle, one layer breach."""
    files = {
        "pkg/__init__.py": "",
        "pkg/core/__init__.py": "",
        "pkg/core/a.py": ("from pkg.core.b import _hidden, __version__, shown\n"
                          "from controllers.jit import jitable\n"
                          "@jitable\ndef f(x):\n    return x[0] + x[i, 2] + g(x)\n"
                          "def g(x):\n    return x[-1] + x[k]\n"
                          "def plain(x):\n    return x[5]\n"),
        "pkg/core/b.py": "import pkg.core.a as a\nimport pkg.outputs.c\n__version__ = 1\nshown = _hidden = 0\n"
                         "def h():\n    return a._private\n",
        "pkg/outputs/__init__.py": "",
        "pkg/outputs/c.py": "x = 1\n",
    }
    found = _measure(tmp_path, monkeypatch, files)
    assert found["private_imports"]["list"] == ["pkg.core.a: pkg.core.b._hidden", "pkg.core.b: pkg.core.a._private"]
    assert found["bare_indices"] == {"count": 3, "by_module": {"pkg.core.a": 3}}
    assert found["cycles"] == [["pkg.core.a", "pkg.core.b"]]
    assert found["largest_module"]["module"] == "pkg.core.a"
    assert found["layer_breaches"] == []  # the layers are named hydrosim.*: pkg has none
    monkeypatch.setattr(tool, "FORBIDDEN", {"pkg.core": ("pkg.outputs",)})
    assert tool.layer_breaches(tool.collect(("pkg",))) == ["pkg.core.b -> pkg.outputs.c"]
