"""Hostile input to the scenario loader: any TOML document, any value at any key path.

The loader either returns a Scenario or raises InputError with a one-line message naming the file;
never another exception (a traceback for the user).
"""

from __future__ import annotations

import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tests_support import ROOT, key_paths

import hydrosim
from hydrosim.core.overrides import set_path
from hydrosim.core.scenario import from_dict
from hydrosim.errors import InputError

SOURCES = [ROOT / "scenarios" / n for n in ("elbow_step.toml", "three_joint_demo.toml", "paper_spo_sine.toml",
                                             "elbow_hydraulic_sine.toml", "paper_smc_vs_pdsmc.toml")]
DOCS = [tomllib.loads(p.read_text()) for p in SOURCES]

scalars = st.one_of(
    st.booleans(), st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from([0, -1, 1e-12, 1e300, -1e300, "", "pid", "sine", "servo_valve", "arm", "nan"]),
)

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                        st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=6)


ALL_PATHS = sorted({p for doc in DOCS for p in key_paths(doc)})


def _check(doc) -> None:
    try:
        from_dict(doc, "fuzz.toml")
    except InputError as exc:
        msg = str(exc)
        assert msg.startswith("fuzz.toml") and "\n" not in msg, msg


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc_index=st.integers(0, len(DOCS) - 1), path=st.sampled_from(ALL_PATHS), value=values)
def test_any_value_at_any_key_path(doc_index, path, value):
    import copy

    doc = copy.deepcopy(DOCS[doc_index])
    node = doc
    for part in path[:-1]:
        child = node.get(part) if isinstance(node, dict) else None
        if not isinstance(child, dict):
            child = node[part] = {} if isinstance(node, dict) else None
            if child is None:
                return
        node = child
    node[path[-1]] = value
    _check(doc)


@settings(max_examples=200, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(["name", "duration", "physics_dt", "seed", "plant", "joints",
                                            "default", "integrator", "x"]), values, max_size=6))
def test_any_top_level_document(doc):
    _check(doc)


@settings(max_examples=200, deadline=None)
@given(key=st.text(min_size=1, max_size=30), raw=st.text(max_size=30))
def test_any_override_on_the_command_line(key, raw):
    from hydrosim.core.overrides import parse_override

    try:
        k, v = parse_override(f"{key}={raw}")
        doc = tomllib.loads(SOURCES[0].read_text())
        set_path(doc, k, v, "fuzz.toml")
        _check(doc)
    except InputError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("text", ["", "=", "[[joints]]", "name = 'x'\n[plant]\nmodel = 3", "a.b.c = [1, {x = 2}]",
                                  "duration = 1e400", "seed = 9999999999999999999999"])
def test_odd_files_are_input_errors(text, tmp_path):
    path = tmp_path / "odd.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        hydrosim.load(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_huge_values_do_not_crash_the_loader():
    doc = tomllib.loads(SOURCES[0].read_text())
    for key, value in [("duration", 1e300), ("physics_dt", 1e-300), ("seed", 2**62),
                       ("joints.elbow.control_dt", 1e300), ("joints.elbow.gains.kp", 1e308)]:
        d = tomllib.loads(SOURCES[0].read_text())
        set_path(d, key, value, "fuzz.toml")
        _check(d)
    assert math.isfinite(doc["duration"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(ALL_PATHS), value=values)
def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, path, value):
    import copy

    import tomli_w

    from hydrosim.cli import main

    doc = copy.deepcopy(DOCS[0])
    try:
        set_path(doc, ".".join(path), value, "fuzz.toml")
        text = tomli_w.dumps(doc)
    except (InputError, TypeError, ValueError):
        return  # not expressible as a TOML file
    try:
        from_dict(tomllib.loads(text), "x")
        return  # a valid scenario: not this test's business (it could run for a long time)
    except InputError:
        pass
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["run", str(f), "--out", str(out)])
    lines = err.getvalue().strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith(f"error: {f}"), err.getvalue()
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())
