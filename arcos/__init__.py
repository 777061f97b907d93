"""arcos: the ARCOS/P2OS robot protocol (sans-IO core), transports, the robot client and the task cycle.

    async with arcos.connect_tcp("127.0.0.1", 8101) as robot:
        await robot.enable_motors()
        await robot.drive(0.2, 0.0)

The core (``checksum``, ``constants``, ``framing``, ``commands``, ``packets``, ``codec``, ``units``, ``params``,
``sync``, ``state``, ``errors``) does no I/O and imports neither asyncio nor sockets: ``import arcos.codec`` loads only
that. The names below that need asyncio (the client, clocks, the task cycle) are loaded from their modules on
first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from arcos import errors, params
from arcos.errors import ArcosError, ConnectError, ConnectionLost, LocalProtocolError, RemoteProtocolError
from arcos.params import P3DX, P3DX_SH, RobotParams, params_for

if TYPE_CHECKING:
    from arcos.client import RobotClient, connect_serial, connect_tcp
    from arcos.clock import Clock, ManualClock, ScaledClock, WallClock
    from arcos.cycle import CycleStats, TaskCycle, Tick
    from arcos.state import ClientStats, Identity, SimTruth, SonarEcho, StateSnapshot

_LAZY = {
    **dict.fromkeys(("RobotClient", "connect_serial", "connect_tcp"), "arcos.client"),
    **dict.fromkeys(("ClientStats", "Identity", "SimTruth", "SonarEcho", "StateSnapshot"), "arcos.state"),
    **dict.fromkeys(("Clock", "ManualClock", "ScaledClock", "WallClock"), "arcos.clock"),
    **dict.fromkeys(("CycleStats", "TaskCycle", "Tick"), "arcos.cycle"),
}


def __getattr__(name: str) -> Any:
    """The asyncio side of the package, imported when first asked for (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'arcos' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value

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
