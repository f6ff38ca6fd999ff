"""Real-time serving: the simulation paced to wall-clock time, its external joints commanded over UDP.

``hydrosim serve SCENARIO --external elbow --bind 127.0.0.1:PORT``. The protocol (docs/serving.md has it in
full, enough to write a C or PLC client) is two little-endian datagrams:

- measurement, server -> client: ``b"HSM1"``, u32 seq, f64 t (s), u16 n, then per external joint (in
  the scenario's joint order) f64 y (rad), y_dot (rad/s), ref (rad), ref_d (rad/s), ref_dd (rad/s^2), then
  u16 flags (bit 0: the run has ended; this is the last measurement);
- command, client -> server: ``b"HSC1"``, u32 seq (the measurement it answers), u16 n, n x f64 commands (N m,
  or the spool command of a valve joint with ``--command spool``).

A client first sends a command with seq 0 and n 0 (hello): the server learns its address and starts the
clock. Every control period (the external joints' ``control_dt``) the server sends the measurement of
sample k (seq = k + 1) at wall time t0 + t_k, waits for the command of that seq until ``window`` of the
period has passed, then simulates the period with it and waits for t0 + t_k+1. A command that comes too late
or never is replaced by the last one received (held) and counted; a period whose simulation ends after its
deadline is counted as a deadline miss. Ctrl-C (or SIGTERM) ends the run with the usual outputs.
metrics.json gets ``serve``: periods, commands on time, late, missing, deadline misses, and the round
trip (measurement sent to command received) percentiles in microseconds.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MEASUREMENT = b"HSM1"
COMMAND = b"HSC1"
_HEAD = struct.Struct("<4sIdH")  # magic, seq, t, n
_JOINT = struct.Struct("<5d")
_FLAGS = struct.Struct("<H")
_CMD_HEAD = struct.Struct("<4sIH")
DONE = 1


def pack_measurement(seq: int, t: float, joints: list[tuple[float, ...]], done: bool) -> bytes:
    return (_HEAD.pack(MEASUREMENT, seq, t, len(joints)) + b"".join(_JOINT.pack(*j) for j in joints)
            + _FLAGS.pack(DONE if done else 0))


def unpack_measurement(data: bytes) -> tuple[int, float, list[tuple[float, ...]], bool]:
    magic, seq, t, n = _HEAD.unpack_from(data)
    if magic != MEASUREMENT or len(data) != _HEAD.size + n * _JOINT.size + _FLAGS.size:
        raise ValueError("not a hydrosim measurement")
    joints = [_JOINT.unpack_from(data, _HEAD.size + i * _JOINT.size) for i in range(n)]
    (flags,) = _FLAGS.unpack_from(data, _HEAD.size + n * _JOINT.size)
    return seq, t, joints, bool(flags & DONE)


def pack_command(seq: int, commands: list[float]) -> bytes:
    return _CMD_HEAD.pack(COMMAND, seq, len(commands)) + struct.pack(f"<{len(commands)}d", *commands)


def unpack_command(data: bytes) -> tuple[int, list[float]]:
    magic, seq, n = _CMD_HEAD.unpack_from(data)
    if magic != COMMAND or len(data) != _CMD_HEAD.size + 8 * n:
        raise ValueError("not a hydrosim command")
    return seq, list(struct.unpack_from(f"<{n}d", data, _CMD_HEAD.size))


@dataclass
class ServeStats:
    periods: int = 0
    on_time: int = 0
    late: int = 0
    missing: int = 0
    deadline_misses: int = 0
    malformed: int = 0
    interrupted: int = 0  # the signal that ended the run, or 0
    round_trip_us: list = field(default_factory=list)

    def to_dict(self) -> dict:
        rt = np.array(self.round_trip_us, dtype=float)
        pct = ({f"p{p}": float(np.percentile(rt, p)) for p in (50, 90, 99)} | {"max": float(rt.max())}
               if rt.size else {})
        return {"periods": self.periods, "commands_on_time": self.on_time, "commands_late": self.late,
                "commands_missing": self.missing, "deadline_misses": self.deadline_misses,
                "malformed_packets": self.malformed, "round_trip_us": pct}


def _wait_until(deadline: float) -> None:
    """Sleep to about 0.2 ms before ``deadline`` (monotonic s), then spin to it."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if left > 3e-4:
            time.sleep(left - 2e-4)


