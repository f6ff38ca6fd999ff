"""Real-time serving (hydrosim.serve) through the real command line: a real `hydrosim serve` process and UDP
clients on 127.0.0.1. The contract of docs/serving.md: one client per session, strays counted apart, counters
that add up, bad commands refused with a reply (the run goes on), a vanished client ends the run, the rate in
the acknowledgement, every message's layout, bad options and bind errors as one line and exit 2."""

from __future__ import annotations

import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from tests_support import ROOT, StderrWatch

from hydrosim import serve as hs
from hydrosim.serve import Ack, End, Measurement, Refusal, pack_command, unpack

CLIENT_SUM = ("commands_on_time", "commands_late", "commands_non_finite", "commands_out_of_range",
              "datagrams_malformed", "hellos_repeated")


class Server:
    """``hydrosim serve`` on a free loopback port (``--bind 127.0.0.1:0``); :attr:`port` once it listens."""

    def __init__(self, tmp_path, scenario="elbow_step", *args, duration=1.0):
        self.out = tmp_path / "served"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hydrosim.cli", "serve", scenario, "--external", "elbow", "--bind",
             "127.0.0.1:0", "--out", str(self.out), "--set", f"duration={duration}", "--no-record", *args],
            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.err = StderrWatch(self.proc.stderr)
        m = self.err.wait_for(r"listening on 127\.0\.0\.1:(\d+) \(UDP\)[^\n]*\n", 180)
        assert m, self.err.text
        self.listening = m.group(0)
        self.port = int(m.group(1))

    def finish(self, timeout=120) -> tuple[int, str, str, dict | None]:
        self.err.drain()
        stdout = self.proc.stdout.read().decode()
        rc = self.proc.wait(timeout=timeout)
        metrics = self.out / "metrics.json"
        return rc, stdout, self.err.text, json.loads(metrics.read_text()) if metrics.is_file() else None


class Client:
    """A UDP client socket talking to the server at ``port``; every receive has a deadline."""

    def __init__(self, port):
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(60)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def recv(self):
        return unpack(self.sock.recvfrom(2048)[0])

    def recv_until(self, kind):
        """Messages up to the first of ``kind`` (bounded: at most 100000): (others, that one)."""
        others = []
        for _ in range(100000):
            msg = self.recv()
            if isinstance(msg, kind):
                return others, msg
            others.append(msg)
        raise AssertionError(f"no {kind.__name__}")

    def answer_until_end(self, value: float = 0.0) -> int:
        """Answer every measurement with ``value`` until the server's last message (bounded); how many answered."""
        answered = 0
        for _ in range(100000):
            msg = self.recv()
            if isinstance(msg, End):
                return answered
            if isinstance(msg, Measurement):
                self.send(pack_command(msg.seq, [value]))
                answered += 1
        raise AssertionError("no End")

    def close(self):
        self.sock.close()


def assert_counters_add_up(s: dict) -> None:
    assert s["periods"] == s["commands_on_time"] + s["periods_held"] + s["periods_cut"]
    assert s["periods_cut"] in (0, 1)
    assert s["client_datagrams"] == sum(s[k] for k in CLIENT_SUM)
    assert math.isclose(s["held"]["total_s"], s["periods_held"] * s["period_s"], rel_tol=1e-9, abs_tol=1e-12)
    assert s["held"]["longest_s"] <= s["held"]["total_s"] + 1e-12
    assert (s["held"]["episodes"] == 0) == (s["periods_held"] == 0)


