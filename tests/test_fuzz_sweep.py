"""Hostile input to the sweep loader: any value at any key path of a sweep file.

load_sweep either returns a sweep or raises InputError with a one-line message naming the file; the CLI
then exits 2 with that line and writes nothing.
"""

from __future__ import annotations

import copy
import tomllib

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tests_support import ROOT, key_paths

from hydrosim.errors import InputError
from hydrosim.studies.sweep import load_sweep

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

SWEEPS = [ROOT / "scenarios" / "sweeps" / n for n in ("lambda_grid.toml", "mismatch_mc.toml")]
DOCS = [tomllib.loads(p.read_text()) for p in SWEEPS]

scalars = st.one_of(st.booleans(), st.integers(min_value=-(2**63), max_value=2**63 - 1),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=10),
                    st.sampled_from([0, -1, 1e300, "", "uniform", "normal", "loguniform", "smcspo", "link",
                                     "joints.link.gains.lam", "plant.J", "../paper_spo_sine.toml"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                        st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=5)


PATHS = sorted({(i, p) for i, doc in enumerate(DOCS) for p in key_paths(doc)})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(where=st.sampled_from(PATHS), value=values)
def test_any_value_at_any_key_path_of_a_sweep_file(tmp_path, where, value):
    index, path = where
    doc = copy.deepcopy(DOCS[index])
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return  # not expressible in TOML
    f = SWEEPS[index].parent / f".fuzz_{tmp_path.name}.toml"  # beside the original: relative paths resolve
    try:
        f.write_text(text)
        try:
            load_sweep(f)
        except InputError as exc:
            msg = str(exc)
            assert msg.startswith(str(f)) and "\n" not in msg, msg
    finally:
        f.unlink(missing_ok=True)