def serve(session, bind: tuple[str, int], *, window: float = 0.5, hello_timeout_s: float | None = None,
          on_listening: Callable[[tuple[str, int]], None] | None = None) -> ServeStats:
    """Run ``session`` (a :class:`hydrosim.session.Session`) in real time against one UDP client (see the
    module docstring); returns the counts.
    The session's run is left ended (or stopped by Ctrl-C); the caller closes the session."""
    stats = ServeStats()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(bind)
        if on_listening is not None:
            on_listening(sock.getsockname())
        sock.settimeout(0.1)  # a blocking wait is cut short so that Ctrl-C is seen
        start = time.monotonic()
        client = None
        while client is None:
            try:
                data, addr = sock.recvfrom(2048)
            except TimeoutError:
                if hello_timeout_s is not None and time.monotonic() - start > hello_timeout_s:
                    raise TimeoutError(f"no client said hello within {hello_timeout_s} s") from None
                continue
            try:
                seq, cmds = unpack_command(data)
            except (ValueError, struct.error):
                stats.malformed += 1
                continue
            if seq == 0 and not cmds:
                client = addr
        sock.setblocking(False)
        obs = session.reset()
        t0 = time.monotonic()
        try:
            _loop(session, sock, client, obs, t0, window, stats)
        except KeyboardInterrupt as exc:  # Ctrl-C / SIGTERM while waiting: end here, tell the client
            from hydrosim.interrupts import signal_name

            stats.interrupted = getattr(exc, "signum", 2)
            session.stop(f"interrupted by {signal_name(exc)}")
            sock.sendto(pack_measurement(stats.periods + 1, 0.0, [], True), client)
        if session.simulation is not None and session.simulation.interrupt is not None and not stats.interrupted:
            stats.interrupted = getattr(session.simulation.interrupt, "signum", 2)  # stopped inside a step
    return stats


def _loop(session, sock, client, obs, t0: float, window: float, stats: ServeStats) -> None:
    """The served periods, from the first measurement to the last (flagged) one."""
    n = len(session.external)
    held = [0.0] * n
    seq = 0
    while True:
        seq += 1
        values = [] if obs.done else [(j.y, j.y_dot, j.ref, j.ref_d, j.ref_dd)
                                      for j in (obs.joints[name] for name in session.external)]
        if not obs.done:
            stats.periods += 1  # counted before it is sent: a stop right after still counts it
        sent = time.monotonic()
        sock.sendto(pack_measurement(seq, obs.t, values, obs.done), client)
        if obs.done:
            break
        due = t0 + obs.t
        period = session.scenario.joint(session.external[0]).control_dt
        answer_by = due + window * period
        got = None
        while got is None:
            left = answer_by - time.monotonic()
            if left <= 0 or not select.select([sock], [], [], left)[0]:
                break
            try:
                data, addr = sock.recvfrom(2048)
            except BlockingIOError:
                continue
            try:
                rseq, cmds = unpack_command(data)
            except (ValueError, struct.error):
                stats.malformed += 1
                continue
            if rseq == seq and len(cmds) == n and all(np.isfinite(cmds)):
                got = cmds
                stats.round_trip_us.append((time.monotonic() - sent) * 1e6)
            elif rseq < seq:
                stats.late += 1  # an answer to an earlier measurement
            else:
                stats.malformed += 1
        if got is None:
            stats.missing += 1
        else:
            stats.on_time += 1
            held = got
        obs = session.step(dict(zip(session.external, held, strict=True)))
        if time.monotonic() > t0 + obs.t and not obs.done:
            stats.deadline_misses += 1
        else:
            _wait_until(t0 + obs.t)


