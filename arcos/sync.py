"""The connection handshake at both ends, as sans-IO state machines driven by an injected clock (ARIA's ArRobot.cpp,
MobileSim's EmulatePioneer.cc).

Neither machine touches a socket or reads a clock: bytes (or decoded packets) go in with the current time,
frames to send come out of ``data_to_send()``, and ``next_deadline`` says when ``poll(now)`` must be called
if nothing arrives. The transports (``arcos.transport``) and the emulator's session are a few lines of glue.

Client (ARIA's ArRobot.cpp, asyncConnectHandler): SYNC0 -> SYNC1 -> SYNC2, each waiting up to ``reply_timeout``
for its echo; SYNC2's reply names the robot (name, class, subtype). A wrong reply restarts at SYNC0; a SIP
during the handshake means the robot was left open, so the client sends CLOSE, drains for a moment (sending
CLOSE for each further SIP) and restarts. After SYNC2 it waits one cycle, sends OPEN (int 1) and CONFIG 1,
resends CONFIG every ``config_retry`` and waits up to ``config_timeout`` for the CONFIG packet.

Robot (the Manual; MobileSim's handleSyncPacket): before a session, SYNC0 and SYNC1 are echoed, SYNC2 gets
the identity reply and starts the session. Then 0/1/2 mean PULSE/OPEN/CLOSE (the same numbers in ARIA's
ArCommands.h); OPEN and CLOSE are accepted with or without their int argument (ARIA's ArRobot.cpp sends 1, p2os's
p2os.cpp none); after CLOSE the next 0/1/2 are sync again.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from arcos.codec import encode_robot_packet
from arcos.commands import CommandPacket
from arcos.constants import Command, PacketType
from arcos.errors import ConnectError
from arcos.framing import encode_frame
from arcos.packets import ConfigPacket, RawPacket, RobotPacket, Sip, SyncReply

__all__ = [
    "ClientState",
    "ClientSync",
    "Closed",
    "CommandReceived",
    "HandshakeFailed",
    "Opened",
    "RobotEvent",
    "RobotState",
    "RobotSync",
    "SessionStarted",
]

_SYNC_FRAMES = tuple(encode_frame(bytes((n,))) for n in range(3))
_OPEN_1 = CommandPacket.build(Command.OPEN, 1).encode()
_CLOSE_1 = CommandPacket.build(Command.CLOSE, 1).encode()
_CONFIG_1 = CommandPacket.build(Command.CONFIG, 1).encode()


class ClientState(Enum):
    SYNC0 = 0
    SYNC1 = 1
    SYNC2 = 2
    DRAIN = "drain"  # robot was left open: CLOSE sent, waiting before restarting
    OPEN_DELAY = "open-delay"  # one cycle between SYNC2's reply and OPEN
    CONFIG_WAIT = "config-wait"
    CONNECTED = "connected"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class ClientSyncConfig:
    """Timings of the client handshake (ARIA's defaults, ArRobot.cpp)."""

    reply_timeout: float = 1.0
    open_delay: float = 0.1
    config_retry: float = 0.2
    config_timeout: float = 1.0
    drain_time: float = 0.2
    max_misses: int = 5
    max_attempts: int = 50
    require_config: bool = False


class ClientSync:
    """The client end of the handshake. Feed decoded robot packets with ``receive``; call ``poll`` by
    ``next_deadline``; send ``data_to_send()``. Ends in CONNECTED (``identity``, ``config``) or FAILED
    (``error``)."""

    def __init__(self, config: ClientSyncConfig | None = None) -> None:
        self.config = config or ClientSyncConfig()
        self.state = ClientState.SYNC0
        self.identity: SyncReply | None = None
        self.packet_config: ConfigPacket | None = None
        self.error: ConnectError | None = None
        self.early_packets: list[RobotPacket] = []  # SIPs etc. that arrived after OPEN, for the client
        self.misses = 0
        self.attempts = 0
        self.left_open_seen = 0
        self.next_deadline: float | None = None
        self._out: list[bytes] = []
        self._open_time = 0.0
        self._started = False

    @property
    def done(self) -> bool:
        return self.state in (ClientState.CONNECTED, ClientState.FAILED)

    def data_to_send(self) -> list[bytes]:
        out, self._out = self._out, []
        return out

    def start(self, now: float) -> None:
        if self._started:
            return
        self._started = True
        self._send_sync(0, now)

    def _send_sync(self, n: int, now: float) -> None:
        self.state = ClientState(n)
        if n == 0:
            self.attempts += 1
            if self.attempts > self.config.max_attempts:
                self._fail("bad replies", f"no complete handshake in {self.config.max_attempts} attempts")
                return
        self._out.append(_SYNC_FRAMES[n])
        self.next_deadline = now + self.config.reply_timeout

    def _fail(self, reason: str, detail: str) -> None:
        self.state = ClientState.FAILED
        self.error = ConnectError(reason, detail)
        self.next_deadline = None

    def _connected(self) -> None:
        self.state = ClientState.CONNECTED
        self.next_deadline = None

    def receive(self, packet: RobotPacket, now: float) -> None:
        st = self.state
        if st in (ClientState.CONNECTED, ClientState.FAILED) or not self._started:
            return
        if st in (ClientState.SYNC0, ClientState.SYNC1, ClientState.SYNC2):
            if isinstance(packet, SyncReply) and packet.seq == st.value:
                if packet.seq < 2:
                    self._send_sync(packet.seq + 1, now)
                else:
                    self.identity = packet
                    self.state = ClientState.OPEN_DELAY
                    self.next_deadline = now + self.config.open_delay
            elif isinstance(packet, Sip):
                self._left_open(now)
            elif isinstance(packet, RawPacket) and packet.ptype == PacketType.RESET_NOTICE:
                self._send_sync(0, now)  # "sync count wrong": restart
            else:
                self._send_sync(0, now)
            return
        if st is ClientState.DRAIN:
            if isinstance(packet, Sip):
                self._out.append(_CLOSE_1)
            return
        if st is ClientState.OPEN_DELAY:
            return  # stray echoes
        if st is ClientState.CONFIG_WAIT:
            if isinstance(packet, ConfigPacket):
                self.packet_config = packet
                self._connected()
            else:
                self.early_packets.append(packet)

    def _left_open(self, now: float) -> None:
        """Pitfall 23: a SIP instead of a sync echo means the robot is still open: CLOSE and restart."""
        self.left_open_seen += 1
        self._out.append(_CLOSE_1)
        self.state = ClientState.DRAIN
        self.next_deadline = now + self.config.drain_time

    def poll(self, now: float) -> None:
        if self.next_deadline is None or now < self.next_deadline:
            return
        st = self.state
        if st in (ClientState.SYNC0, ClientState.SYNC1, ClientState.SYNC2):
            self.misses += 1
            if self.misses > self.config.max_misses:
                what = "no sync reply" if self.identity is None and st is ClientState.SYNC0 else "bad replies"
                self._fail(what, f"no reply to SYNC{st.value} after {self.misses} tries")
            else:
                self._send_sync(0, now)
        elif st is ClientState.DRAIN:
            self._send_sync(0, now)
        elif st is ClientState.OPEN_DELAY:
            self._out += (_OPEN_1, _CONFIG_1)
            self._open_time = now
            self.state = ClientState.CONFIG_WAIT
            self.next_deadline = now + self.config.config_retry
        elif st is ClientState.CONFIG_WAIT:
            if now - self._open_time >= self.config.config_timeout - 1e-9:
                if self.config.require_config:
                    self._fail("bad replies", "no CONFIG packet within "
                               f"{self.config.config_timeout:.1f} s of OPEN")
                else:
                    self._connected()
            else:
                self._out.append(_CONFIG_1)
                self.next_deadline = min(now + self.config.config_retry,
                                         self._open_time + self.config.config_timeout)


# --- robot side -------------------------------------------------------------------------------------------


class RobotState(Enum):
    SYNC = "sync"  # waiting for SYNC0/1/2
    READY = "ready"  # synced, waiting for OPEN
    OPEN = "open"  # SIPs flowing


@dataclass(frozen=True, slots=True)
class SessionStarted:
    """SYNC2 answered: a client session begins (MobileSim resets odometry and turns the sonar on here)."""


@dataclass(frozen=True, slots=True)
class Opened:
    """OPEN received: start sending SIPs."""


@dataclass(frozen=True, slots=True)
class Closed:
    """CLOSE received: stop SIPs; the session is over."""


@dataclass(frozen=True, slots=True)
class CommandReceived:
    """Any other command, for the robot to act on (PULSE included: it resets the watchdog)."""

    command: CommandPacket


@dataclass(frozen=True, slots=True)
class HandshakeFailed:
    """Too many handshake packets or too long without completing the sync (MobileSim: 10 packets / 10 s)."""

    reason: str


RobotEvent = SessionStarted | Opened | Closed | CommandReceived | HandshakeFailed


class RobotSync:
    """The robot end: tells SYNC0/1/2 from PULSE/OPEN/CLOSE by the sync count (MobileSim's EmulatePioneer.cc)."""

    def __init__(self, identity: SyncReply, *, sync_timeout: float = 10.0, max_sync_packets: int = 10) -> None:
        if identity.seq != 2 or identity.name is None:
            raise ValueError("the identity must be a SYNC2 reply with a name")
        self.identity = identity
        self.sync_timeout = sync_timeout
        self.max_sync_packets = max_sync_packets
        self.state = RobotState.SYNC
        self.ignored_during_sync = 0
        self._expect = 0
        self._sync_packets = 0
        self._sync_began: float | None = None
        self._out: list[bytes] = []
        self._identity_frame = encode_frame(encode_robot_packet(identity))

    def data_to_send(self) -> list[bytes]:
        out, self._out = self._out, []
        return out

    @property
    def in_session(self) -> bool:
        return self.state is not RobotState.SYNC

    def _restart_sync(self) -> None:
        self.state = RobotState.SYNC
        self._expect = 0
        self._sync_packets = 0
        self._sync_began = None

    def poll(self, now: float) -> list[RobotEvent]:
        """The handshake timeout: a client that starts syncing and never finishes."""
        began = self._sync_began
        if self.state is RobotState.SYNC and began is not None and now - began > self.sync_timeout:
            self._restart_sync()
            return [HandshakeFailed(f"handshake not completed within {self.sync_timeout:.0f} s")]
        return []

    def receive(self, cmd: CommandPacket, now: float) -> list[RobotEvent]:
        if self.state is RobotState.SYNC:
            return self._receive_sync(cmd, now)
        c = cmd.command
        if c == Command.OPEN:
            if self.state is RobotState.OPEN:
                return []
            self.state = RobotState.OPEN
            return [Opened()]
        if c == Command.CLOSE:
            self._restart_sync()
            return [Closed()]
        return [CommandReceived(cmd)]

    def _receive_sync(self, cmd: CommandPacket, now: float) -> list[RobotEvent]:
        c = cmd.command
        if c > 2:
            self.ignored_during_sync += 1
            return []
        if self._sync_began is None:
            self._sync_began = now
        self._sync_packets += 1
        # MobileSim takes on the client's number when it is out of order.
        self._expect = c
        if c < 2:
            self._out.append(_SYNC_FRAMES[c])
            self._expect = c + 1
            if self._sync_packets >= self.max_sync_packets:
                self._restart_sync()
                return [HandshakeFailed(f"{self.max_sync_packets} handshake packets without completing")]
            return []
        self._out.append(self._identity_frame)
        self.state = RobotState.READY
        self._sync_packets = 0
        self._sync_began = None
        return [SessionStarted()]
