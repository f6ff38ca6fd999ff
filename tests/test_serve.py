"""Real-time serving (hydrosim.serve) through the real command line and the bundled example client: the run is
paced, every period is accounted for (on time, late or missing), the outputs are written with the counts."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest
from tests_support import ROOT, free_port

from hydrosim.serve import pack_command, pack_measurement, unpack_command, unpack_measurement

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it


def test_the_protocol_round_trips():
    data = pack_measurement(7, 0.25, [(0.1, 0.2, 0.3, 0.4, 0.5), (1.0, 2.0, 3.0, 4.0, 5.0)], False)
    assert len(data) == 4 + 4 + 8 + 2 + 2 * 40 + 2
    assert unpack_measurement(data) == (7, 0.25, [(0.1, 0.2, 0.3, 0.4, 0.5), (1.0, 2.0, 3.0, 4.0, 5.0)], False)
    assert unpack_command(pack_command(7, [1.5, -2.0])) == (7, [1.5, -2.0])


def test_a_served_run_with_the_example_client(tmp_path):
    port = free_port()
    out = tmp_path / "served"
    server = subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "serve", "elbow_step", "--external", "elbow",
                               "--bind", f"127.0.0.1:{port}", "--out", str(out), "--set", "duration=1.0",
                               "--no-record"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    # wait for the server to say it listens (its first stderr line), then run the client
    line = server.stderr.readline()
    assert re.match(r"listening on 127\.0\.0\.1:\d+ \(UDP\)", line), line
    started = time.monotonic()
    client = subprocess.run([sys.executable, str(ROOT / "scenarios" / "serve_client.py"), "--address",
                             f"127.0.0.1:{port}"], capture_output=True, text=True, timeout=120)
    served_s = time.monotonic() - started
    stdout, stderr = server.communicate(timeout=120)
    assert server.returncode == 0, stderr
    assert client.returncode == 0, client.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    s = metrics["serve"]
    periods = round(1.0 / 0.002)  # the elbow's control period in elbow_step
    assert s["periods"] == periods == metrics["samples"] // 2
    assert s["commands_on_time"] + s["commands_missing"] == periods
    assert s["commands_on_time"] >= 0.5 * periods  # localhost answers within half a period (mostly)
    assert int(client.stdout.split()[1]) >= s["commands_on_time"]
    assert metrics["status"] == "complete"
    # paced to real time: 1 s of simulated time took at least that long for the client (its start included)
    assert served_s >= 1.0


def test_ctrl_c_ends_a_served_run_with_its_outputs(tmp_path):
    import signal
    import socket

    port = free_port()
    out = tmp_path / "served"
    server = subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "serve", "elbow_step", "--external", "elbow",
                               "--bind", f"127.0.0.1:{port}", "--out", str(out), "--set", "duration=60",
                               "--no-record"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    assert "listening on" in server.stderr.readline()
    answered = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(30)
        sock.sendto(pack_command(0, []), ("127.0.0.1", port))
        while True:
            seq, t, joints, done = unpack_measurement(sock.recvfrom(2048)[0])
            if done:
                break
            sock.sendto(pack_command(seq, [0.0]), ("127.0.0.1", port))
            answered += 1
            if answered == 200:  # the run is going: stop it as a user would
                server.send_signal(signal.SIGINT)
    stdout, stderr = server.communicate(timeout=120)
    assert server.returncode == 130, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "partial" and 200 <= metrics["serve"]["periods"] < 30000
    assert "Traceback" not in stderr
