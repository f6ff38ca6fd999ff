"""An example client of `hydrosim serve`: a PD loop on the external joints over the UDP protocol
(docs/serving.md). Run the server first, e.g.

    hydrosim serve elbow_step --external elbow --bind 127.0.0.1:9870
    python scenarios/serve_client.py --address 127.0.0.1:9870 --kp 6e4 --kd 6e3

The client says hello (seq 0, no commands), reads the acknowledgement (the rate, the command ranges), then
answers each measurement at once with u = kp (ref - y) + kd (ref_d - y_dot) per joint (N m), clipped to the
command's range, until the end message. It prints the rate, how many measurements it answered, the
refusals it got and how the run ended.
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from hydrosim.serve import ENDS, Ack, End, Measurement, Refusal, pack_command, unpack  # noqa: E402


def run(address: tuple[str, int], kp: float, kd: float, timeout_s: float = 30.0) -> dict:
    answered, refusals, ack = 0, 0, None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(timeout_s)
        sock.sendto(pack_command(0, []), address)  # hello
        while True:
            msg = unpack(sock.recvfrom(2048)[0])
            if isinstance(msg, Ack):
                ack = msg
            elif isinstance(msg, Refusal):
                refusals += 1
            elif isinstance(msg, End):
                return {"rate_hz": ack.rate_hz if ack else None, "answered": answered, "refusals": refusals,
                        "end": ENDS.get(msg.code, str(msg.code)), "message": msg.message}
            elif isinstance(msg, Measurement):
                ranges = ack.ranges if ack else [(-float("inf"), float("inf"))] * len(msg.joints)
                cmds = [min(max(kp * (ref - y) + kd * (ref_d - y_dot), lo), hi)
                        for (y, y_dot, ref, ref_d, _), (lo, hi) in zip(msg.joints, ranges, strict=True)]
                sock.sendto(pack_command(msg.seq, cmds), address)
                answered += 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default="127.0.0.1:9870")
    p.add_argument("--kp", type=float, default=6e4, help="N m/rad")
    p.add_argument("--kd", type=float, default=6e3, help="N m s/rad")
    args = p.parse_args(argv)
    host, _, port = args.address.rpartition(":")
    r = run((host, int(port)), args.kp, args.kd)
    print(f"answered {r['answered']} measurements at {r['rate_hz']:g} Hz; {r['refusals']} refused; "
          f"ended {r['end']}: {r['message']}")
    return 0 if r["end"] == "complete" else 1


if __name__ == "__main__":
    raise SystemExit(main())
