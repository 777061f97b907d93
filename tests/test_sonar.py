"""Sonar: MobileSim's single-ray model against a wall, other robots, the recorded box.map ranges."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arcos.params import P3DX
from emulator.geometry import Segment
from emulator.mapfile import load_map
from emulator.world import RobotSpec, World

# real simulator's first SIP in box.map, robot at the origin facing +x (vectors/README.md), mm
BOX_MAP_RANGES_MM = [1364, 1803, 2139, 644, 644, 2139, 1777, 1344, 1344, 1777, 2012, 1751, 1752, 2013, 1803,
                     1364]


def wall_world(x_wall: float) -> World:
    return World([RobotSpec("r1")], np.random.default_rng(0),
                 obstacles=[("wall", Segment(x_wall, -20.0, x_wall, 20.0))])


def test_wall_ahead_by_hand() -> None:
    r = wall_world(2.0).sonar_ranges(0)
    for k, s in enumerate(P3DX.sonar_poses):
        c = math.cos(s.th)
        if c > 1e-9 and (2.0 - s.x) / c <= 5.0:
            assert r[k] == pytest.approx((2.0 - s.x) / c), k  # from the transducer along its axis
        else:
            assert r[k] == 5.0, k  # nothing within 5 m: max range
    assert r[3] == pytest.approx((2.0 - 0.166) / math.cos(math.radians(10)))


def test_min_range_clamp() -> None:
    r = wall_world(0.2).sonar_ranges(0)
    assert r[3] == pytest.approx(0.1)  # 0.034 m / cos 10° is closer than the 0.1 m minimum


def test_other_robot_seen_not_own_body() -> None:
    w = World([RobotSpec("a"), RobotSpec("b", start=(1.0, 0.0, 0.0))], np.random.default_rng(0))
    ra, rb = w.sonar_ranges(0), w.sonar_ranges(1)
    # a's transducer 3 at (0.166, 0.027) heading 10° hits b's 0.25 m circle around (1, 0)
    ox, oy, th = 0.166, 0.027, math.radians(10)
    mx, my = ox - 1.0, oy
    b = mx * math.cos(th) + my * math.sin(th)
    t = -b - math.sqrt(b * b - (mx * mx + my * my - 0.25**2))
    assert ra[3] == pytest.approx(t)
    assert ra[0] == 5.0  # sideways: nothing, and its own body is never seen
    assert rb[11] == pytest.approx(rb[12]) and rb[11] < 1.0  # b sees a behind it
    assert np.allclose(w.all_sonar_ranges(), np.stack([ra, rb]))


def test_box_map_matches_real_simulator(data_dir: Path) -> None:
    m = load_map(data_dir / "vectors" / "box.map")
    w = World([RobotSpec("r1")], np.random.default_rng(0), map=m)
    r_mm = w.sonar_ranges(0) * 1000.0
    assert np.abs(r_mm - np.array(BOX_MAP_RANGES_MM)).max() <= 25.0
    # exact rays against the plain lines miss transducers 6 and 9 by 26 mm: MobileSim's 20 mm raster
    plain = World([RobotSpec("r1")], np.random.default_rng(0), obstacles=[
        (f"l{k}", s) for k, s in enumerate(m.shapes(raster=False)) if isinstance(s, Segment)])
    assert plain.sonar_ranges(0)[6] * 1000.0 - 1777 > 25.0


def test_noise_is_seeded_and_bounded() -> None:
    def ranges(seed: int) -> np.ndarray:
        w = World([RobotSpec("r1")], np.random.default_rng(seed), sonar_noise=0.01,
                  obstacles=[("wall", Segment(2.0, -20.0, 2.0, 20.0))])
        return w.sonar_ranges(0)

    exact = wall_world(2.0).sonar_ranges(0)
    a, b = ranges(1), ranges(1)
    assert np.array_equal(a, b)
    assert np.abs(a - exact).max() <= 0.01
    assert (a[exact == 5.0] == 5.0).all()  # no hit stays at max range


def test_cone_takes_nearest_ray() -> None:
    # a thin post 12° off transducer 3's axis: the single ray misses it, the 30° cone sees it
    th = math.radians(10 + 12)
    px, py = 0.166 + 1.0 * math.cos(th), 0.027 + 1.0 * math.sin(th)
    post = ("post", Segment(px, py - 0.01, px, py + 0.01))
    single = World([RobotSpec("r1")], np.random.default_rng(0), obstacles=[post])
    cone = World([RobotSpec("r1")], np.random.default_rng(0), obstacles=[post], sonar_rays=11)
    assert single.sonar_ranges(0)[3] == 5.0
    assert cone.sonar_ranges(0)[3] == pytest.approx(1.0, abs=0.02)
