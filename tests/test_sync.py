"""Both ends of the handshake wired together in memory, on a fake clock (the handshake of ARIA's
ArRobot.cpp, asyncConnectHandler)."""

from __future__ import annotations

from arcos.codec import decode_robot_packet, encode_robot_packet
from arcos.commands import CommandPacket, decode_command
from arcos.constants import Command
from arcos.framing import Framer, encode_frame
from arcos.packets import ConfigPacket, Sip, SyncReply
from arcos.sync import (
    ClientState,
    ClientSync,
    Closed,
    CommandReceived,
    HandshakeFailed,
    Opened,
    RobotEvent,
    RobotState,
    RobotSync,
    SessionStarted,
)

IDENTITY = SyncReply(2, "dcf2-test", "Pioneer", "p3dx")
SIP = Sip(0, 0, 0, 0, 0, 130, 0, 0, 0x1E, 0)


class Pair:
    """A ClientSync and a RobotSync exchanging frames through framers, on a manual clock."""

    def __init__(self, robot_answers_config: bool = True) -> None:
        self.now = 0.0
        self.client = ClientSync()
        self.robot = RobotSync(IDENTITY)
        self.to_robot = Framer()
        self.to_client = Framer()
        self.events: list[RobotEvent] = []
        self.commands_seen: list[CommandPacket] = []
        self.answer_config = robot_answers_config

    def pump(self) -> None:
        for _ in range(20):
            moved = False
            for frame in self.client.data_to_send():
                moved = True
                for body in self.to_robot.feed(frame):
                    cmd = decode_command(body)
                    self.commands_seen.append(cmd)
                    evs = self.robot.receive(cmd, self.now)
                    self.events += evs
                    for ev in evs:
                        if (isinstance(ev, CommandReceived) and ev.command.command == Command.CONFIG
                                and self.answer_config):
                            self.robot_send(ConfigPacket("Pioneer", "p3dx", "SIM"))
            for frame in self.robot.data_to_send():
                moved = True
                self.deliver(frame)
            if not moved:
                return

    def robot_send(self, packet: object) -> None:
        self.deliver(encode_frame(encode_robot_packet(packet)))  # type: ignore[arg-type]

    def deliver(self, frame: bytes) -> None:
        for body in self.to_client.feed(frame):
            self.client.receive(decode_robot_packet(body), self.now)

    def advance(self, dt: float) -> None:
        self.now += dt
        self.client.poll(self.now)
        self.events += self.robot.poll(self.now)
        self.pump()


def test_handshake_completes_with_open_and_config() -> None:
    p = Pair()
    p.client.start(p.now)
    p.pump()
    assert p.client.state is ClientState.OPEN_DELAY and p.client.identity == IDENTITY
    assert p.events == [SessionStarted()] and p.robot.state is RobotState.READY
    p.advance(0.1)
    assert p.client.state is ClientState.CONNECTED
    assert p.client.packet_config is not None and p.client.packet_config.serial_number == "SIM"
    assert [c.command for c in p.commands_seen] == [0, 1, 2, Command.OPEN, Command.CONFIG]
    assert p.commands_seen[3].value == 1  # ARIA's OPEN carries int 1
    assert Opened() in p.events and p.robot.state is RobotState.OPEN


def test_config_is_retried_and_optional() -> None:
    p = Pair(robot_answers_config=False)
    p.client.start(p.now)
    p.pump()
    for _ in range(12):
        p.advance(0.1)
    assert p.client.state is ClientState.CONNECTED and p.client.packet_config is None
    configs = [c for c in p.commands_seen if c.command == Command.CONFIG]
    assert len(configs) == 5  # at 0, 0.2, 0.4, 0.6, 0.8 s after OPEN; connected at 1.0 s


def test_no_reply_fails_with_reason() -> None:
    c = ClientSync()
    c.start(0.0)
    t = 0.0
    while not c.done:
        t += 1.0
        c.poll(t)
    assert c.state is ClientState.FAILED and c.error is not None and c.error.reason == "no sync reply"
    assert len(c.data_to_send()) == 6  # first try plus five retries


def test_robot_left_open_gets_close_then_resync() -> None:
    p = Pair()
    p.robot.receive(CommandPacket(0), 0)
    p.robot.receive(CommandPacket(1), 0)
    p.robot.receive(CommandPacket(2), 0)
    p.robot.receive(CommandPacket(1, value=1), 0)  # an earlier session left it open
    p.robot.data_to_send()
    assert p.robot.state is RobotState.OPEN
    p.client.start(0.0)
    # The client's SYNC0 reaches an open robot as a PULSE; the robot answers with SIPs only.
    for frame in p.client.data_to_send():
        for body in p.to_robot.feed(frame):
            p.commands_seen.append(cmd := decode_command(body))
            p.robot.receive(cmd, 0.0)
    p.robot_send(SIP)
    assert p.client.state is ClientState.DRAIN and p.client.left_open_seen == 1
    p.pump()  # the CLOSE reaches the robot
    assert Closed() in p.events and p.robot.state is RobotState.SYNC
    p.advance(0.25)  # drain over: resync from SYNC0
    p.advance(0.1)
    assert p.client.state is ClientState.CONNECTED


def test_robot_tells_pulse_open_close_from_sync_by_state() -> None:
    r = RobotSync(IDENTITY)
    assert r.receive(CommandPacket(0), 0) == [] and r.data_to_send() == [encode_frame(b"\x00")]
    assert r.receive(CommandPacket(1), 0) == [] and r.data_to_send() == [encode_frame(b"\x01")]
    assert r.receive(CommandPacket(2), 0) == [SessionStarted()]
    assert decode_robot_packet(r.data_to_send()[0][3:-2]) == IDENTITY
    assert r.receive(CommandPacket(1), 0) == [Opened()]  # OPEN without argument (Manual, p2os)
    assert r.receive(CommandPacket(0), 0) == [CommandReceived(CommandPacket(0))]  # now a PULSE
    assert r.data_to_send() == []
    assert r.receive(CommandPacket(2, value=1), 0) == [Closed()]  # CLOSE with ARIA's int 1
    assert r.state is RobotState.SYNC
    assert r.receive(CommandPacket(0), 0) == [] and r.data_to_send() == [encode_frame(b"\x00")]  # sync again


def test_robot_handshake_timeout_and_packet_limit() -> None:
    r = RobotSync(IDENTITY)
    r.receive(CommandPacket(0), 0.0)
    assert r.poll(5.0) == []
    assert isinstance(r.poll(10.5)[0], HandshakeFailed)
    r = RobotSync(IDENTITY)
    events: list[RobotEvent] = []
    for _ in range(10):
        events += r.receive(CommandPacket(0), 0.0)
    assert any(isinstance(e, HandshakeFailed) for e in events)


def test_robot_ignores_other_commands_during_sync() -> None:
    r = RobotSync(IDENTITY)
    assert r.receive(CommandPacket(11, value=200), 0.0) == []
    assert r.ignored_during_sync == 1 and r.data_to_send() == []
