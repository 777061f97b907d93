"""Frames: ``FA FB count body checksum`` (ARIA's ArRobotPacket.cpp) and a resynchronising stream framer.

``Framer.feed`` takes bytes in any chunking and returns complete frame bodies (the type/command byte and the
payload). Garbage before a header, bad checksums and impossible counts are dropped and counted, and the framer
looks for ``FA FB`` again right after the first byte of the bad candidate, so a valid frame hidden inside
junk is still found (pymodbus-style sliding resync). A false header whose count points past the bytes received
so far is abandoned as soon as a complete valid frame is found after it, so junk cannot hold up the stream
until more bytes arrive (ARIA instead gives up on a partial packet after 100 ms; ``reset()`` does that).
"""

from __future__ import annotations

from dataclasses import dataclass

from arcos.checksum import checksum
from arcos.constants import HEADER, MAX_FRAME_COUNT, MAX_SEND_PAYLOAD
from arcos.errors import LocalProtocolError

__all__ = ["Framer", "FramerStats", "encode_frame"]

_MIN_COUNT = 3  # type/command byte + 2 checksum bytes


def encode_frame(body: bytes) -> bytes:
    """A whole frame for ``body`` (type/command byte + payload): header, count, body, big-endian checksum."""
    if not body:
        raise LocalProtocolError("a frame needs at least the type/command byte")
    if len(body) - 1 > MAX_SEND_PAYLOAD:
        raise LocalProtocolError(f"payload of {len(body) - 1} bytes exceeds the {MAX_SEND_PAYLOAD}-byte limit")
    c = checksum(body)
    return HEADER + bytes((len(body) + 2,)) + body + bytes((c >> 8, c & 0xFF))


@dataclass(slots=True)
class FramerStats:
    """Counts of what the framer has accepted and dropped."""

    frames: int = 0
    garbage_bytes: int = 0  # bytes skipped while looking for a header
    bad_checksums: int = 0
    bad_counts: int = 0  # count byte below 3 (a frame cannot be that short)

    @property
    def dropped(self) -> int:
        return self.bad_checksums + self.bad_counts


class Framer:
    """Incremental ARCOS stream framer. Never raises on any input.

    ``max_count`` is the largest count byte accepted (255, the one-byte maximum, by default; a robot-side
    framer may pass a smaller limit such as MobileSim's 204). The buffer never holds more than one
    maximal frame plus one chunk.
    """

    __slots__ = ("_buf", "max_count", "stats")

    def __init__(self, max_count: int = MAX_FRAME_COUNT) -> None:
        if not _MIN_COUNT <= max_count <= MAX_FRAME_COUNT:
            raise ValueError(f"max_count must be in {_MIN_COUNT}..{MAX_FRAME_COUNT}")
        self._buf = bytearray()
        self.max_count = max_count
        self.stats = FramerStats()

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial frame (ARIA gives up on one after 100 ms without a byte)."""
        if self._buf:
            self.stats.garbage_bytes += len(self._buf)
            self._buf.clear()

    def feed(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        """Add bytes; return the bodies of all frames completed by them, in order."""
        buf = self._buf
        buf += data
        out: list[bytes] = []
        stats = self.stats
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                # Keep a trailing FA: it may be the first half of a header.
                keep = n - 1 if n > pos and buf[n - 1] == 0xFA else n
                stats.garbage_bytes += keep - pos
                pos = keep
                break
            stats.garbage_bytes += start - pos
            pos = start
            if n - pos < 3:
                break
            count = buf[pos + 2]
            if count < _MIN_COUNT or count > self.max_count:
                stats.bad_counts += 1
                stats.garbage_bytes += 1
                pos += 1
                continue
            end = pos + 3 + count
            if end > n:
                # Incomplete. If a complete, valid frame starts later in the buffer, this candidate was a
                # false header inside garbage: skip it now instead of waiting for bytes that may never come.
                later = self._complete_frame_after(pos + 1)
                if later < 0:
                    break
                stats.bad_counts += 1
                stats.garbage_bytes += later - pos
                pos = later
                continue
            body = bytes(buf[pos + 3 : end - 2])
            if checksum(body) == (buf[end - 2] << 8 | buf[end - 1]):
                out.append(body)
                stats.frames += 1
                pos = end
            else:
                stats.bad_checksums += 1
                stats.garbage_bytes += 1
                pos += 1
        del buf[:pos]
        return out

    def _complete_frame_after(self, start: int) -> int:
        """Offset of the first complete, checksum-valid frame at or after ``start``, or -1."""
        buf = self._buf
        n = len(buf)
        h = buf.find(HEADER, start)
        while h >= 0 and h + 3 <= n:
            count = buf[h + 2]
            end = h + 3 + count
            if _MIN_COUNT <= count <= self.max_count and end <= n:
                body = buf[h + 3 : end - 2]
                if checksum(body) == (buf[end - 2] << 8 | buf[end - 1]):
                    return h
            h = buf.find(HEADER, h + 1)
        return -1
