"""Real-time serving: the simulation paced to wall-clock time, its external joints commanded over UDP.

``hydrosim serve SCENARIO --external elbow --bind 127.0.0.1:PORT``. docs/serving.md has the contract in
full (enough to write a C or PLC client): every message's layout, the counters and how they add up. In short,
protocol version 2, little-endian datagrams:

- hello, client -> server: ``HSC1`` seq 0, n 0. The first hello's address is the session's client; a hello
  from any other address is refused (``HSR1`` BUSY) and counted, any other datagram from another address is
  ignored and counted apart.
- acknowledgement, server -> client: ``HSA1``: the version, the number of commands, the rate (Hz), the
  control period, the answer window and the client timeout (s), the duration (s) and each command's range.
- measurement, server -> client: ``HSM1`` seq k+1, t, then per external joint y, y_dot, ref, ref_d, ref_dd.
- command, client -> server: ``HSC1`` seq (the measurement it answers), n, n x f64 (N m, or spool).
- refusal, server -> client: ``HSR1`` seq, a code (:data:`REFUSALS`) and a one-line reason, for each
  command datagram that is not applied (malformed, wrong count, unknown seq, not finite, out of range, late).
- end, server -> client: ``HSE1`` seq, t, a code (:data:`ENDS`: complete, client lost, interrupted, ...) and
  the run's message; the last message of a session.

Every control period the server sends the measurement of sample k at wall time t0 + t_k, reads datagrams
until a valid command of that seq arrives or ``window`` of the period has passed, simulates the period with
it (or holds the last valid command), and waits for t0 + t_k+1. No valid command (on time or late) for
``client_timeout_s`` ends the run: status partial, "client lost at t = ... s".
"""

from __future__ import annotations

import errno
import ipaddress
import math
import select
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

VERSION = 2
MEASUREMENT, COMMAND, ACK, REFUSAL, END = b"HSM1", b"HSC1", b"HSA1", b"HSR1", b"HSE1"
_HEAD = struct.Struct("<4sIdH")  # magic, seq, t, n
_JOINT = struct.Struct("<5d")
_FLAGS = struct.Struct("<H")
_CMD_HEAD = struct.Struct("<4sIH")  # magic, seq, n
_ACK = struct.Struct("<4sHHHddddd")  # magic, version, n, command kind, rate, period, window, timeout, duration
_RANGE = struct.Struct("<2d")  # lo, hi
_REFUSAL = struct.Struct("<4sIHH")  # magic, seq, code, reason length
_END = struct.Struct("<4sIdHH")  # magic, seq, t, code, message length
MAX_TEXT = 400  # bytes of a refusal's reason or an end's message (UTF-8, cut at a character)

#: refusal codes (HSR1)
BUSY, MALFORMED, WRONG_COUNT, UNKNOWN_SEQ, NON_FINITE, OUT_OF_RANGE, LATE = 1, 2, 3, 4, 5, 6, 7
REFUSALS = {BUSY: "busy", MALFORMED: "malformed", WRONG_COUNT: "wrong_count", UNKNOWN_SEQ: "unknown_seq",
            NON_FINITE: "non_finite", OUT_OF_RANGE: "out_of_range", LATE: "late"}
#: end codes (HSE1)
COMPLETE, CLIENT_LOST, INTERRUPTED, DIVERGED, FAILED, STOPPED = 0, 1, 2, 3, 4, 5
ENDS = {COMPLETE: "complete", CLIENT_LOST: "client_lost", INTERRUPTED: "interrupted", DIVERGED: "diverged",
        FAILED: "failed", STOPPED: "stopped"}
COMMAND_KINDS = ("torque", "spool")
HELD_LISTED = 100  # the first hold episodes listed in metrics.json (all are counted)
_BATCH = 256  # datagrams read in a row before the window's end is checked again
_LATE = object()  # a valid command that answers an earlier measurement


