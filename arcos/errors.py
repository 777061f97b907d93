"""Typed errors of the arcos package."""

from __future__ import annotations

__all__ = ["ArcosError", "ConnectError", "ConnectionLost", "LocalProtocolError", "RemoteProtocolError"]


class ArcosError(Exception):
    """Base of every error raised by arcos."""


class LocalProtocolError(ArcosError):
    """We tried to build or send something the protocol does not allow."""


class RemoteProtocolError(ArcosError):
    """The peer sent something the protocol does not allow."""


class ConnectError(ArcosError):
    """A connection could not be made; ``reason`` says why (refused, no sync reply, bad replies, ...)."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


class ConnectionLost(ArcosError):
    """An established connection stopped delivering packets or was closed by the peer."""
