"""Small helpers that check values read from a scenario file and name the key path when they fail."""

from __future__ import annotations

import math
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from controllers.keys import check_known, suggest
from hydrosim.errors import InputError

_MISSING = object()


#: the largest file a scenario or sweep may be, bytes (the bundled ones are a few kB)
MAX_FILE_BYTES = 1 << 20


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; an unreadable or malformed file is an :class:`InputError` naming it.

    Only a regular file of at most :data:`MAX_FILE_BYTES` is read: a FIFO, a device (``/dev/zero``) or a
    directory is refused before a byte is read (opened without blocking, checked with ``fstat``)."""
    return parse_toml(read_text(path), str(path))


def read_text(path: str | Path) -> str:
    """The text of an input file (every file a command reads goes through here): only a regular file of at
    most :data:`MAX_FILE_BYTES`, opened without blocking and checked with ``fstat`` before a byte is read (a
    FIFO, a device such as ``/dev/zero`` or a directory is refused); UTF-8. An :class:`InputError` naming
    the file otherwise."""
    source = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise InputError(source, "", "file not found") from None
    except OSError as exc:
        raise InputError(source, "", f"cannot read the file ({exc.__class__.__name__})") from None
    except ValueError:  # e.g. a NUL byte in the path
        raise InputError(source, "", "not a valid file path") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(source, "", "expected a regular file (not a directory, FIFO or device)")
        if st.st_size > MAX_FILE_BYTES:
            raise InputError(source, "", f"expected a file of at most {MAX_FILE_BYTES} bytes, got {st.st_size}")
        with os.fdopen(fd, "rb", closefd=True) as f:
            fd = -1
            data = f.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise InputError(source, "", f"expected a file of at most {MAX_FILE_BYTES} bytes")
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(source, "", "cannot read the file (not UTF-8 text)") from None
    except OSError as exc:
        raise InputError(source, "", f"cannot read the file ({exc.__class__.__name__})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    return text


def parse_toml(text: str, source: str) -> dict:
    """TOML text (of the file ``source``) as a dict; malformed or nested past the reader: InputError."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "", f"malformed TOML: {exc}") from None
    except RecursionError:
        raise InputError(source, "", "malformed TOML: nested too deeply") from None


def join(path: str, key: str) -> str:
    """The key path ``path.key`` (or ``key`` at the top level)."""
    return f"{path}.{key}" if path else key


def check_keys(table: Mapping[str, Any], allowed: Iterable[str], path: str, source: str) -> None:
    """Reject any key of ``table`` not in ``allowed``, suggesting the nearest valid name."""
    check_known(table, allowed, lambda key, expected: InputError(source, join(path, key), expected))


def table(parent: Mapping[str, Any], key: str, path: str, source: str, default=_MISSING) -> dict:
    """``parent[key]`` as a table (dict); missing gives ``default`` (or an error if none is given)."""
    if key not in parent:
        if default is _MISSING:
            raise InputError(source, join(path, key), "missing table")
        return dict(default)
    value = parent[key]
    if not isinstance(value, Mapping):
        raise InputError(source, join(path, key), f"expected a table, got {_describe(value)}")
    return dict(value)


def number(parent: Mapping[str, Any], key: str, path: str, source: str, default=_MISSING, *,
           minimum: float | None = None, exclusive_minimum: float | None = None,
           maximum: float | None = None, integer: bool = False) -> float:
    """``parent[key]`` as a finite number, checked against the given bounds."""
    if key not in parent:
        if default is _MISSING:
            raise InputError(source, join(path, key), "missing value")
        return default
    return check_number(parent[key], join(path, key), source, minimum=minimum,
                        exclusive_minimum=exclusive_minimum, maximum=maximum, integer=integer)


def check_number(value: Any, keypath: str, source: str, *, minimum=None, exclusive_minimum=None,
                 maximum=None, integer=False):
    """``value`` as a finite float (or int when ``integer``), checked against the bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, keypath, f"expected a number, got {_describe(value)}")
    if not math.isfinite(value):
        raise InputError(source, keypath, f"expected a finite number, got {value}")
    if integer and not (isinstance(value, int) or float(value).is_integer()):
        raise InputError(source, keypath, f"expected a whole number, got {value}")
    if exclusive_minimum is not None and not value > exclusive_minimum:
        raise InputError(source, keypath, f"expected a number > {exclusive_minimum}, got {value}")
    if minimum is not None and value < minimum:
        raise InputError(source, keypath, f"expected a number >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise InputError(source, keypath, f"expected a number <= {maximum}, got {value}")
    return int(value) if integer else float(value)


def string(parent: Mapping[str, Any], key: str, path: str, source: str, default=_MISSING,
           choices: Iterable[str] | None = None) -> str:
    """``parent[key]`` as a non-empty string, optionally one of ``choices``."""
    if key not in parent:
        if default is _MISSING:
            raise InputError(source, join(path, key), "missing value")
        return default
    value = parent[key]
    if not isinstance(value, str) or not value:
        raise InputError(source, join(path, key), f"expected a non-empty string, got {_describe(value)}")
    if choices is not None:
        check_choice(value, choices, join(path, key), source)
    return value


def boolean(parent: Mapping[str, Any], key: str, path: str, source: str, default=_MISSING) -> bool:
    if key not in parent:
        if default is _MISSING:
            raise InputError(source, join(path, key), "missing value")
        return default
    value = parent[key]
    if not isinstance(value, bool):
        raise InputError(source, join(path, key), f"expected true or false, got {_describe(value)}")
    return value


def check_choice(value: str, choices: Iterable[str], keypath: str, source: str, what: str = "value") -> str:
    choices = list(choices)
    if value not in choices:
        near = suggest(str(value), choices)
        hint = f" (did you mean '{near}'?)" if near else ""
        raise InputError(source, keypath, f"unknown {what} '{value}'{hint}; expected one of: {', '.join(choices)}")
    return value


def describe(value: Any) -> str:
    """A short description of a value for an error message ("string 'x'", "an empty array", ...)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array" if value else "an empty array"
    return f"{type(value).__name__} {value!r}"


_describe = describe
