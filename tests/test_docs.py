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


def test_the_readmes_suite_and_compile_figures_are_the_measured_ones():
    """README's quick start quotes the suite's size and time and the first compile's CPU time: they are the
    figures of docs/performance/startup.json (``python benchmarks/bench_startup.py --suite``)."""
    import json
    import re

    st = json.loads((ROOT / "docs" / "performance" / "startup.json").read_text())
    readme = (ROOT / "README.md").read_text()
    tests, minutes = re.search(r"make test +# the whole test suite: (\d+) tests in about (\d+) min", readme).groups()
    assert int(tests) == st["make_test"]["tests"]
    assert int(minutes) == round(st["make_test"]["wall_s"] / 60)
    compile_s = re.search(r"about (\d+) s of CPU", readme).group(1)
    assert int(compile_s) == round(st["first_compile"]["cpu_s"])