def parse_bind(text: str) -> tuple[str, int]:
    from hydrosim.errors import InputError

    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError("--bind", text, "expected host:port (port 1-65535), e.g. 127.0.0.1:9870")
    return host, int(port)


def run_serve(args) -> int:
    """The ``serve`` subcommand."""
    import sys

    from hydrosim.core.scenario import load, parse_override
    from hydrosim.errors import InputError
    from hydrosim.interrupts import Interrupted, deferred_signals, interruptible
    from hydrosim.outputs.rundir import run_metrics, write_run

    bind = parse_bind(args.bind)
    overrides = dict(parse_override(s) for s in args.overrides)
    scenario = load(args.scenario, overrides)
    external = [e.strip() for e in args.external.split(",") if e.strip()]
    for name in external:
        if name not in scenario.joint_names:
            raise InputError("--external", name, f"expected a joint of {scenario.name}: "
                                                 f"{', '.join(scenario.joint_names)}")
    periods = {scenario.joint(n).control_dt for n in external}
    if len(periods) != 1:
        raise InputError("--external", args.external, "expected joints that share one control_dt")
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_serve"
    from hydrosim.cli import _check_out

    _check_out(out, args.force)
    from hydrosim.session import Session

    session = Session(scenario, external, command=args.command_kind)
    stats, late = ServeStats(), None
    try:
        with deferred_signals():
            try:
                with interruptible():
                    stats = serve(session, bind, window=args.window, on_listening=lambda a: print(
                        f"listening on {a[0]}:{a[1]} (UDP): {scenario.name}, external {', '.join(external)}; "
                        "waiting for a client's hello", file=sys.stderr, flush=True))
            except KeyboardInterrupt as exc:
                late = exc
            trace = session.close()
            if trace is None:  # stopped before a client came
                print("interrupted before a client said hello: nothing to write", file=sys.stderr)
                return 128 + getattr(late, "signum", 2)
            metrics = run_metrics(scenario, trace, session.simulation.wall_time_s)
            metrics["serve"] = stats.to_dict()
            write_run(out, scenario, trace, metrics, record=not args.no_record)
    except Interrupted as exc:
        late = late or exc
    s = stats.to_dict()
    print(f"{scenario.name}: {s['periods']} periods, commands on time {s['commands_on_time']}, late "
          f"{s['commands_late']}, missing {s['commands_missing']}; deadline misses {s['deadline_misses']}; "
          f"round trip {s['round_trip_us']}")
    print(f"outputs: {out}/")
    if late is not None:
        return 128 + getattr(late, "signum", 2)
    if stats.interrupted:
        print(f"interrupted: {trace.message}; outputs up to that sample written", file=sys.stderr)
        return 128 + stats.interrupted
    return 0 if trace.status == "complete" else 1


def configure_parser(sub) -> None:
    p = sub.add_parser("serve", help="serve a scenario in real time: external joints commanded over UDP")
    p.add_argument("scenario", help="scenario TOML file, or a bundled scenario's name (hydrosim list)")
    p.add_argument("--external", required=True, help="comma-separated joints commanded from outside, e.g. elbow")
    p.add_argument("--bind", default="127.0.0.1:9870", help="host:port to listen on (UDP; default 127.0.0.1:9870)")
    p.add_argument("--command", dest="command_kind", choices=("torque", "spool"), default="torque",
                   help="what a command is: joint torque in N m (default), or a valve joint's spool command")
    p.add_argument("--window", type=float, default=0.5,
                   help="how long a command may take, as a fraction of the control period (default 0.5)")
    p.add_argument("--out", help="output directory (default runs/<name>_serve/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario value (repeatable)")
    p.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    p.add_argument("--force", action="store_true", help="replace an existing output directory")
