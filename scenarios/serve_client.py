"""An example client of `hydrosim serve`: a PD loop on the external joints over the UDP protocol
(docs/serving.md). Run the server first, e.g.

    hydrosim serve elbow_step --external elbow --bind 127.0.0.1:9870
    python scenarios/serve_client.py --address 127.0.0.1:9870 --kp 6e4 --kd 6e3

Each measurement is answered at once with u = kp (ref - y) + kd (ref_d - y_dot) per joint (N m). The client
says hello first (seq 0, no commands) and stops at the measurement flagged as the last. It prints how many
measurements it answered.
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from hydrosim.serve import pack_command, unpack_measurement  # noqa: E402


def run(address: tuple[str, int], kp: float, kd: float, timeout_s: float = 30.0) -> int:
    answered = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(timeout_s)
        sock.sendto(pack_command(0, []), address)  # hello
        while True:
            data, _ = sock.recvfrom(2048)
            seq, t, joints, done = unpack_measurement(data)
            if done:
                return answered
            cmds = [kp * (ref - y) + kd * (ref_d - y_dot) for y, y_dot, ref, ref_d, _ in joints]
            sock.sendto(pack_command(seq, cmds), address)
            answered += 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default="127.0.0.1:9870")
    p.add_argument("--kp", type=float, default=6e4, help="N m/rad")
    p.add_argument("--kd", type=float, default=6e3, help="N m s/rad")
    args = p.parse_args(argv)
    host, _, port = args.address.rpartition(":")
    print(f"answered {run((host, int(port)), args.kp, args.kd)} measurements")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