def test_every_message_round_trips_with_its_documented_length():
    joints = [(0.1, 0.2, 0.3, 0.4, 0.5), (1.0, 2.0, 3.0, 4.0, 5.0)]
    data = hs.pack_measurement(7, 0.25, joints)
    assert len(data) == 20 + 40 * 2  # docs/serving.md: 20 + 40 n bytes
    assert unpack(data) == Measurement(7, 0.25, joints)
    assert len(pack_command(7, [1.5, -2.0])) == 10 + 8 * 2
    assert hs.unpack_command(pack_command(7, [1.5, -2.0])) == (7, [1.5, -2.0])
    ack = hs.pack_ack(2, "spool", 500.0, 0.002, 0.001, 1.0, 3.0, [(-1.0, 1.0), (-math.inf, math.inf)])
    assert len(ack) == 50 + 16 * 2
    assert unpack(ack) == Ack(2, 2, "spool", 500.0, 0.002, 0.001, 1.0, 3.0, [(-1.0, 1.0), (-math.inf, math.inf)])
    ref = hs.pack_refusal(9, hs.OUT_OF_RANGE, "elbow: 1e308 é")
    assert len(ref) == 12 + len("elbow: 1e308 é".encode()) and unpack(ref) == Refusal(9, hs.OUT_OF_RANGE,
                                                                                      "elbow: 1e308 é")
    end = hs.pack_end(501, 1.0, hs.CLIENT_LOST, "client lost at t = 0.5 s")
    assert len(end) == 20 + 24 and unpack(end) == End(501, 1.0, hs.CLIENT_LOST, "client lost at t = 0.5 s")
    assert len(hs.pack_end(1, 0.0, 0, "x" * 5000)) == 20 + hs.MAX_TEXT  # the text is bounded
    for bad in (b"", b"HSM1", data[:-1], ack + b"\0", b"HSE1" + end[4:-1], b"XXXX" + data[4:]):
        with pytest.raises(ValueError):
            unpack(bad)
    for bad in (b"", b"HSC1\0", pack_command(1, [1.0])[:-1], b"HSX1" + pack_command(1, [])[4:]):
        with pytest.raises(ValueError):
            hs.unpack_command(bad)


@pytest.mark.slow
def test_a_served_run_with_the_example_client(tmp_path):
    server = Server(tmp_path)
    assert "at 500 Hz (control period 2 ms" in server.listening  # the rate is said (elbow_step: 2 ms)
    started = time.monotonic()
    client = subprocess.run([sys.executable, str(ROOT / "scenarios" / "serve_client.py"), "--address",
                             f"127.0.0.1:{server.port}"], capture_output=True, text=True, timeout=120)
    served_s = time.monotonic() - started
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 0, stderr
    assert client.returncode == 0, client.stderr
    assert re.match(r"answered \d+ measurements at 500 Hz; \d+ refused; ended complete", client.stdout)
    s = metrics["serve"]
    periods = round(1.0 / 0.002)  # the elbow's control period in elbow_step
    assert s["periods"] == periods == metrics["samples"] // 2
    assert s["rate_hz"] == 500.0 and s["ended"] == "complete"
    assert_counters_add_up(s)
    assert s["commands_on_time"] >= 0.5 * periods  # localhost answers within half a period (mostly)
    assert int(client.stdout.split()[1]) == periods >= s["client_datagrams"]  # one answer per measurement
    assert s["client_datagrams"] == s["commands_on_time"] + s["commands_late"]
    assert s["clients_refused"] == s["foreign_datagrams"] == 0
    assert metrics["status"] == "complete"
    # paced to real time: 1 s of simulated time took at least that long for the client (its start included)
    assert served_s >= 1.0


