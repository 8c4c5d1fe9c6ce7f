"""A socketcand client in its own process, for the socketcand server's tests.

Usage: ``python socketcand_peer.py PORT N_RECEIVE [ID#HEX ...]``. It connects with
python-can's unmodified ``socketcand`` interface, prints ``ready``, sends the frames given
(``ID`` hex: 3 digits for an 11-bit id, 8 for a 29-bit one), then prints each of the next
``N_RECEIVE`` frames it receives as ``frame ID#HEX``, and ``done``. It gives up after 5 s.
"""

from __future__ import annotations

import sys
import time

import can

__all__ = ["main"]


def main(argv: list[str]) -> int:
    port, expected, frames = int(argv[0]), int(argv[1]), argv[2:]
    bus = can.Bus(
        interface="socketcand", host="127.0.0.1", port=port, channel="can0", ignore_config=True
    )
    try:
        print("ready", flush=True)
        for text in frames:
            ident, data = text.split("#")
            bus.send(
                can.Message(
                    arbitration_id=int(ident, 16),
                    data=bytes.fromhex(data),
                    is_extended_id=len(ident) == 8,
                )
            )
        received = 0
        deadline = time.monotonic() + 5.0
        while received < expected and time.monotonic() < deadline:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                continue
            width = 8 if msg.is_extended_id else 3
            print(f"frame {msg.arbitration_id:0{width}X}#{bytes(msg.data).hex()}", flush=True)
            received += 1
        print("done", flush=True)
        return 0 if received == expected else 1
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