class Measurement(NamedTuple):
    seq: int
    t: float
    joints: list[tuple[float, ...]]


class Ack(NamedTuple):
    version: int
    n: int
    command: str
    rate_hz: float
    period_s: float
    window_s: float
    client_timeout_s: float
    duration_s: float
    ranges: list[tuple[float, float]]


class Refusal(NamedTuple):
    seq: int
    code: int
    reason: str


class End(NamedTuple):
    seq: int
    t: float
    code: int
    message: str


def _text(s: str) -> bytes:
    return s.encode("utf-8")[:MAX_TEXT].decode("utf-8", "ignore").encode("utf-8")


def pack_measurement(seq: int, t: float, joints: list[tuple[float, ...]]) -> bytes:
    return (_HEAD.pack(MEASUREMENT, seq, t, len(joints)) + b"".join(_JOINT.pack(*j) for j in joints)
            + _FLAGS.pack(0))


def pack_command(seq: int, commands: list[float]) -> bytes:
    return _CMD_HEAD.pack(COMMAND, seq, len(commands)) + struct.pack(f"<{len(commands)}d", *commands)


def pack_ack(n: int, command: str, rate_hz: float, period_s: float, window_s: float, client_timeout_s: float,
             duration_s: float, ranges: list[tuple[float, float]]) -> bytes:
    return (_ACK.pack(ACK, VERSION, n, COMMAND_KINDS.index(command), rate_hz, period_s, window_s,
                      client_timeout_s, duration_s) + b"".join(_RANGE.pack(*r) for r in ranges))


def pack_refusal(seq: int, code: int, reason: str) -> bytes:
    text = _text(reason)
    return _REFUSAL.pack(REFUSAL, seq, code, len(text)) + text


def pack_end(seq: int, t: float, code: int, message: str) -> bytes:
    text = _text(message)
    return _END.pack(END, seq, t, code, len(text)) + text


def unpack_command(data: bytes) -> tuple[int, list[float]]:
    """(seq, commands) of a command datagram; ValueError if it is not one (magic, length)."""
    if len(data) < _CMD_HEAD.size:
        raise ValueError("not a hydrosim command")
    magic, seq, n = _CMD_HEAD.unpack_from(data)
    if magic != COMMAND or len(data) != _CMD_HEAD.size + 8 * n:
        raise ValueError("not a hydrosim command")
    return seq, list(struct.unpack_from(f"<{n}d", data, _CMD_HEAD.size))


def unpack(data: bytes) -> Measurement | Ack | Refusal | End:
    """A server message (measurement, acknowledgement, refusal or end); ValueError if it is none."""
    magic = data[:4]
    try:
        if magic == MEASUREMENT:
            _, seq, t, n = _HEAD.unpack_from(data)
            if len(data) == _HEAD.size + n * _JOINT.size + _FLAGS.size:
                return Measurement(seq, t, [_JOINT.unpack_from(data, _HEAD.size + i * _JOINT.size)
                                            for i in range(n)])
        elif magic == ACK:
            _, version, n, kind, rate, period, window, timeout, duration = _ACK.unpack_from(data)
            if len(data) == _ACK.size + n * _RANGE.size and kind < len(COMMAND_KINDS):
                return Ack(version, n, COMMAND_KINDS[kind], rate, period, window, timeout, duration,
                           [_RANGE.unpack_from(data, _ACK.size + i * _RANGE.size) for i in range(n)])
        elif magic == REFUSAL:
            _, seq, code, length = _REFUSAL.unpack_from(data)
            if len(data) == _REFUSAL.size + length:
                return Refusal(seq, code, data[_REFUSAL.size:].decode("utf-8", "replace"))
        elif magic == END:
            _, seq, t, code, length = _END.unpack_from(data)
            if len(data) == _END.size + length:
                return End(seq, t, code, data[_END.size:].decode("utf-8", "replace"))
    except struct.error:
        pass
    raise ValueError("not a hydrosim server message")


