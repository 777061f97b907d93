"""MobileSim .map parsing (the format ARIA's ArMap.cpp reads and MobileSim loads)."""

from __future__ import annotations

from pathlib import Path

import pytest

from emulator.geometry import Box, Polygon, Segment
from emulator.mapfile import MapError, load_map, parse_map


def test_box_map(data_dir: Path) -> None:
    m = load_map(data_dir / "vectors" / "box.map")
    assert len(m.lines) == 5
    assert m.lines[0] == Segment(-2.0, -1.5, 2.0, -1.5)
    assert m.lines[4] == Segment(0.8, -0.4, 0.8, 0.4)
    assert m.points == ((1.9, 1.4),)
    assert m.header["NumLines"] == ("5",)
    assert m.resolution == pytest.approx(0.020)


def test_raster_shapes_follow_stage_cells() -> None:
    m = parse_map("2D-Map\nLINES\n-2000 -1500 2000 -1500\nDATA\n1910 1405\n")
    wall, point = m.shapes()
    assert isinstance(wall, Polygon)
    ys = sorted({round(y, 9) for _, y in wall.points})
    assert ys == [-1.5, -1.48]  # the cell row [-1.500, -1.480]
    assert isinstance(point, Box)
    assert (round(point.cx, 9), round(point.cy, 9), point.width) == (1.91, 1.41, 0.02)  # cell [1.90, 1.92]
    plain = m.shapes(raster=False)
    assert plain[0] == Segment(-2.0, -1.5, 2.0, -1.5)


def test_variants_headers_cairns_and_sensor_sections() -> None:
    text = """2D-Map-Ex2
Sources: Laser
MinPos: 0 0
Resolution: 50
Cairn: RobotHome 100 200 90 "" ICON "home"

Laser_LINES
0 0 9 9
LINES
0 0 1000 0
DATA
10 20
"""
    m = parse_map(text, "x.map")
    assert m.lines == (Segment(0.0, 0.0, 1.0, 0.0),)
    assert m.points == ((0.01, 0.02),)
    assert m.resolution == pytest.approx(0.05)
    assert m.header["Cairn"][0].startswith("RobotHome")


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("3D-Map\n", 1, "2D-Map"),
        ("2D-Map\nLINES\n1 2 3\n", 3, "4 numbers"),
        ("2D-Map\nDATA\n1 a\n", 3, "numbers"),
        ("2D-Map\nwhat is this\n", 2, "Key: value"),
        ("", 0, "empty"),
    ],
)
def test_errors_name_file_and_line(text: str, line: int, words: str) -> None:
    with pytest.raises(MapError) as exc:
        parse_map(text, "bad.map")
    assert exc.value.line == line
    assert str(exc.value).startswith(f"bad.map:{line}: " if line else "bad.map: ")
    assert words in str(exc.value)


def test_missing_and_non_utf8(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="not found"):
        load_map(tmp_path / "nope.map")
    p = tmp_path / "b.map"
    p.write_bytes(b"2D-Map\n\xff\xfe\n")
    with pytest.raises(MapError, match="UTF-8"):
        load_map(p)