@pytest.mark.slow
def test_bad_commands_are_refused_with_a_reply_and_the_run_is_never_lost(tmp_path):
    # --command spool on the hydraulic elbow (1 kHz): a spool command of 1e308 was a server traceback
    server = Server(tmp_path, "elbow_hydraulic_sine", "--command", "spool", "--window", "0.9", duration=0.3)
    c = Client(server.port)
    c.send(pack_command(0, []))
    ack = c.recv()
    assert isinstance(ack, Ack) and ack.version == 2 and ack.rate_hz == 1000.0 and ack.command == "spool"
    assert ack.n == 1 and ack.ranges == [(-1.0, 1.0)] and ack.duration_s == 0.3
    first = c.recv()
    assert isinstance(first, Measurement) and first.seq == 1 and first.t == 0.0  # right after the acknowledgement
    bad = [(pack_command(1, [math.nan]), hs.NON_FINITE), (pack_command(1, [math.inf]), hs.NON_FINITE),
           (pack_command(1, [-math.inf]), hs.NON_FINITE), (pack_command(1, [1e308]), hs.OUT_OF_RANGE),
           (pack_command(1, [-1.5]), hs.OUT_OF_RANGE), (pack_command(1, [0.1, 0.2]), hs.WRONG_COUNT),
           (pack_command(999, [0.1]), hs.UNKNOWN_SEQ), (b"garbage", hs.MALFORMED),
           (pack_command(1, [0.1])[:-3], hs.MALFORMED)]
    for data, _ in bad:
        c.send(data)
    c.send(pack_command(0, []))  # a repeated hello: the acknowledgement again
    valid = {0.0}  # the command held before the first valid one
    refusals, ack_again, seq, late_sent = [], 0, 1, False
    for _ in range(100000):  # bounded: the run has 300 periods
        if seq == 1 and not valid - {0.0}:
            c.send(pack_command(1, [0.05]))
            valid.add(0.05)
        msg = c.recv()
        if isinstance(msg, Refusal):
            refusals.append(msg)
        elif isinstance(msg, Ack):
            ack_again += 1
        elif isinstance(msg, End):
            end = msg
            break
        elif isinstance(msg, Measurement):
            seq = msg.seq
            if seq == 5 and not late_sent:
                c.send(pack_command(4, [0.0]))  # an answer to measurement 4, whose window has closed
                late_sent = True
            cmd = round(0.05 + 1e-3 * (seq % 7), 6)
            valid.add(cmd)
            c.send(pack_command(seq, [cmd]))
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 0 and "Traceback" not in stderr, stderr
    assert end.code == hs.COMPLETE and metrics["status"] == "complete" and metrics["samples"] == 300
    codes = [r.code for r in refusals]
    for code in (hs.NON_FINITE, hs.OUT_OF_RANGE, hs.WRONG_COUNT, hs.UNKNOWN_SEQ, hs.MALFORMED):
        assert codes.count(code) == [b[1] for b in bad].count(code), (code, refusals)
    assert hs.LATE in codes and ack_again == 1
    assert all(r.seq in (0, 1, 999, 4) or r.code == hs.LATE for r in refusals)
    assert "[-1, 1], got 1e+308" in next(r.reason for r in refusals if r.code == hs.OUT_OF_RANGE)
    s = metrics["serve"]
    assert_counters_add_up(s)
    assert (s["commands_non_finite"], s["commands_out_of_range"], s["datagrams_malformed"]) == (3, 2, 4)
    assert s["hellos_repeated"] == 1 and s["commands_late"] >= 1
    assert s["commands_late"] + s["commands_on_time"] == s["client_datagrams"] - 10  # the 10 others above
    # nothing refused reached the pipeline: every spool command applied is one the client sent validly
    from hydrosim.outputs.parquet import read_parquet

    applied = set(np.round(read_parquet(server.out / "trace.parquet")["elbow/spool_cmd"], 9))
    assert applied <= {round(v, 9) for v in valid}, applied - valid
    assert len(refusals) == sum(s[k] for k in CLIENT_SUM[1:5])  # a reply for each datagram not applied


@pytest.mark.slow
def test_one_client_per_session_others_refused_and_strays_counted_apart(tmp_path):
    server = Server(tmp_path, duration=0.5)
    c, intruder = Client(server.port), Client(server.port)
    c.send(pack_command(0, []))
    assert isinstance(c.recv(), Ack)
    intruder.send(pack_command(0, []))  # a second hello, from another port
    sent_by_intruder, busy = 0, None
    for _ in range(100000):
        msg = c.recv()
        if isinstance(msg, End):
            break
        if isinstance(msg, Refusal):  # a late answer (a loaded machine)
            assert msg.code == hs.LATE
            continue
        assert isinstance(msg, Measurement)
        c.send(pack_command(msg.seq, [10.0]))
        intruder.send(pack_command(msg.seq, [9999.0]))  # the same seq, from another address: ignored
        sent_by_intruder += 1
        if busy is None:
            busy = intruder.recv()
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 0, stderr
    assert isinstance(busy, Refusal) and busy.code == hs.BUSY and f":{c.sock.getsockname()[1]})" in busy.reason
    s = metrics["serve"]
    assert_counters_add_up(s)
    assert s["clients_refused"] == 1 and s["client"] == f"127.0.0.1:{c.sock.getsockname()[1]}"
    # every stray is counted apart (the last ones may still be queued when the run ends), none as the client's
    assert sent_by_intruder - 2 <= s["foreign_datagrams"] <= sent_by_intruder
    assert s["client_datagrams"] == s["commands_on_time"] + s["commands_late"]
    from hydrosim.outputs.parquet import read_parquet

    u = read_parquet(server.out / "trace.parquet")["elbow/u"]
    assert set(np.unique(u)) <= {0.0, 10.0}  # the intruder's 9999 N m never applied


