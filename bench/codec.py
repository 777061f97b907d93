"""Codec benchmark: framer + decode of a 16-sonar MobileSim SIP, and encode of common commands.

Pinned to one core. Prints its figures as one JSON object on the last line. Target: >= 20,000 SIP
decodes per second (100 robots at 10 Hz under 5 % of a core).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable

from arcos.codec import decode_robot_packet, decode_robot_packet_construct, encode_robot_packet
from arcos.commands import CommandPacket
from arcos.constants import Command
from arcos.framing import Framer, encode_frame
from arcos.packets import Sip, SonarReading


def mobilesim_sip() -> bytes:
    sip = Sip(2061, 0xFE64, 1023, 100, 100, 130, 0, 0, 0x1F, 0,
              tuple(SonarReading(i, 1000 + 37 * i) for i in range(16)),
              0, 0, 0, 0xFF, 0xFF, 130, 0, 0, 0, 0, -127, 0)
    return encode_frame(encode_robot_packet(sip))


def rate(fn: Callable[[], object], seconds: float = 2.0) -> float:
    n = 0
    t0 = time.perf_counter()
    while True:
        for _ in range(200):
            fn()
        n += 200
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def main() -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})
    frame = mobilesim_sip()
    sip = decode_robot_packet(frame[3:-2])
    framer = Framer()

    def framer_and_decode() -> object:
        return [decode_robot_packet(b) for b in framer.feed(frame)]

    def construct_decode() -> object:
        return decode_robot_packet_construct(frame[3:-2])

    vel = CommandPacket.build(Command.VEL, 200)
    cmds = [vel, CommandPacket.build(Command.RVEL, -15), CommandPacket.build(Command.PULSE)]

    def encode_commands() -> object:
        return [c.encode() for c in cmds]

    def build_and_encode_vel() -> object:
        return CommandPacket.build(Command.VEL, 200).encode()

    figures: dict[str, float] = {
        "sip_frame_bytes": len(frame),
        "sip_framer_decode_per_s": round(rate(framer_and_decode)),
        "sip_construct_decode_per_s": round(rate(construct_decode, 1.0)),
        "sip_encode_per_s": round(rate(lambda: encode_frame(encode_robot_packet(sip)))),
        "command_encode_per_s": round(3 * rate(encode_commands)),
        "vel_build_and_encode_per_s": round(rate(build_and_encode_vel)),
        "target_sip_decode_per_s": 20000,
    }
    figures["cpu_share_100_robots_10hz_pct"] = round(100.0 * 1000 / figures["sip_framer_decode_per_s"], 2)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
