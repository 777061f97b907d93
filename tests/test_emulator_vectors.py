"""The emulator against the recordings of real ARIA/AMRISim conversations in tests/data/vectors.

* With ``box.map`` loaded and the robot at the origin facing +x, the first SIP's sonar ranges agree with the
  real simulator's (listed in vectors/README.md) within 25 mm.
* The client frames of each recorded conversation, replayed over TCP with their recorded timing (compressed
  by the server's speed), get replies of the same types in the same order. How many SIPs fall between two
  replies depends on timing (none, sometimes: in one recording AMRISim's first SIP went out just before the
  CONFIG packet, in the other just after), so the non-SIP replies must match exactly and SIPs must flow from
  OPEN to CLOSE in both.
"""

from __future__ import annotations

import asyncio
import itertools
from pathlib import Path

import numpy as np
import pytest

from arcos.codec import decode_robot_packet
from arcos.constants import PacketType
from arcos.packets import SimStat, SyncReply
from emulator.mapfile import load_map
from emulator.session import EMULATOR_NAME
from emulator.world import RobotSpec, World
from tests.emulator_helpers import TIMEOUT, RawClient, running
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)
from tests.vectors import Frame, load

# vectors/README.md: the first SIP's ranges in box.map at the origin facing +x
REAL_BOX_MAP_SONAR = [1364, 1803, 2139, 644, 644, 2139, 1777, 1344, 1344, 1777, 2012, 1751, 1752, 2013, 1803, 1364]
RECORDINGS = ["aria-to-mobilesim-nomap.jsonl", "aria-to-mobilesim-boxmap.jsonl",
              "simcommands-to-mobilesim-boxmap.jsonl"]
SPEED = 4.0  # replay 4x faster than recorded, the server's world running at the same speed




def box_world(data: Path, with_map: bool = True) -> World:
    m = load_map(data / "vectors" / "box.map") if with_map else None
    return World([RobotSpec("r1")], np.random.default_rng(0), map=m)


def reply_kinds(types: list[int]) -> list[str]:
    """Packet types in order, each run of SIPs (0x3X) as one ``SIP``."""
    names = ["SIP" if PacketType.is_sip_class(t) else f"0x{t:02X}" for t in types]
    return [k for k, _ in itertools.groupby(names)]


def non_sip(kinds: list[str]) -> list[str]:
    return [k for k in kinds if k != "SIP"]


def test_reply_kinds_groups_sips() -> None:
    kinds = reply_kinds([0, 1, 2, 0x20, 0x32, 0x32, 0x62, 0x32, 0x33])
    assert kinds == ["0x00", "0x01", "0x02", "0x20", "SIP", "0x62", "SIP"]
    assert non_sip(kinds) == ["0x00", "0x01", "0x02", "0x20", "0x62"]


async def test_first_sip_sonar_matches_real_simulator_in_box_map(data_dir: Path) -> None:
    world = box_world(data_dir)
    async with running(world, speed=2.0) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        try:
            await raw.handshake()
            await raw.wait_count(PacketType.SIP_STOPPED, 1)
            first = raw.sips()[0]
        finally:
            await raw.close()
    got = {r.number: r.range for r in first.sonar}
    assert sorted(got) == list(range(16))
    diffs = [got[k] - REAL_BOX_MAP_SONAR[k] for k in range(16)]
    assert max(abs(d) for d in diffs) <= 25, diffs


async def test_first_recorded_sip_matches_the_readme(data_dir: Path) -> None:
    """The README's ranges are the recording's: the comparison above is against what AMRISim sent."""
    frames = load(data_dir / "vectors" / "aria-to-mobilesim-boxmap.jsonl")
    sip = next(decode_robot_packet(f.body) for f in frames
               if f.direction == "r2c" and PacketType.is_sip_class(f.body[0]))
    assert [r.range for r in sip.sonar] == REAL_BOX_MAP_SONAR  # type: ignore[union-attr]