@pytest.mark.slow
def test_a_vanished_client_ends_the_run_client_lost(tmp_path):
    server = Server(tmp_path, "elbow_step", "--client-timeout", "0.3", duration=30)
    c = Client(server.port)
    c.send(pack_command(0, []))
    assert isinstance(c.recv(), Ack)
    answered = 0
    while answered < 50:  # bounded: 50 measurements answered, then the client goes away
        msg = c.recv()
        if isinstance(msg, Refusal):  # a late answer (a loaded machine)
            assert msg.code == hs.LATE
            continue
        assert isinstance(msg, Measurement)
        c.send(pack_command(msg.seq, [0.0]))
        answered += 1
    last_t = msg.t
    gone = time.monotonic()
    c.close()
    rc, stdout, stderr, metrics = server.finish()
    waited = time.monotonic() - gone
    assert rc == 1 and "Traceback" not in stderr, stderr
    assert re.search(r"client lost at t = [\d.]+ s \(no valid command for 0\.3 s\)", stderr)
    assert metrics["status"] == "partial" and metrics["message"].startswith("client lost at t = ")
    s = metrics["serve"]
    assert s["ended"] == metrics["message"]
    assert_counters_add_up(s)
    lost_t = float(re.search(r"t = ([\d.]+) s", s["ended"]).group(1))
    assert last_t < lost_t < 30 and waited >= 0.3  # not before the timeout had passed
    assert s["held"]["longest_s"] >= lost_t - last_t - 1e-9  # the final hold: from the last answer to lost_t
    if s["held"]["episodes"] <= hs.HELD_LISTED:
        start, duration = s["held"]["first"][-1]
        assert start <= last_t + 0.002 + 1e-9 and math.isclose(start + duration, lost_t + 0.002, abs_tol=1e-9)
    assert metrics["samples"] == round(lost_t / 0.001)  # rows up to the sample it was lost at


@pytest.mark.slow
def test_a_flood_neither_stops_the_server_nor_upsets_its_pacing(tmp_path):
    server = Server(tmp_path, duration=1.0)
    stop, sent = threading.Event(), [0]

    def flood():  # about 5 kHz from another address: 10 datagrams every 2 ms, until the run ends
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(100000):
                if stop.is_set():
                    return
                for _ in range(10):
                    s.sendto(b"HSC1 flood " + bytes(20), ("127.0.0.1", server.port))
                    sent[0] += 1
                stop.wait(0.002)

    flooder = threading.Thread(target=flood, daemon=True)
    flooder.start()
    started = time.monotonic()
    client = subprocess.run([sys.executable, str(ROOT / "scenarios" / "serve_client.py"), "--address",
                             f"127.0.0.1:{server.port}"], capture_output=True, text=True, timeout=120)
    served_s = time.monotonic() - started
    stop.set()
    flooder.join(10)
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 0 and client.returncode == 0, stderr
    s = metrics["serve"]
    assert_counters_add_up(s)
    assert s["periods"] == 500 and metrics["status"] == "complete"
    # the strays were counted apart, none as the client's: every datagram of the client's the server read was
    # one of its answers (on time or late); answers still in flight when the run ended are not read (a client
    # lagging on a loaded machine). The on-time share with and without a flood is measured in
    # benchmarks/bench_serve.py (a timing, not a test)
    answered = int(client.stdout.split()[1])
    assert answered == 500 and s["client_datagrams"] <= answered
    assert s["client_datagrams"] == s["commands_on_time"] + s["commands_late"]
    assert s["foreign_datagrams"] >= 0.5 * sent[0] and s["send_failures"] == 0
    assert served_s >= 1.0  # paced: never ahead of the wall clock


@pytest.mark.slow
def test_ctrl_c_ends_a_served_run_with_its_outputs(tmp_path):
    server = Server(tmp_path, duration=60)
    c = Client(server.port)
    c.send(pack_command(0, []))
    answered = 0
    for _ in range(100000):
        msg = c.recv()
        if isinstance(msg, End):
            break
        if isinstance(msg, Measurement):
            c.send(pack_command(msg.seq, [0.0]))
            answered += 1
            if answered == 200:  # the run is going: stop it as a user would
                server.proc.send_signal(signal.SIGINT)
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 130, stderr
    assert msg.code == hs.INTERRUPTED and msg.message.startswith("interrupted by SIGINT")
    assert metrics["status"] == "partial" and 200 <= metrics["serve"]["periods"] < 30000
    assert_counters_add_up(metrics["serve"])
    assert "Traceback" not in stderr


