"""RobotSession's command dispatch (``RobotSession._COMMANDS``), sans IO: each implemented number reaches its
handler, a command whose argument does not select an implemented case (SIM_SET_POSE without a pose, SIM_CTRL's
other ops) and every other number are ignored, counted, and logged once per number."""

from __future__ import annotations

import pytest

from arcos.commands import CommandPacket
from arcos.constants import Command
from arcos.framing import encode_frame
from arcos.params import ROBOT_PARAMS
from emulator.session import RobotSession
from emulator.world import World


def _open_session(model: str = "p3dx", **config: object) -> RobotSession:
    """A session of robot 0 of an empty world, through the handshake (SYNC0-2, OPEN) so SIPs would flow."""
    world = World.empty(1, params=ROBOT_PARAMS[model])
    s = RobotSession(world, 0, **config)  # type: ignore[arg-type]
    s.connection_made()
    for k in range(3):
        s.data_received(encode_frame(bytes((k,))))
    s.data_received(CommandPacket.build(Command.OPEN, 1).encode())
    assert s.open
    return s


def _send(s: RobotSession, cmd: CommandPacket) -> list[bytes]:
    return s.data_received(cmd.encode())


def test_every_implemented_number_has_a_handler_and_pulse_does_nothing() -> None:
    s = _open_session()
    n = s.stats.commands
    assert _send(s, CommandPacket(int(Command.PULSE))) == []
    assert s.stats.commands == n + 1 and s.stats.ignored_commands == 0
    for c in (Command.SIM_LRF_ENABLE, Command.SIM_LRF_SET_FOV_START, Command.SIM_LRF_SET_FOV_END,
              Command.SIM_LRF_SET_RES, 35, 36, 37, 38, Command.RVEL, Command.ROTATE, Command.SIM_CTRL):
        assert c in RobotSession._COMMANDS


def test_rvel_and_rotate_both_set_the_rotational_velocity() -> None:
    s = _open_session()
    _send(s, CommandPacket.build(Command.ENABLE, 1))
    _send(s, CommandPacket.build(Command.RVEL, 30))
    assert s.world.drive.w_cmd[0] == pytest.approx(0.5235987755982988)
    _send(s, CommandPacket.build(Command.ROTATE, -45))
    assert s.world.drive.w_cmd[0] == pytest.approx(-0.7853981633974483)
    assert s.stats.ignored_commands == 0


def test_unimplemented_numbers_are_ignored_and_named_once() -> None:
    s = _open_session()
    for _ in range(2):
        assert _send(s, CommandPacket.build(Command.DIGOUT, 0x0101)) == []
        assert _send(s, CommandPacket(200, value=1)) == []
    assert s.stats.ignored_commands == 4 and s.stats.ignored_numbers == {int(Command.DIGOUT), 200}


def test_sim_set_pose_without_a_pose_is_ignored() -> None:
    s = _open_session()
    before = s.world.pose(0)
    assert _send(s, CommandPacket(int(Command.SIM_SET_POSE))) == []
    assert s.world.pose(0) == before and Command.SIM_SET_POSE in s.stats.ignored_numbers
    _send(s, CommandPacket.sim_set_pose(1000, -500, 90))
    assert s.world.pose(0) == pytest.approx((1.0, -0.5, 1.5707963267948966))
    assert s.stats.ignored_commands == 1


def test_sim_ctrl_answers_op_6_and_ignores_other_ops() -> None:
    s = _open_session()
    (frame,) = _send(s, CommandPacket(int(Command.SIM_CTRL), value=6))
    assert frame[3] == 0x63  # SIMINFO
    assert _send(s, CommandPacket(int(Command.SIM_CTRL), value=3)) == []
    assert s.stats.ignored_numbers == {int(Command.SIM_CTRL)} and s.stats.map_loads_refused == 0
    name = b"nowhere.map"
    load = CommandPacket(int(Command.SIM_CTRL), value=1, extra=bytes((len(name), 0)) + name)
    assert _send(s, load) == [] and s.stats.ignored_commands == 2 and s.stats.map_loads_refused == 0


def test_srisim_laser_numbers_drive_the_laser_or_are_ignored_without_one() -> None:
    s = _open_session("p3dx")
    _send(s, CommandPacket(35, value=1))
    assert s.laser.active and s.stats.ignored_commands == 0
    a = _open_session("amigo")
    _send(a, CommandPacket(35, value=1))
    assert not a.laser.active and a.stats.ignored_numbers == {35}
