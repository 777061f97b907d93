"""arcos: the ARCOS/P2OS robot protocol (sans-IO core), transports, the robot client and the task cycle.

    async with arcos.connect_tcp("127.0.0.1", 8101) as robot:
        await robot.enable_motors()
        await robot.drive(0.2, 0.0)
"""

from arcos import errors, params
from arcos.client import (
    ClientStats,
    Identity,
    RobotClient,
    SimTruth,
    SonarEcho,
    StateSnapshot,
    connect_serial,
    connect_tcp,
)
from arcos.clock import Clock, ManualClock, ScaledClock, WallClock
from arcos.cycle import CycleStats, TaskCycle, Tick
from arcos.errors import ArcosError, ConnectError, ConnectionLost, LocalProtocolError, RemoteProtocolError
from arcos.params import P3DX, P3DX_SH, RobotParams, params_for

__all__ = [
    "P3DX",
    "P3DX_SH",
    "ArcosError",
    "ClientStats",
    "Clock",
    "ConnectError",
    "ConnectionLost",
    "CycleStats",
    "Identity",
    "LocalProtocolError",
    "ManualClock",
    "RemoteProtocolError",
    "RobotClient",
    "RobotParams",
    "ScaledClock",
    "SimTruth",
    "SonarEcho",
    "StateSnapshot",
    "TaskCycle",
    "Tick",
    "WallClock",
    "connect_serial",
    "connect_tcp",
    "errors",
    "params",
    "params_for",
]
