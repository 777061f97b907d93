"""Byte transports under the robot client: TCP (asyncio streams), serial (pyserial + a reader thread) and an
in-memory pair for tests. A transport knows nothing about ARCOS frames."""

from arcos.transport.base import Transport
from arcos.transport.memory import MemoryTransport, memory_pair
from arcos.transport.tcp import TcpTransport

__all__ = ["MemoryTransport", "TcpTransport", "Transport", "memory_pair"]
