"""Errors that the command line turns into one line on stderr and exit status 2 (bad input)."""

from __future__ import annotations


class InputError(Exception):
    """Bad input: a file, a key path inside it and what was expected.

    ``str(err)`` is the one-line message ``"<file>: <key.path>: <expected>"`` (parts that are empty are
    left out). The command line prints it as ``error: <message>`` and exits with status 2.
    """

    def __init__(self, source: str, key: str, expected: str):
        self.source = source
        self.key = key
        self.expected = expected
        super().__init__(one_line(": ".join(part for part in (source, key, expected) if part)))


def one_line(text: str) -> str:
    """``text`` with control characters (newlines from a hostile key or value) shown as escapes."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in str(text))


class RunError(Exception):
    """A run that stopped early (a controller raised, or the state diverged).

    ``joint`` names the joint, ``time`` the sample time in s, ``cause`` what happened, ``status`` is
    "failed" or "diverged".
    """

    def __init__(self, status: str, joint: str, time: float, cause: str):
        self.status = status
        self.joint = joint
        self.time = time
        self.cause = cause
        where = f"joint {joint}" if joint else "simulation"
        super().__init__(f"{status} at t = {time:.6g} s ({where}): {cause}")
