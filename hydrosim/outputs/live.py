"""Live viewing: a run streamed to a Rerun viewer while it goes on, never at the cost of the run's files.

``hydrosim run --live [ADDRESS]``: without an address a local viewer is spawned; an address is
``host:port`` (a viewer's gRPC proxy, port 1-65535) or a full ``rerun+http://host:port/proxy`` URL. A
malformed address is bad input, refused before the run (:func:`parse_address`). A viewer that cannot be
reached (nothing listens there, or the connection is lost mid-run) is a warning: streaming stops and the
run, and its files, go on (:class:`LiveSink`). Rerun is imported only when a live view is asked for.
"""

from __future__ import annotations

import re
import socket
import warnings
from collections.abc import Callable
from urllib.parse import urlsplit

from hydrosim.errors import InputError

_HOST_PORT = re.compile(r"^(?P<host>[A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>[0-9]{1,5})$")


def parse_address(text: str, option: str = "--live") -> tuple[str, str, int]:
    """(gRPC URL, host, port) of a viewer address; InputError for anything else."""
    expected = "expected host:port (port 1-65535) or rerun+http://host:port/proxy"
    if "://" in text:
        parts = urlsplit(text)
        if parts.scheme not in ("rerun+http", "rerun+https", "rerun") or not parts.hostname:
            raise InputError(option, text, expected)
        try:
            port = parts.port
        except ValueError:
            raise InputError(option, text, expected) from None
        if port is None or not 0 < port < 65536:
            raise InputError(option, text, expected)
        return text, parts.hostname, port
    m = _HOST_PORT.match(text)
    if not m or not 0 < int(m["port"]) < 65536:
        raise InputError(option, text, expected)
    return f"rerun+http://{text}/proxy", m["host"].strip("[]"), int(m["port"])


def reachable(host: str, port: int, timeout_s: float = 1.0) -> bool:
    """Whether something accepts TCP connections at host:port (a viewer's proxy listens there)."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


class LiveSink:
    """Receives the run's chunks (the simulation's ``on_chunk``) and streams them to a viewer.

    ``address``: None (spawn a local viewer) or a viewer address (:func:`parse_address`). ``warn``: called
    with one line when the viewer cannot be reached or fails (default: a RuntimeWarning); after that the
    sink drops every chunk, so the run and its outputs are unaffected.
    """

    def __init__(self, address: str | None, warn: Callable[[str], None] | None = None):
        self.address = address
        self.viewer = None
        self.failed = False
        self._warn = warn or (lambda msg: warnings.warn(msg, RuntimeWarning, stacklevel=3))
        if address is not None:
            _, host, port = parse_address(address)
            if not reachable(host, port):
                self._give_up(f"no Rerun viewer answers at {address}; the run goes on without the live view")

    def _give_up(self, message: str) -> None:
        self.failed = True
        self._warn(message)

    def send(self, rows) -> None:
        if self.failed:
            return
        try:
            if self.viewer is None:
                from hydrosim.outputs.recording import LiveViewer

                self.viewer = LiveViewer(rows, address=self.address)
            self.viewer.send(rows)
        except Exception as exc:  # the viewer is an extra: it must never cost the run
            self._give_up(f"the live view stopped ({type(exc).__name__}: {exc}); the run goes on without it")

    def close(self) -> None:
        if self.viewer is None:
            return
        try:
            self.viewer.close()
        except Exception as exc:  # noqa: BLE001 - as in send
            if not self.failed:
                self._give_up(f"the live view could not be flushed ({type(exc).__name__}: {exc})")