def _is_hello(data: bytes) -> bool:
    return data == pack_command(0, [])


@dataclass
class ServeStats:
    """The counts of a served run (docs/serving.md, "Counters": what each means and how they add up)."""

    rate_hz: float = 0.0
    period_s: float = 0.0
    window_s: float = 0.0
    client_timeout_s: float = 0.0
    client: tuple[str, int] | None = None
    periods: int = 0
    on_time: int = 0
    held_periods: int = 0
    cut: int = 0  # 1 if a signal stopped the run in a period's window, before its command was decided
    held_episodes: int = 0
    held_longest_s: float = 0.0
    held_longest_at_s: float = 0.0
    held_list: list = field(default_factory=list)
    client_datagrams: int = 0
    late: int = 0
    non_finite: int = 0
    out_of_range: int = 0
    malformed: int = 0
    hellos_repeated: int = 0
    clients_refused: int = 0
    foreign: int = 0
    deadline_misses: int = 0
    send_failures: int = 0
    ended: str = ""
    interrupted: int = 0  # the signal that ended the run, or 0
    round_trip_us: list = field(default_factory=list)

    def hold(self, t_start: float, periods: int) -> None:
        """An episode of ``periods`` consecutive held periods from sample time ``t_start`` (s)."""
        duration = periods * self.period_s
        self.held_episodes += 1
        if duration > self.held_longest_s:
            self.held_longest_s, self.held_longest_at_s = duration, t_start
        if len(self.held_list) < HELD_LISTED:
            self.held_list.append([float(f"{t_start:.12g}"), float(f"{duration:.12g}")])

    def to_dict(self) -> dict:
        rt = np.array(self.round_trip_us, dtype=float)
        pct = ({f"p{p}": float(np.percentile(rt, p)) for p in (50, 90, 99)} | {"max": float(rt.max())}
               if rt.size else {})
        return {"rate_hz": self.rate_hz, "period_s": self.period_s, "window_s": self.window_s,
                "client_timeout_s": self.client_timeout_s,
                "client": f"{self.client[0]}:{self.client[1]}" if self.client else None, "ended": self.ended,
                "periods": self.periods, "commands_on_time": self.on_time, "periods_held": self.held_periods,
                "periods_cut": self.cut,
                "held": {"episodes": self.held_episodes, "total_s": self.held_periods * self.period_s,
                         "longest_s": self.held_longest_s, "longest_at_s": self.held_longest_at_s,
                         "first": self.held_list},
                "client_datagrams": self.client_datagrams, "commands_late": self.late,
                "commands_non_finite": self.non_finite, "commands_out_of_range": self.out_of_range,
                "datagrams_malformed": self.malformed, "hellos_repeated": self.hellos_repeated,
                "clients_refused": self.clients_refused, "foreign_datagrams": self.foreign,
                "deadline_misses": self.deadline_misses, "send_failures": self.send_failures,
                "round_trip_us": pct}


