"""The ARCOS checksum (ARIA's ArRobotPacket.cpp, calcCheckSum)."""

from __future__ import annotations

__all__ = ["checksum"]


def checksum(body: bytes | bytearray | memoryview) -> int:
    """Checksum over ``body``: the bytes from the type/command byte to the end of the payload.

    Bytes are summed in pairs as 16-bit words with the FIRST byte as the high byte, discarding carries above
    16 bits; an odd last byte is XORed into the low byte. The result goes on the wire high byte first.
    """
    n = len(body)
    even = n & ~1
    c = 0
    # Pairs as big-endian words: sum of high bytes << 8 plus the sum of low bytes, all modulo 2**16.
    if even:
        mv = memoryview(body)
        c = ((sum(mv[0:even:2]) << 8) + sum(mv[1:even:2])) & 0xFFFF
    if n & 1:
        c ^= body[n - 1]
    return c