def _serve_cli(tmp_path, *args):
    out = tmp_path / "never"
    res = subprocess.run([sys.executable, "-m", "hydrosim.cli", "serve", "elbow_step", "--external", "elbow",
                          "--out", str(out), *args], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    return res, out


@pytest.mark.slow  # about 4 s each: a process that loads the scenario
@pytest.mark.parametrize("args, where", [
    (["--window", "nan"], "--window"), (["--window", "inf"], "--window"), (["--window", "1e308"], "--window"),
    (["--window", "-1"], "--window"), (["--window", "0"], "--window"), (["--window", "1"], "--window"),
    (["--client-timeout", "nan"], "--client-timeout"), (["--client-timeout", "0"], "--client-timeout"),
    (["--client-timeout", "0.001"], "--client-timeout"),  # less than two control periods (2 ms each)
    (["--bind", "[::1]:9870"], "--bind"), (["--bind", "::1:9870"], "--bind"),
    (["--bind", "999.1.1.1:9870"], "--bind"), (["--bind", "not a host:9870"], "--bind"),
    (["--bind", "127.0.0.1:70000"], "--bind"), (["--bind", "127.0.0.1:"], "--bind"),
    (["--bind", "127.0.0.1:٩٨٧٠"], "--bind"),  # digits, but not ASCII ones
    (["--bind", "192.0.2.1:9870"], "--bind"),  # TEST-NET-1: no interface of this machine has it
    (["--external", "elbow,elbow"], "--external"),
])
def test_bad_options_and_bind_errors_are_one_line_and_exit_2(tmp_path, args, where):
    res, out = _serve_cli(tmp_path, *args)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {where}: "), res.stderr
    assert not out.exists()


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_a_port_in_use_is_one_line_and_exit_2(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        res, out = _serve_cli(tmp_path, "--bind", f"127.0.0.1:{port}")
    assert res.returncode == 2
    assert res.stderr.strip() == f"error: --bind: 127.0.0.1:{port}: cannot listen there: the port is in use " \
                                 "(another program listens there); choose another port"
    assert not out.exists()


@pytest.mark.slow
def test_a_signal_before_any_hello_writes_nothing(tmp_path):
    server = Server(tmp_path, duration=1.0)
    stray = Client(server.port)
    stray.send(b"not a hello")  # counted as foreign; the server still waits for a hello
    server.proc.send_signal(signal.SIGTERM)
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 143 and "interrupted before a client said hello: nothing to write" in stderr, stderr
    assert "Traceback" not in stderr and metrics is None and not server.out.exists()


@pytest.mark.slow
def test_oversized_and_lying_datagrams_are_malformed_and_a_new_port_is_another_client(tmp_path):
    server = Server(tmp_path, duration=0.2)
    c = Client(server.port)
    c.send(pack_command(0, []))
    assert isinstance(c.recv(), Ack)
    first = c.recv()
    c.send(b"HSC1" + (1).to_bytes(4, "little") + (65535).to_bytes(2, "little") + bytes(16))  # n says 65535
    c.send(pack_command(1, [0.0] * 1000))  # 8 kB: more than a command can be (cut at 2048 bytes when read)
    c.send(pack_command(first.seq, [0.0]))
    malformed = []
    for _ in range(1000):  # bounded; measurements meanwhile go unanswered (held), a late answer is refused LATE
        msg = c.recv()
        if isinstance(msg, Refusal) and msg.code != hs.LATE:
            malformed.append((msg.code, msg.seq))
            if len(malformed) == 2:
                break
    assert malformed == [(hs.MALFORMED, 0), (hs.MALFORMED, 0)]
    moved = Client(server.port)  # the same host, another port (a client that reopened its socket)
    moved.send(pack_command(0, []))
    assert moved.recv().code == hs.BUSY
    c.answer_until_end()
    rc, stdout, stderr, metrics = server.finish()
    assert rc == 0, stderr
    s = metrics["serve"]
    assert_counters_add_up(s)
    assert s["datagrams_malformed"] == 2 and s["clients_refused"] == 1
