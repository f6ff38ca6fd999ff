"""Tests of controllers named by module and class in a scenario: loaded only with the opt-in
(``allow_code``), their gains checked, a failing import an input error."""

from __future__ import annotations

import sys

import pytest
from scenario_support import BASE, ELBOW_STEP, load_error, load_text, round_trip

from hydrosim.core import scenario as sc
from hydrosim.errors import InputError

# --- user controllers -----------------------------------------------------------------------------------

USER_MODULE = '''
from dataclasses import dataclass

from controllers.base import Controller


@dataclass(frozen=True)
class SpringGains:
    k: float = 1.0
    invert: bool = False


class Spring(Controller):
    name = "spring"
    Gains = SpringGains

    def __init__(self, gains, dt):
        super().__init__()
        self.gains, self.dt = gains, dt

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return self.gains.k * (xd - y)
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    name = "hydrosim_test_user_ctl"
    pkg = tmp_path / "user"
    pkg.mkdir()
    (pkg / f"{name}.py").write_text(USER_MODULE, encoding="utf-8")
    monkeypatch.syspath_prepend(str(pkg))
    yield name
    sys.modules.pop(name, None)


def test_user_controller_by_module_and_class(tmp_path, user_module):
    s = load_text(tmp_path, BASE + f"""
        [joints.elbow]
        controller = "{user_module}:Spring"
        gains = {{ k = 2.5, invert = true }}
    """, allow_code=True)
    elbow = s.joint("elbow")
    assert elbow.controller == f"{user_module}:Spring"
    assert elbow.controller_cls.__name__ == "Spring"
    assert elbow.controller_cls.__module__ == user_module
    assert elbow.gains == elbow.controller_cls.Gains(k=2.5, invert=True)
    assert elbow.controller_cls(elbow.gains, 0.001).update(0.0, 0.1, 0.3, 0.0, 0.0) == pytest.approx(0.5)
    round_trip(s)


def test_user_controller_gain_errors(tmp_path, user_module):
    msg = load_error(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\ngains = {{ kk = 1 }}\n",
                     allow_code=True)
    assert "joints.elbow.gains.kk: unknown gain (did you mean 'k'?)" in msg
    msg = load_error(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n"
                                      "gains = { invert = 1 }\n", allow_code=True)
    assert "joints.elbow.gains.invert: expected true or false" in msg


def test_user_module_that_fails_to_import_is_an_input_error(tmp_path, monkeypatch):
    (tmp_path / "broken_law.py").write_text("def oops(:\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError, match="cannot load controller 'broken_law:Law': SyntaxError"):
        sc.load(ELBOW_STEP, controllers={"elbow": "broken_law:Law"}, allow_code=True)


def test_code_named_by_a_file_is_not_imported_without_the_opt_in(tmp_path, user_module):
    """A scenario file is data: a module:Class controller (or gains_for key) is refused, unimported, unless
    the person running it allows code; the refusal comes before any other check of the file."""
    for text in (f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n",
                 f"[joints.elbow]\ncontroller = 'pid'\n[joints.elbow.gains_for.'{user_module}:Spring']\nk = 1.0\n"):
        msg = load_error(tmp_path, BASE + text)
        assert "names Python code outside the registry" in msg and "--allow-code" in msg
        assert user_module not in sys.modules  # nothing was imported
    s = load_text(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n", allow_code=True)
    assert user_module in sys.modules and s.allow_code
    assert s.replace({"duration": 0.5}).joint("elbow").controller_cls.__name__ == "Spring"  # replace keeps it
