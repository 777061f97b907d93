"""MobileSim / ARIA ``.map`` files (the format ARIA's ArMap.cpp reads): walls (LINES) and points (DATA) as world
obstacles.

Grammar handled (ArMap's plain-text format): blank lines ignored, keywords case-sensitive, every coordinate
an integer in **mm** (a decimal is tolerated); converted here to metres.

* line 1: ``2D-Map`` or one of its variants ``2D-Map-Ex``, ``2D-Map-Ex2`` ... ``2D-Map-Ex4``;
* header lines ``Key: values...`` (``MinPos``, ``MaxPos``, ``NumPoints``, ``LineMinPos``, ``NumLines``,
  ``Resolution``, ``MapInfo``, ``Cairn`` ...), kept verbatim in :attr:`MobileSimMap.header` (a key given
  several times, like ``Cairn``, keeps all its values);
* ``LINES`` then one ``x1 y1 x2 y2`` per line; ``DATA`` then one ``x y`` per line. Sensor-named sections of
  the Ex variants (``<Sensor>_LINES``, ``<Sensor>_DATA``) are skipped: MobileSim's obstacles are the plain
  LINES and DATA.

Like MobileSim, both LINES and DATA are obstacles. MobileSim (Stage) rasterizes its world on a grid of
``r`` = 20 mm (``--resolution``; here the ``Resolution:`` header, else 20 mm) and a point ``p`` fills the cell
``[floor(p/r) r, floor(p/r) r + r]``: a wall drawn at y = -1500 mm occupies y in [-1.500, -1.480] m, so a ray
from above stops 20 mm early, while a wall at y = +1500 mm is hit exactly at 1.500 m. The recorded ranges in
``vectors/box.map`` show exactly this (transducers 6-13, which look at the -x and -y walls, read 20 mm / cos
shorter than an exact ray). :meth:`MobileSimMap.shapes` therefore returns, by default (``raster=True``), each
line swept by the cell square ``[0, r]^2`` (a convex polygon: exact for grid-aligned lines, within one cell
otherwise) and each DATA point as the ``r``-wide cell square that contains it. Stage's line rasterizer stops
once it is within one cell of the line's end point, so the cell of the end point stays empty: the sweep stops
``r`` short of the end (the laser sees it at the tip of box.map's 0.8 m wall, where AMRISim's sweep passes the
wall's last 20 mm). ``raster=False`` gives the
plain segments and points centred in an ``r``-wide square. Errors are :class:`MapError` naming the file and
the line.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from emulator.geometry import Box, Polygon, Segment, Shape

__all__ = ["DEFAULT_RESOLUTION_M", "MapError", "MobileSimMap", "load_map", "parse_map"]

DEFAULT_RESOLUTION_M = 0.020  # MobileSim --resolution default: 20 mm
_MAGIC = re.compile(r"^2D-Map(-Ex[2-4]?)?$")
_HEADER = re.compile(r"^([A-Za-z][A-Za-z0-9_.\-]*):(\s.*)?$")
_SECTION = re.compile(r"^(?:([A-Za-z][A-Za-z0-9]*)_)?(LINES|DATA)$")


class MapError(ValueError):
    """A ``.map`` file could not be read; ``str`` is ``FILE:LINE: reason``."""

    def __init__(self, file: str, line: int, reason: str) -> None:
        self.file = file
        self.line = line
        self.reason = reason
        super().__init__(f"{file}:{line}: {reason}" if line else f"{file}: {reason}")


@dataclass(frozen=True, slots=True)
class MobileSimMap:
    """A parsed map in metres: wall segments, data points, the header, and the point size."""

    source: str
    lines: tuple[Segment, ...]
    points: tuple[tuple[float, float], ...]
    header: dict[str, tuple[str, ...]] = field(default_factory=dict)
    resolution: float = DEFAULT_RESOLUTION_M  # m, side of the square a DATA point occupies

    def shapes(self, *, raster: bool = True) -> list[Shape]:
        """The map as obstacles: its lines, then one ``resolution``-wide square per DATA point.

        With ``raster`` (default) the shapes are the grid cells MobileSim fills (module docstring).
        """
        r = self.resolution
        if not raster:
            out: list[Shape] = list(self.lines)
            out.extend(Box(x, y, r, r) for x, y in self.points)
            return out
        out = [_swept_cell(seg, r) for seg in self.lines]
        for x, y in self.points:
            out.append(Box(math.floor(x / r + 1e-9) * r + r / 2, math.floor(y / r + 1e-9) * r + r / 2, r, r))
        return out


def _swept_cell(seg: Segment, r: float) -> Polygon:
    """The segment, less its last ``r``, swept by the square [0, r]^2: convex hull of its ends shifted by the
    four corners."""
    x2, y2 = seg.x2, seg.y2
    length = math.hypot(x2 - seg.x1, y2 - seg.y1)
    if length > r:  # Stage leaves the end point's cell empty (module docstring)
        x2 -= (x2 - seg.x1) / length * r
        y2 -= (y2 - seg.y1) / length * r
    pts = sorted({(x + dx, y + dy) for x, y in ((seg.x1, seg.y1), (x2, y2))
                  for dx in (0.0, r) for dy in (0.0, r)})

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return Polygon(tuple(lower[:-1] + upper[:-1]))


def _numbers(file: str, lineno: int, text: str, count: int, what: str) -> list[float]:
    parts = text.split()
    if len(parts) != count:
        raise MapError(file, lineno, f"{what} needs {count} numbers, got {len(parts)}: {text!r}")
    try:
        return [float(p) / 1000.0 for p in parts]
    except ValueError:
        raise MapError(file, lineno, f"{what} coordinates must be numbers (mm): {text!r}") from None


def parse_map(text: str, source: str = "<map>") -> MobileSimMap:
    """Parse the text of a ``.map`` file; ``source`` names it in errors."""
    lines: list[Segment] = []
    points: list[tuple[float, float]] = []
    header: dict[str, list[str]] = {}
    section: str | None = None  # "LINES", "DATA", "skip" or None (header)
    seen_magic = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if not seen_magic:
            if not _MAGIC.match(line):
                raise MapError(source, lineno, f"not a MobileSim map: expected '2D-Map' header, got {line!r}")
            seen_magic = True
            continue
        m = _SECTION.match(line)
        if m:
            section = m.group(2) if m.group(1) is None else "skip"
            continue
        h = _HEADER.match(line)
        if h:
            header.setdefault(h.group(1), []).append((h.group(2) or "").strip())
            section = None
            continue
        if section == "LINES":
            x1, y1, x2, y2 = _numbers(source, lineno, line, 4, "a LINES entry")
            lines.append(Segment(x1, y1, x2, y2))
        elif section == "DATA":
            x, y = _numbers(source, lineno, line, 2, "a DATA point")
            points.append((x, y))
        elif section == "skip":
            continue
        else:
            raise MapError(source, lineno, f"expected 'Key: value', LINES or DATA, got {line!r}")
    if not seen_magic:
        raise MapError(source, 0, "empty file, expected a '2D-Map' header")
    resolution = DEFAULT_RESOLUTION_M
    if "Resolution" in header:
        try:
            resolution = float(header["Resolution"][-1].split()[0]) / 1000.0
        except (ValueError, IndexError):
            raise MapError(source, 0, f"bad Resolution header {header['Resolution'][-1]!r}") from None
        if resolution <= 0.0:
            raise MapError(source, 0, "Resolution must be > 0 mm")
    return MobileSimMap(source, tuple(lines), tuple(points), {k: tuple(v) for k, v in header.items()},
                        resolution)


def load_map(path: str | Path) -> MobileSimMap:
    """Read and parse a ``.map`` file (errors: :class:`MapError`, also for a missing or non-UTF-8 file)."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise MapError(str(p), 0, "file not found") from None
    except OSError as exc:
        raise MapError(str(p), 0, f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MapError(str(p), 0, f"not UTF-8 text (byte {exc.start})") from None
    return parse_map(text, str(p))