def _wait_until(deadline: float) -> None:
    """Sleep to about 0.2 ms before ``deadline`` (monotonic s), then spin to it."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if left > 3e-4:
            time.sleep(left - 2e-4)


def _send(sock, data: bytes, addr, stats: ServeStats) -> None:
    """Send, never raise: a datagram the OS will not take now (a full buffer, an unreachable peer) is counted."""
    try:
        sock.sendto(data, addr)
    except OSError:
        stats.send_failures += 1


def serve(session, sock: socket.socket, stats: ServeStats | None = None, *, window: float = 0.5,
          client_timeout_s: float = 1.0, hello_timeout_s: float | None = None,
          on_ready: Callable[[ServeStats], None] | None = None,
          on_hello: Callable[[ServeStats], None] | None = None) -> ServeStats:
    """Run ``session`` (a :class:`hydrosim.session.Session`) in real time against one UDP client on the bound
    ``sock`` (see the module docstring); returns the counts (``stats``, filled in as it goes).
    The session's run is started before the hello is awaited (``on_ready`` is told then), and left ended (or
    stopped by Ctrl-C); the caller closes the session."""
    stats = stats if stats is not None else ServeStats()
    external = session.external
    period = session.scenario.joint(external[0]).control_dt
    ranges = [session.command_range(name) for name in external]
    stats.rate_hz, stats.period_s = 1.0 / period, period
    stats.window_s, stats.client_timeout_s = window * period, client_timeout_s
    obs = session.reset()  # built and at its first sample: the first measurement follows the acknowledgement
    if on_ready is not None:
        on_ready(stats)
    sock.settimeout(0.1)  # a blocking wait is cut short so that Ctrl-C is seen
    start = time.monotonic()
    while stats.client is None:
        try:
            data, addr = sock.recvfrom(2048)
        except OSError:  # a timeout, or an ICMP error of an earlier send (ECONNREFUSED)
            if hello_timeout_s is not None and time.monotonic() - start > hello_timeout_s:
                raise TimeoutError(f"no client said hello within {hello_timeout_s} s") from None
            continue
        if _is_hello(data):
            stats.client = addr
        else:
            stats.foreign += 1  # before the hello, every other datagram comes from no client of ours
    sock.setblocking(False)
    ack = pack_ack(len(external), session.command_kind, stats.rate_hz, period, stats.window_s, client_timeout_s,
                   session.scenario.duration, ranges)
    _send(sock, ack, stats.client, stats)
    if on_hello is not None:
        on_hello(stats)
    t0 = time.monotonic()
    loop = _Loop(session, sock, stats, ranges, ack, t0)
    try:
        code, message = loop.run(obs)
    except KeyboardInterrupt as exc:  # Ctrl-C / SIGTERM while waiting: end here, tell the client
        from hydrosim.interrupts import signal_name

        stats.interrupted = getattr(exc, "signum", 2)
        code, message = INTERRUPTED, f"interrupted by {signal_name(exc)} at t = {loop.t:.6g} s"
        session.stop(message)
        loop.close_hold()
        stats.cut = stats.periods - stats.on_time - stats.held_periods
    sim = session.simulation
    if sim is not None and sim.interrupt is not None and not stats.interrupted:
        stats.interrupted = getattr(sim.interrupt, "signum", 2)  # stopped inside a step
        code = INTERRUPTED
    stats.ended = message
    _send(sock, pack_end(loop.seq + 1, loop.t, code, message), stats.client, stats)
    return stats


class _Loop:
    """The served periods, from the first measurement to the end message."""

    def __init__(self, session, sock, stats: ServeStats, ranges, ack: bytes, t0: float):
        self.session, self.sock, self.stats, self.ranges, self.ack, self.t0 = session, sock, stats, ranges, ack, t0
        self.seq, self.t = 0, 0.0
        self.hold_start, self.hold_periods = 0.0, 0

    def close_hold(self) -> None:
        if self.hold_periods:
            self.stats.hold(self.hold_start, self.hold_periods)
            self.hold_periods = 0

    def run(self, obs) -> tuple[int, str]:
        session, stats = self.session, self.stats
        external = session.external
        window_s = stats.window_s
        held = [0.0] * len(external)
        last_heard = time.monotonic()  # the last valid command (on time or late); the timeout runs from here
        while not obs.done:
            self.seq += 1
            self.t = obs.t
            values = [(j.y, j.y_dot, j.ref, j.ref_d, j.ref_dd) for j in (obs.joints[name] for name in external)]
            stats.periods += 1  # counted before it is sent: a stop right after still counts it
            sent = time.monotonic()
            _send(self.sock, pack_measurement(self.seq, obs.t, values), stats.client, stats)
            got, heard = self.collect(self.t0 + obs.t + window_s, sent)
            if heard is not None:
                last_heard = heard
            if got is None:
                stats.held_periods += 1
                if not self.hold_periods:
                    self.hold_start = obs.t
                self.hold_periods += 1
                if time.monotonic() - last_heard > stats.client_timeout_s:
                    self.close_hold()
                    message = (f"client lost at t = {obs.t:.6g} s (no valid command for "
                               f"{stats.client_timeout_s:g} s)")
                    session.stop(message)
                    return CLIENT_LOST, message
            else:
                stats.on_time += 1
                held = got
                self.close_hold()
            obs = session.step(dict(zip(external, held, strict=True)))
            if not obs.done:
                if time.monotonic() > self.t0 + obs.t:
                    stats.deadline_misses += 1
                else:
                    _wait_until(self.t0 + obs.t)
        self.close_hold()
        self.t = obs.t
        code = {"complete": COMPLETE, "diverged": DIVERGED, "failed": FAILED}.get(obs.status, STOPPED)
        return code, obs.message or obs.status

    def collect(self, answer_by: float, sent: float) -> tuple[list[float] | None, float | None]:
        """Read datagrams until a valid command of this period's seq or ``answer_by`` (monotonic s): that
        command (or None) and when a valid one (on time or late) last came (or None). Every datagram is
        counted once (docs/serving.md, "Counters"); each command datagram not applied gets a refusal."""
        heard, polled = None, False
        while True:
            # behind schedule (the window already over), one batch of what is queued is still read: the
            # client's answers are counted as they come and the queue stays short
            left = answer_by - time.monotonic()
            if left <= 0 and polled:
                return None, heard
            polled = True
            if not select.select([self.sock], [], [], max(0.0, left))[0]:
                return None, heard
            for _ in range(_BATCH):  # what is queued, without waiting (a flood costs a recvfrom a datagram)
                try:
                    data, addr = self.sock.recvfrom(2048)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # an ICMP error of an earlier send (ECONNREFUSED): reported once
                    continue
                got = self.take(data, addr)
                if got is not None:
                    heard = time.monotonic()
                    if got is not _LATE:
                        self.stats.round_trip_us.append((heard - sent) * 1e6)
                        return got, heard

    def take(self, data: bytes, addr) -> list[float] | object | None:
        """One datagram counted (and refused with a reply if it is a command not applied): the commands if it
        is the valid answer to this period's measurement, :data:`_LATE` for a valid answer to an earlier one,
        else None."""
        stats, client, seq = self.stats, self.stats.client, self.seq
        if addr != client:
            if _is_hello(data):
                stats.clients_refused += 1
                _send(self.sock, pack_refusal(0, BUSY, f"another client ({client[0]}:{client[1]}) is being served"),
                      addr, stats)
            else:
                stats.foreign += 1
            return None
        stats.client_datagrams += 1
        try:
            rseq, cmds = unpack_command(data)
        except ValueError:
            stats.malformed += 1
            self.refuse(0, MALFORMED, "not a command (HSC1, seq, n, n float64; docs/serving.md)")
            return None
        if rseq == 0 and not cmds:
            stats.hellos_repeated += 1
            _send(self.sock, self.ack, client, stats)  # the acknowledgement may have been lost
            return None
        if len(cmds) != len(self.ranges):
            stats.malformed += 1
            self.refuse(rseq, WRONG_COUNT, f"expected {len(self.ranges)} command(s), got {len(cmds)}")
            return None
        if rseq > seq or rseq == 0:
            stats.malformed += 1
            self.refuse(rseq, UNKNOWN_SEQ, f"no measurement {rseq} was sent (the last is {seq})")
            return None
        bad = self.check(cmds)
        if bad is not None:
            code, reason = bad
            if code == NON_FINITE:
                stats.non_finite += 1
            else:
                stats.out_of_range += 1
            self.refuse(rseq, code, reason)
            return None
        if rseq < seq:
            stats.late += 1
            self.refuse(rseq, LATE, f"measurement {rseq}'s window has closed (now {seq})")
            return _LATE
        return cmds

    def check(self, cmds: list[float]) -> tuple[int, str] | None:
        for name, x, (lo, hi) in zip(self.session.external, cmds, self.ranges, strict=True):
            if not math.isfinite(x):
                return NON_FINITE, f"{name}: expected a finite command, got {x}"
            if not lo <= x <= hi:
                return OUT_OF_RANGE, f"{name}: expected a command in [{lo:g}, {hi:g}], got {x:g}"
        return None

    def refuse(self, seq: int, code: int, reason: str) -> None:
        _send(self.sock, pack_refusal(seq, code, reason + "; the last valid command is held"), self.stats.client,
              self.stats)


def parse_bind(text: str) -> tuple[str, int]:
    """``host:port`` (host an IPv4 address or ``localhost``, port 0-65535; 0: a free port the OS chooses,
    printed on the listening line), else InputError naming --bind."""
    from hydrosim.errors import InputError

    expected = "expected host:port with an IPv4 address (or localhost) and a port 0-65535, e.g. 127.0.0.1:9870"
    host, sep, port = text.rpartition(":")
    if not sep or not host or not (port.isascii() and port.isdigit()) or len(port) > 5 or int(port) > 65535:
        raise InputError("--bind", text, expected)
    if host.startswith("[") or ":" in host:
        raise InputError("--bind", text, "expected an IPv4 address: IPv6 is not served (use 127.0.0.1 for loopback)")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        raise InputError("--bind", text, expected) from None
    return host, int(port)


def open_socket(bind: tuple[str, int], text: str) -> socket.socket:
    """A UDP socket bound to ``bind``; a place it cannot bind is InputError naming --bind (``text``)."""
    from hydrosim.errors import InputError

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(bind)
    except OSError as exc:
        sock.close()
        why = {errno.EADDRINUSE: "the port is in use (another program listens there); choose another port",
               errno.EADDRNOTAVAIL: "no interface of this machine has that address",
               errno.EACCES: "permission denied (ports below 1024 need privileges)"}.get(exc.errno, exc.strerror)
        raise InputError("--bind", text, f"cannot listen there: {why}") from None
    return sock


def _fraction(value: float) -> float:
    from hydrosim.errors import InputError

    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise InputError("--window", str(value), "expected a fraction of the control period, 0 < window < 1")
    return value


def run_serve(args) -> int:
    """The ``serve`` subcommand."""
    import sys

    from hydrosim.core.overrides import parse_override
    from hydrosim.core.scenario import load
    from hydrosim.errors import InputError
    from hydrosim.interrupts import Interrupted, deferred_signals, interruptible
    from hydrosim.outputs.rundir import run_metrics, write_run

    bind = parse_bind(args.bind)
    window = _fraction(args.window)
    timeout = args.client_timeout
    if not (math.isfinite(timeout) and 0.0 < timeout <= 3600.0):
        raise InputError("--client-timeout", str(timeout), "expected seconds, 0 < timeout <= 3600")
    overrides = dict(parse_override(s) for s in args.overrides)
    scenario = load(args.scenario, overrides)
    external = [e.strip() for e in args.external.split(",") if e.strip()]
    if not external:
        raise InputError("--external", args.external, f"expected joints of {scenario.name}: "
                                                      f"{', '.join(scenario.joint_names)}")
    for name in external:
        if name not in scenario.joint_names:
            raise InputError("--external", name, f"expected a joint of {scenario.name}: "
                                                 f"{', '.join(scenario.joint_names)}")
    if len(set(external)) != len(external):
        raise InputError("--external", args.external, "expected each joint once")
    periods = {scenario.joint(n).control_dt for n in external}
    if len(periods) != 1:
        raise InputError("--external", args.external, "expected joints that share one control_dt")
    if timeout < 2 * periods.pop():
        raise InputError("--client-timeout", str(timeout), "expected at least two control periods")
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_serve"
    sock = open_socket(bind, args.bind)  # before the output place is claimed: a bind error leaves nothing
    with sock:
        from hydrosim.outputs.rundir import claim_for_command

        claim_for_command(out, args.force)
        from hydrosim.session import Session

        session = Session(scenario, external, command=args.command_kind)
        stats, late = ServeStats(), None

        def ready(s: ServeStats) -> None:
            host, port = sock.getsockname()
            print(f"listening on {host}:{port} (UDP): {scenario.name}, external {', '.join(session.external)} at "
                  f"{s.rate_hz:g} Hz (control period {s.period_s * 1e3:g} ms, window {s.window_s * 1e3:g} ms, "
                  f"client timeout {s.client_timeout_s:g} s); waiting for a client's hello",
                  file=sys.stderr, flush=True)

        def hello(s: ServeStats) -> None:
            print(f"client {s.client[0]}:{s.client[1]} said hello: serving at {s.rate_hz:g} Hz", file=sys.stderr,
                  flush=True)

        try:
            with deferred_signals():
                try:
                    with interruptible():
                        serve(session, sock, stats, window=window, client_timeout_s=timeout, on_ready=ready,
                              on_hello=hello)
                except KeyboardInterrupt as exc:
                    late = exc
                trace = session.close()
                if trace is None or stats.client is None:  # stopped before a client came
                    print("interrupted before a client said hello: nothing to write", file=sys.stderr)
                    return 128 + getattr(late, "signum", 2)
                metrics = run_metrics(scenario, trace, session.simulation.wall_time_s)
                metrics["serve"] = stats.to_dict()
                write_run(out, scenario, trace, metrics, record=not args.no_record)
        except Interrupted as exc:
            late = late or exc
    s = stats.to_dict()
    print(f"{scenario.name}: {s['periods']} periods at {s['rate_hz']:g} Hz: commands on time "
          f"{s['commands_on_time']}, periods held {s['periods_held']} (longest {s['held']['longest_s']:g} s); "
          f"client datagrams {s['client_datagrams']}: late {s['commands_late']}, non-finite "
          f"{s['commands_non_finite']}, out of range {s['commands_out_of_range']}, malformed "
          f"{s['datagrams_malformed']}; other clients refused {s['clients_refused']}, foreign datagrams "
          f"{s['foreign_datagrams']}; deadline misses {s['deadline_misses']}; round trip {s['round_trip_us']}")
    print(f"outputs: {out}/")
    if late is not None:
        return 128 + getattr(late, "signum", 2)
    if stats.interrupted:
        print(f"interrupted: {trace.message}; outputs up to that sample written", file=sys.stderr)
        return 128 + stats.interrupted
    if trace.status != "complete":
        print(f"error: {trace.message}; outputs up to that sample written", file=sys.stderr)
        return 1
    return 0


def configure_parser(sub) -> None:
    p = sub.add_parser("serve", help="serve a scenario in real time: external joints commanded over UDP")
    p.add_argument("scenario", help="scenario TOML file, or a bundled scenario's name (hydrosim list)")
    p.add_argument("--external", required=True, help="comma-separated joints commanded from outside, e.g. elbow")
    p.add_argument("--bind", default="127.0.0.1:9870",
                   help="IPv4 host:port to listen on (UDP; default 127.0.0.1:9870; port 0: any free one)")
    p.add_argument("--command", dest="command_kind", choices=COMMAND_KINDS, default="torque",
                   help="what a command is: joint torque in N m (default), or a valve joint's spool command "
                        "(-1..1)")
    p.add_argument("--window", type=float, default=0.5,
                   help="how long a command may take, as a fraction of the control period, 0 < window < 1 "
                        "(default 0.5)")
    p.add_argument("--client-timeout", type=float, default=1.0,
                   help="end the run (client lost) after this many seconds without a valid command (default 1)")
    p.add_argument("--out", help="output directory (default runs/<name>_serve/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario value (repeatable)")
    p.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    p.add_argument("--force", action="store_true", help="replace an existing output directory")
