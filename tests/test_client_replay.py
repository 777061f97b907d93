"""Replay the robot side of a recorded ARIA <-> simulator conversation against our client."""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

import pytest

from arcos import connect_tcp
from arcos.codec import decode_robot_packet
from arcos.packets import Sip
from arcos.params import P3DX
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

NOMAP = Path(__file__).resolve().parent / "data" / "vectors" / "aria-to-mobilesim-nomap.jsonl"




def load() -> list[tuple[float, str, bytes]]:
    rows = [json.loads(line) for line in NOMAP.read_text().splitlines() if line.strip()]
    return [(r["t"], r["dir"], bytes.fromhex(r["hex"])) for r in rows]


class Replayer:
    """A fake TCP robot: each client frame is answered with the recorded r2c frames in order.

    Handshake replies (SYNC echoes, SYNC2, CONFIG) go out one client frame at a time, as recorded; once the
    CONFIG has gone out the recorded SIPs follow every 10 ms (the client must not need the exact timing).
    """

    def __init__(self, rows: list[tuple[float, str, bytes]]) -> None:
        self.r2c = [b for _, d, b in rows if d == "r2c"]
        self.received = bytearray()
        self.sent = 0
        self.done = asyncio.Event()

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while self.sent < len(self.r2c):
                frame = self.r2c[self.sent]
                if frame[3] in (0x00, 0x01, 0x02, 0x20):  # wait for the client frame this answers
                    data = await asyncio.wait_for(reader.read(4096), 5.0)
                    if not data:
                        return
                    self.received += data
                    if frame[3] == 0x20 and b"\xfa\xfb\x06\x12" not in self.received:
                        continue  # not yet asked for CONFIG
                else:
                    await asyncio.sleep(0.01)
                writer.write(frame)
                await writer.drain()
                self.sent += 1
            self.done.set()
            while await reader.read(4096):
                pass
        finally:
            writer.close()


async def test_replay_nomap():
    rows = load()
    rep = Replayer(rows)
    recorded_sips = [p for p in (decode_robot_packet(b[3:-2]) for b in rep.r2c) if isinstance(p, Sip)]
    server = await asyncio.start_server(rep.handle, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    states = []
    try:
        async with connect_tcp("127.0.0.1", port, timeout=5.0, lost_after=5.0) as client:
            assert client.identity is not None
            assert (client.identity.name, client.identity.robot_class, client.identity.subtype) == \
                ("AMRISim", "Pioneer", "p3dx")
            assert client.params is P3DX
            cfg = client.config
            assert cfg is not None and cfg.serial_number == "SIM" and cfg.trans_vel_max == 3000
            assert cfg.reset_baud == 2 and cfg.sip_cycle == 100
            states.append(client.state)
            client.on_sip(states.append)
            await asyncio.wait_for(rep.done.wait(), 5.0)
            await asyncio.sleep(0.05)
            assert client.stats.dropped == 0 and client.stats.undecodable == 0
    finally:
        server.close()
        await server.wait_closed()
    assert [s.sip_count for s in states] == list(range(1, len(recorded_sips) + 1))
    for st, sip in zip(states, recorded_sips, strict=True):
        assert st.raw == sip
        assert all(e is not None and e.range == 5.0 and e.is_max_range for e in st.sonar)
        assert st.motors_enabled == bool(sip.flags & 1) and st.sonar_enabled
        assert st.battery == pytest.approx(13.0)
        assert st.th == pytest.approx(sip.th * P3DX.angle_conv)
        assert st.w == pytest.approx(math.radians(sip.rot_vel / 10.0))
    first, last = states[0], states[-1]
    assert first.pose == (0.0, 0.0, 0.0)
    moving = [s for s in states if s.v > 0]
    assert moving and max(s.v for s in moving) == pytest.approx(0.2, abs=0.01)
    assert max(s.w for s in states) == pytest.approx(math.radians(10), abs=0.002)
    # VEL 200 / RVEL 10 for about 2 s: an arc of ~0.4 m turning ~20 degrees, to the left
    assert last.x == pytest.approx(last.raw.x * P3DX.dist_conv / 1000.0)
    assert last.y == pytest.approx(last.raw.y * P3DX.dist_conv / 1000.0)
    assert 0.25 < last.x < 0.5 and 0.0 < last.y < 0.15
    assert math.radians(10) < last.th < math.radians(30)
