"""The client's view of the robot, as records and pure functions of the packets that arrive (sans-IO).

``RobotClient`` (``arcos.client``) keeps one ``SessionState``. Each SIP replaces it with
``apply_sip(state, sip, now, units, params, stats)``: the odometric pose unwrapped from the 15-bit counters
(``arcos.units.unwrap_pose``), heading, velocities and battery in SI units, the latest echo of every sonar
transducer, the SIP count and measured rate, and a new ``StateSnapshot`` for the callers. Nothing here reads a
clock, a socket or an event loop: ``now`` and the receive counters are passed in. ``truth_from_simstat`` turns
a SIMSTAT into the simulator's true pose. The conversions are ARIA's (ARIA's ArRobot.cpp, processMotorPacket);
docs/client.md lists what the snapshot's fields mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from arcos.packets import SimStat, Sip, SonarReading, StallBumperBits, SyncReply
from arcos.params import RobotParams, SonarPose
from arcos.units import Units, UnwrappedPose, unwrap_pose, wrap_angle

__all__ = [
    "ClientStats",
    "Identity",
    "SessionState",
    "SimTruth",
    "SonarEcho",
    "StateSnapshot",
    "after_seto",
    "apply_sip",
    "initial_state",
    "measured_rate",
    "truth_from_simstat",
    "with_params",
]

_RATE_WINDOW = 20  # SIPs in the measured-rate window
_REANCHOR_SIPS = 2  # SIPs re-anchored after SETO: the one in flight, and the first after the robot acted


# --- records ------------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Identity:
    """Who answered SYNC2 (ARIA's ArRobot.cpp, asyncConnectHandler)."""

    name: str
    robot_class: str
    subtype: str

    @classmethod
    def from_sync_reply(cls, reply: SyncReply) -> Identity:
        """The SYNC2 reply's names, missing ones as ``""``, the subtype in lower case (as ``params_for`` takes it)."""
        return cls(reply.name or "", reply.robot_class or "", (reply.subtype or "").lower())


@dataclass(frozen=True, slots=True)
class SonarEcho:
    """The latest reading of one transducer, SI.

    ``range`` is measured from the transducer along its axis; ``robot_x/y`` is the echo's endpoint in the
    robot frame, ``odom_x/y`` in the odometry frame at the pose of the SIP that carried it; ``received_at``
    is that SIP's clock time; ``is_max_range`` means "nothing seen" (range at or beyond the sonar's maximum);
    ``is_min_range`` means "something this close or closer" (range at or below the sonar's minimum, where
    MobileSim clamps shorter ranges: MobileSim's PioneerRobotModels.world.inc, Stage's model_ranger.c).
    """

    index: int
    range: float
    pose: SonarPose
    robot_x: float
    robot_y: float
    odom_x: float
    odom_y: float
    received_at: float
    is_max_range: bool
    is_min_range: bool = False


@dataclass(frozen=True, slots=True)
class SimTruth:
    """The simulator's true pose from the last SIMSTAT (MobileSim's EmulatePioneer.cc, sendSIMSTAT), SI."""

    x: float
    y: float
    th: float
    received_at: float
    raw: SimStat


@dataclass(frozen=True, slots=True)
class ClientStats:
    """Counters of the receive path."""

    frames: int = 0
    garbage_bytes: int = 0
    bad_checksums: int = 0
    bad_counts: int = 0
    undecodable: int = 0
    unknown_packets: int = 0
    sonar_ignored: int = 0

    @property
    def dropped(self) -> int:
        """Frames thrown away: bad checksum, bad byte count, or not decodable."""
        return self.bad_checksums + self.bad_counts + self.undecodable


@dataclass(frozen=True, slots=True)
class StateSnapshot(StallBumperBits):
    """The robot's state after one SIP, SI units. Replaced (never mutated) on every SIP.

    Pose ``x, y, th`` is odometric (x/y unwrapped, th in (-π, π]); ``v`` m/s, ``w`` rad/s (the SIP's ROTVEL
    field when present, else from the wheel speeds, ARIA's ArRobot.cpp processMotorPacket); ``sonar`` holds the
    latest reading of each transducer (``None`` until one arrived), indexed by transducer number. ``sip_time``
    is the clock time this SIP was decoded and ``sip_rate`` the measured SIP rate (Hz).
    """

    x: float
    y: float
    th: float
    v: float
    w: float
    left_vel: float
    right_vel: float
    battery: float
    stall_bumpers: int
    motors_enabled: bool
    sonar_enabled: bool
    sonar: tuple[SonarEcho | None, ...]
    sip_count: int
    sip_time: float
    sip_rate: float
    stats: ClientStats
    sim: SimTruth | None = None
    raw: Sip | None = field(default=None, repr=False, compare=False)

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(x, y, th)``."""
        return (self.x, self.y, self.th)

    def age(self, now: float) -> float:
        """Seconds since this SIP arrived (pass ``clock.now()``)."""
        return now - self.sip_time

    def sonar_ranges(self) -> tuple[float | None, ...]:
        """Each transducer's latest range (m), ``None`` where none arrived yet."""
        return tuple(None if e is None else e.range for e in self.sonar)


@dataclass(frozen=True, slots=True)
class SessionState:
    """Everything the client derives from the robot's packets in one session; replaced, never mutated.

    ``odometry`` is ``unwrap_pose``'s memory, ``reanchor`` how many more SIPs restart it (after SETO), ``sonar``
    the latest echo per transducer, ``sip_times`` the clock times of the last SIPs (the rate window),
    ``sip_count`` and ``sonar_ignored`` (readings of transducers the model does not have) running counts,
    ``sim`` the last SIMSTAT's true pose and ``snapshot`` the state after the last SIP (``None`` before one).
    """

    odometry: UnwrappedPose = field(default_factory=UnwrappedPose)
    reanchor: int = 0
    sonar: tuple[SonarEcho | None, ...] = ()
    sip_times: tuple[float, ...] = ()
    sip_count: int = 0
    sonar_ignored: int = 0
    sim: SimTruth | None = None
    snapshot: StateSnapshot | None = None


# --- pure updates -------------------------------------------------------------------------------------------


def initial_state(params: RobotParams) -> SessionState:
    """The state before any packet: no pose yet, one empty sonar slot per transducer of ``params``."""
    return SessionState(sonar=(None,) * len(params.sonar_poses))


def with_params(prev: SessionState, params: RobotParams) -> SessionState:
    """``prev`` for a robot of ``params`` (the subtype from SYNC2): the odometry restarts, the sonar slots are
    emptied to as many as ``params`` has; the counters, ``reanchor`` and ``sim`` are kept."""
    return replace(prev, odometry=UnwrappedPose(), sonar=(None,) * len(params.sonar_poses))


def after_seto(prev: SessionState) -> SessionState:
    """After sending SETO: the next two SIPs re-anchor the odometry (one may have been in flight), so the pose
    reads (0, 0, 0) from the first SIP after the robot acted on SETO."""
    return replace(prev, reanchor=_REANCHOR_SIPS)


def truth_from_simstat(s: SimStat, now: float) -> SimTruth:
    """A SIMSTAT's true pose in SI units (mm -> m, degrees -> rad in (-π, π]), received at clock ``now``."""
    return SimTruth(s.true_x / 1000.0, s.true_y / 1000.0, wrap_angle(math.radians(s.true_th)), now, s)


def measured_rate(times: tuple[float, ...]) -> float:
    """SIPs per second over the window ``times`` (clock times, oldest first); 0 until two distinct times."""
    return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0


def _sonar_echoes(prev: tuple[SonarEcho | None, ...], readings: tuple[SonarReading, ...], x: float, y: float,
                  th: float, now: float, units: Units, params: RobotParams) -> tuple[tuple[SonarEcho | None, ...], int]:
    """``prev`` with each reading's echo in place, at the SIP's pose ``(x, y, th)``; and how many readings
    named a transducer ``params`` does not have (dropped)."""
    c, s = math.cos(th), math.sin(th)
    poses = params.sonar_poses
    max_r = params.sonar_max_range - 1e-6
    min_r = params.sonar_min_range + 1e-6
    sonar = list(prev)
    ignored = 0
    for r in readings:
        i = r.number
        if i >= len(poses):
            ignored += 1
            continue
        sp = poses[i]
        rng = units.range_m(r.range)
        rx = sp.x + rng * math.cos(sp.th)
        ry = sp.y + rng * math.sin(sp.th)
        sonar[i] = SonarEcho(i, rng, sp, rx, ry, x + c * rx - s * ry, y + s * rx + c * ry, now,
                             rng >= max_r, rng <= min_r)
    return tuple(sonar), ignored


def apply_sip(prev: SessionState, sip: Sip, now: float, units: Units, params: RobotParams,
              stats: ClientStats) -> SessionState:
    """The state after ``sip``, decoded at clock time ``now``, for a robot of ``params`` (``units`` its
    conversions). ``stats`` are the receive path's counters at this SIP; the new snapshot carries them with
    ``sonar_ignored`` brought up to date. Pure: ``prev`` is left as it was."""
    odometry, reanchor = prev.odometry, prev.reanchor
    if reanchor > 0:
        reanchor -= 1
        odometry = replace(odometry, last_x=None)
    odometry = unwrap_pose(odometry, sip.x, sip.y, params)
    x, y = odometry.x, odometry.y
    th = units.heading_rad(sip.th)
    left, right = units.wheel_mps(sip.left_vel), units.wheel_mps(sip.right_vel)
    w = units.rotvel_radps(sip.rot_vel) if sip.rot_vel is not None else units.rotvel_from_wheels(sip.left_vel,
                                                                                                    sip.right_vel)
    sonar, ignored = prev.sonar, prev.sonar_ignored
    if sip.sonar:
        sonar, dropped = _sonar_echoes(sonar, sip.sonar, x, y, th, now, units, params)
        ignored += dropped
    count = prev.sip_count + 1
    times = (*prev.sip_times, now)[-_RATE_WINDOW:]
    battery = (sip.battery_x10 if sip.battery_x10 else sip.battery) / 10.0
    snapshot = StateSnapshot(x, y, th, (left + right) / 2.0, w, left, right, battery, sip.stall_bumpers,
                             sip.motors_enabled, sip.sonar_enabled, sonar, count, now, measured_rate(times),
                             stats if stats.sonar_ignored == ignored else replace(stats, sonar_ignored=ignored),
                             prev.sim, sip)
    return replace(prev, odometry=odometry, reanchor=reanchor, sonar=sonar, sip_times=times, sip_count=count,
                   sonar_ignored=ignored, snapshot=snapshot)