async def replay(port: int, world: World, frames: list[Frame]) -> RawClient:
    """Send the c2r frames at their recorded times / SPEED (frames recorded together go in one write), then
    wait for the emulator to close the connection after the recorded CLOSE."""
    raw = await RawClient.open(port, world)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    sent = [f for f in frames if f.direction == "c2r"]
    replies = [f.t for f in frames if f.direction == "r2c" and not PacketType.is_sip_class(f.body[0])]
    for _, group in itertools.groupby(sent, key=lambda f: round(f.t, 2)):
        batch = list(group)
        delay = t0 + batch[0].t / SPEED - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
        # Causal, not only timed: the replies the real simulator had sent before this batch must have arrived
        # (a stalled machine would otherwise send CLOSE before the SIP that carries a SIMSTAT's turn).
        due = sum(1 for t in replies if t < batch[0].t)
        end = loop.time() + TIMEOUT
        while sum(1 for g in raw.got if not PacketType.is_sip_class(g.ptype)) < due and loop.time() < end:
            await asyncio.sleep(0.005)
        await raw.send(b"".join(f.data for f in batch))
    await asyncio.wait_for(raw.eof.wait(), TIMEOUT)
    return raw


@pytest.mark.parametrize("name", RECORDINGS)
async def test_recorded_conversation_gets_same_reply_types(data_dir: Path, name: str) -> None:
    frames = load(data_dir / "vectors" / name)
    world = box_world(data_dir, with_map="boxmap" in name)
    async with running(world, speed=SPEED) as srv:
        raw = await replay(srv.endpoints[0].port, world, frames)
        await raw.close()
        session = srv.ports[0].session
    want = reply_kinds([f.body[0] for f in frames if f.direction == "r2c"])
    got = reply_kinds([g.ptype for g in raw.got])
    assert non_sip(got) == non_sip(want)
    assert got[:3] == want[:3] == ["0x00", "0x01", "0x02"]  # the sync replies, no SIP before OPEN
    assert "0x20" in got[3:5]  # CONFIG right after CONFIG 1 (with or without the first SIP before it)
    assert got.count("SIP") >= non_sip(want).count("0x62") and got[-1] == want[-1] == "SIP"
    sync2 = next(g.packet for g in raw.got if g.ptype == 2)
    assert isinstance(sync2, SyncReply) and sync2.name == EMULATOR_NAME and sync2.subtype == "p3dx"
    assert session.stats.bad_commands == 0 and session.framer.stats.dropped == 0
    assert session.stats.sessions == 1 and srv.ports[0].writer is None  # CLOSE ended the session


async def test_recorded_sim_commands_true_poses(data_dir: Path) -> None:
    """SIM_SET_POSE (-1000, 500, 45) then SIM_STAT 1 reports that pose, as AMRISim did; after SIM_RESET the
    robot is back at its start pose (AMRISim's: the origin)."""
    name = "simcommands-to-mobilesim-boxmap.jsonl"
    frames = load(data_dir / "vectors" / name)
    recorded = [p for p in (decode_robot_packet(f.body) for f in frames if f.direction == "r2c")
                if isinstance(p, SimStat)]
    world = box_world(data_dir)
    async with running(world, speed=SPEED) as srv:
        raw = await replay(srv.endpoints[0].port, world, frames)
        await raw.close()
    ours = [g.packet for g in raw.got if isinstance(g.packet, SimStat)]
    assert len(ours) == len(recorded) == 3
    for mine, real in zip(ours[1:], recorded[1:], strict=True):
        assert (mine.true_x, mine.true_y, mine.true_th) == (real.true_x, real.true_y, real.true_th)
    # odometry after SETO and after SIM_RESET reads 0, 0, 0 as in the recording
    last = raw.sips()[-1]
    assert (last.x, last.y, last.th) == (0, 0, 0)
