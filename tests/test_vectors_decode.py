"""Every frame of tests/data/vectors decodes to a known packet and encodes back to the same bytes."""

from __future__ import annotations

from pathlib import Path

import pytest

from arcos.codec import decode_robot_packet, decode_robot_packet_construct, encode_robot_packet
from arcos.commands import decode_command
from arcos.constants import Command
from arcos.framing import Framer, encode_frame
from arcos.packets import ConfigPacket, RawPacket, SimStat, Sip, SyncReply
from arcos.params import P3DX
from arcos.units import UnwrappedPose, unwrap_pose

from .vectors import load

FILES = ["aria-to-mobilesim-nomap.jsonl", "aria-to-mobilesim-boxmap.jsonl", "simcommands-to-mobilesim-boxmap.jsonl"]


@pytest.mark.parametrize("name", FILES)
def test_every_frame_round_trips(data_dir: Path, name: str) -> None:
    frames = load(data_dir / "vectors" / name)
    assert frames
    stream = b"".join(f.data for f in frames)
    framer = Framer()
    assert framer.feed(stream) == [f.body for f in frames]
    assert framer.stats.dropped == 0 and framer.stats.garbage_bytes == 0
    for f in frames:
        if f.direction == "r2c":
            p = decode_robot_packet(f.body)
            assert not isinstance(p, RawPacket), p
            assert decode_robot_packet_construct(f.body) == p
            assert encode_frame(encode_robot_packet(p)) == f.data
        else:
            c = decode_command(f.body)
            Command(c.command)  # a known command number
            assert c.encode() == f.data


def test_recorded_identity_and_config(data_dir: Path) -> None:
    frames = load(data_dir / "vectors" / "aria-to-mobilesim-nomap.jsonl")
    packets = [decode_robot_packet(f.body) for f in frames if f.direction == "r2c"]
    assert packets[2] == SyncReply(2, "AMRISim", "Pioneer", "p3dx")
    config = next(p for p in packets if isinstance(p, ConfigPacket))
    assert (config.robot_type, config.subtype, config.serial_number, config.name) == ("Pioneer", "p3dx", "SIM",
                                                                                    "AMRISim")
    assert (config.trans_vel_max, config.rot_vel_max, config.trans_accel, config.rot_accel) == (3000, 150, 300, 100)
    assert config.watchdog == 2000 and config.reset_baud == 2 and config.firmware_version == "S.0"
    assert config.powerbot_charge_threshold == 0 and config.pdb_port is None  # MobileSim stops here
    sip = next(p for p in packets if isinstance(p, Sip))
    assert [s.range for s in sip.sonar] == [5000] * 16 and sip.flags == 0x1F and sip.temperature == -127


def test_recorded_simstat_true_pose(data_dir: Path) -> None:
    frames = load(data_dir / "vectors" / "simcommands-to-mobilesim-boxmap.jsonl")
    stats = [p for f in frames if f.direction == "r2c" and isinstance(p := decode_robot_packet(f.body), SimStat)]
    assert [(s.true_x, s.true_y, s.true_th) for s in stats][1] == (-1000, 500, 45)  # after SIM_SET_POSE


def test_recorded_odometry_unwraps_backwards_motion(data_dir: Path) -> None:
    # VEL -150 with RVEL 20: the x counter goes 0 -> 65530 -> ...; unwrapped it is a few cm behind the start.
    frames = load(data_dir / "vectors" / "simcommands-to-mobilesim-boxmap.jsonl")
    sips = [p for f in frames if f.direction == "r2c" and isinstance(p := decode_robot_packet(f.body), Sip)]
    pose, xs = UnwrappedPose(), []
    for p in sips:
        pose = unwrap_pose(pose, p.x, p.y, P3DX)
        xs.append(pose.x)
    assert min(xs) == pytest.approx((65097 - 65536) * 0.485 / 1000, abs=1e-9)
    assert all(abs(x) < 0.25 for x in xs)
