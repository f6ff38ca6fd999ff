"""The docs' figures are generated, never typed: docs/performance.md is what benchmarks/render_performance.py
makes of the committed benchmark results."""

from __future__ import annotations

import sys

from tests_support import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import render_performance  # noqa: E402


def test_the_performance_page_is_generated_from_the_benchmark_results():
    page = (ROOT / "docs" / "performance.md").read_text()
    assert page == render_performance.render(render_performance.load_results())


def test_the_valve_cylinder_page_is_generated_from_the_code():
    sys.path.insert(0, str(ROOT / "docs" / "tools"))
    import write_valve_cylinder

    assert (ROOT / "docs" / "valve_cylinder.md").read_text() == write_valve_cylinder.render()
