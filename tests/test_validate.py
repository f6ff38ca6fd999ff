"""Tests of hydrosim.core.validate: each checker's accept/reject boundary and the one-line message format."""

from __future__ import annotations

import math

import pytest

from hydrosim.core.validate import (
    boolean,
    check_choice,
    check_keys,
    check_number,
    join,
    number,
    string,
    table,
)
from hydrosim.errors import InputError

SRC = "runs/case.toml"


def _err(fn, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        fn(*args, **kwargs)
    return info.value


# --- message format -------------------------------------------------------------------------------------


def test_input_error_message_is_file_keypath_expected():
    err = InputError("a.toml", "joints.elbow.gains.kp", "expected a number")
    assert str(err) == "a.toml: joints.elbow.gains.kp: expected a number"
    assert (err.source, err.key, err.expected) == ("a.toml", "joints.elbow.gains.kp", "expected a number")


def test_input_error_leaves_out_empty_parts():
    assert str(InputError("a.toml", "", "file not found")) == "a.toml: file not found"
    assert str(InputError("", "seed", "expected an integer")) == "seed: expected an integer"


def test_checker_message_is_one_line_with_file_and_full_key_path():
    err = _err(number, {"kp": "high"}, "kp", "joints.elbow.gains", SRC)
    msg = str(err)
    assert "\n" not in msg
    assert msg == f"{SRC}: joints.elbow.gains.kp: expected a number, got string 'high'"
    assert err.key == "joints.elbow.gains.kp"


def test_join():
    assert join("", "duration") == "duration"
    assert join("joints.elbow", "gains") == "joints.elbow.gains"


# --- check_keys -----------------------------------------------------------------------------------------


def test_check_keys_accepts_subset_of_allowed():
    check_keys({"a": 1, "b": 2}, ("a", "b", "c"), "t", SRC)  # no exception
    check_keys({}, ("a",), "t", SRC)


def test_check_keys_suggests_nearest_name():
    err = _err(check_keys, {"durration": 3.0}, ("name", "duration", "physics_dt"), "", SRC)
    assert err.key == "durration"
    assert "unknown key (did you mean 'duration'?)" in str(err)
    assert "expected one of: name, duration, physics_dt" in str(err)
    assert str(err).startswith(f"{SRC}: durration: ")


def test_check_keys_no_suggestion_when_nothing_is_close():
    err = _err(check_keys, {"zzzzzz": 1}, ("name", "duration"), "plant", SRC)
    assert err.key == "plant.zzzzzz"
    assert "did you mean" not in str(err)
    assert "expected one of: name, duration" in str(err)


# --- number / check_number ------------------------------------------------------------------------------


def test_number_returns_float_and_default():
    assert number({"x": 3}, "x", "", SRC) == 3.0
    assert type(number({"x": 3}, "x", "", SRC)) is float
    assert number({}, "x", "", SRC, 0.25) == 0.25
    assert number({}, "x", "", SRC, None) is None


def test_number_missing_without_default():
    err = _err(number, {}, "duration", "", SRC)
    assert str(err) == f"{SRC}: duration: missing value"


@pytest.mark.parametrize("value", [True, False])
def test_booleans_are_not_numbers(value):
    err = _err(check_number, value, "kp", SRC)
    assert f"expected a number, got boolean {str(value).lower()}" in str(err)


@pytest.mark.parametrize("value, got", [("3", "string '3'"), ([1], "an array"), ({"a": 1}, "a table"),
                                        (None, "NoneType None")])
def test_non_numbers_rejected_with_description(value, got):
    err = _err(check_number, value, "duration", SRC)
    assert str(err) == f"{SRC}: duration: expected a number, got {got}"


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(value):
    err = _err(check_number, value, "duration", SRC)
    assert "expected a finite number" in str(err)


def test_minimum_is_inclusive():
    assert check_number(0.0, "k", SRC, minimum=0.0) == 0.0
    assert check_number(0, "k", SRC, minimum=0.0) == 0.0
    err = _err(check_number, -1e-12, "k", SRC, minimum=0.0)
    assert "expected a number >= 0.0" in str(err)


def test_exclusive_minimum_excludes_the_bound():
    assert check_number(1e-12, "k", SRC, exclusive_minimum=0.0) == 1e-12
    err = _err(check_number, 0.0, "physics_dt", SRC, exclusive_minimum=0.0)
    assert str(err) == f"{SRC}: physics_dt: expected a number > 0.0, got 0.0"
    assert "> 0.0" in str(_err(check_number, -1, "k", SRC, exclusive_minimum=0.0))


def test_maximum_is_inclusive():
    assert check_number(0.1, "k", SRC, maximum=0.1) == 0.1
    err = _err(check_number, 0.1000001, "k", SRC, maximum=0.1)
    assert "expected a number <= 0.1" in str(err)


def test_integer_accepts_whole_numbers_and_returns_int():
    assert check_number(3, "seed", SRC, integer=True) == 3
    assert type(check_number(3, "seed", SRC, integer=True)) is int
    value = check_number(4.0, "seed", SRC, integer=True)
    assert value == 4 and type(value) is int


def test_integer_rejects_fraction():
    err = _err(check_number, 2.5, "seed", SRC, integer=True)
    assert str(err) == f"{SRC}: seed: expected a whole number, got 2.5"


def test_integer_with_minimum():
    err = _err(check_number, -1, "seed", SRC, minimum=0, integer=True)
    assert "expected a number >= 0" in str(err)


# --- string / choices / boolean / table -----------------------------------------------------------------


def test_string_choices_accept_and_reject_with_suggestion():
    choices = ("euler", "rk4", "implicit", "implicitfast")
    assert string({"i": "rk4"}, "i", "", SRC, choices=choices) == "rk4"
    err = _err(string, {"integrator": "implicitfst"}, "integrator", "", SRC, choices=choices)
    assert err.key == "integrator"
    assert "unknown value 'implicitfst' (did you mean 'implicitfast'?)" in str(err)
    assert "expected one of: euler, rk4, implicit, implicitfast" in str(err)


def test_string_default_and_missing():
    assert string({}, "i", "", SRC, "implicitfast") == "implicitfast"
    assert str(_err(string, {}, "name", "", SRC)) == f"{SRC}: name: missing value"


@pytest.mark.parametrize("value, got", [("", "string ''"), (3, "int 3"), (True, "boolean true")])
def test_string_rejects_empty_and_non_strings(value, got):
    err = _err(string, {"name": value}, "name", "", SRC)
    assert str(err) == f"{SRC}: name: expected a non-empty string, got {got}"


def test_check_choice_what_and_no_suggestion():
    err = _err(check_choice, "wrist", ("base", "shoulder", "elbow"), "joints.wrist", SRC, "joint")
    assert str(err) == f"{SRC}: joints.wrist: unknown joint 'wrist'; expected one of: base, shoulder, elbow"


def test_boolean():
    assert boolean({"g": False}, "g", "plant", SRC) is False
    assert boolean({}, "g", "plant", SRC, True) is True
    err = _err(boolean, {"gravity": 1}, "gravity", "plant", SRC)
    assert str(err) == f"{SRC}: plant.gravity: expected true or false, got int 1"


def test_table():
    src = {"plant": {"model": "arm"}}
    got = table(src, "plant", "", SRC)
    assert got == {"model": "arm"}
    got["model"] = "changed"  # a copy: the document is not modified
    assert src["plant"]["model"] == "arm"
    assert table({}, "default", "", SRC, {}) == {}
    assert str(_err(table, {}, "plant", "", SRC)) == f"{SRC}: plant: missing table"
    err = _err(table, {"plant": "arm"}, "plant", "", SRC)
    assert str(err) == f"{SRC}: plant: expected a table, got string 'arm'"
