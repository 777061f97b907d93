"""Every robot model against AMRISim's recorded answers (tests/golden/amrisim-models.json).

The golden file is AMRISim's side, recorded per model with ``python bench/mobilesim_models.py record`` (see
docs/emulator.md): the SYNC2 and CONFIG replies, the first SIP, the sonar ranges and a laser sweep in
``tests/golden/box.map`` at the origin facing +x, SIMSTAT with MobileSim's default odometry error, and the
final pose of ARIA's probe (200 mm/s and 10 deg/s for 3 s, then stop) with odometry error off. Here the
emulator serves each model and must give: the same SYNC2 class and subtype and every CONFIG field (the name
aside: this emulator names itself), the same first-SIP fields, sonar within 1 mm, every laser reading within
1 cm, the same SIMSTAT odometry-error fields, and, driven by the project's client as the probe drives, a
final pose within 20 mm and 1 degree. The same probe run by ARIA itself is in tests/test_mobilesim.py.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arcos import connect_tcp
from arcos.params import ROBOT_PARAMS
from emulator.mapfile import load_map
from emulator.odometry import OdomErrorMode
from emulator.world import RobotSpec, World
from tests.emulator_helpers import running
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
GOLDEN: dict[str, dict[str, Any]] = json.loads((GOLDEN_DIR / "amrisim-models.json").read_text())
MODELS = sorted(GOLDEN)
SONAR_MM = 1
LASER_MM = 10
PROBE_MM = 20.0
PROBE_DEG = 1.0
# first-SIP fields that depend on the moment (positions are compared through the probe instead)
SIP_FIELDS_SKIPPED = ("x", "y", "th", "sonar", "extra")


def box_world(model: str) -> World:
    return World([RobotSpec("r1", ROBOT_PARAMS[model])], np.random.default_rng(1), map=load_map(GOLDEN_DIR / "box.map"))


def test_golden_covers_every_required_model() -> None:
    assert set(MODELS) >= {"p3dx", "p3dx-sh", "p3at", "p3at-sh", "amigo", "amigo-sh", "peoplebot-sh", "powerbot",
                           "patrolbot-sh"}


@pytest.mark.parametrize("model", MODELS)
async def test_replies_sonar_and_laser_match_amrisim(model: str) -> None:
    gold = GOLDEN[model]
    world = box_world(model)
    async with running(world, speed=4.0) as srv, connect_tcp("127.0.0.1", srv.endpoints[0].port,
                                                             clock=srv.clock) as c:
        assert c.sync_reply is not None and c.config is not None
        assert (c.sync_reply.robot_class, c.sync_reply.subtype) == (gold["sync2"]["class"], gold["sync2"]["subtype"])
        config = {k: getattr(c.config, k) for k in gold["config"]}
        differ = {k: (v, config[k]) for k, v in gold["config"].items() if config[k] != v and k != "name"}
        assert not differ, f"CONFIG fields (AMRISim, emulator): {differ}"
        first = (await c.wait_sip(5.0)).raw
        assert first is not None
        sip = {k: getattr(first, k) for k in gold["first_sip"] if k not in SIP_FIELDS_SKIPPED}
        assert sip == {k: v for k, v in gold["first_sip"].items() if k in sip}
        assert len(first.sonar) == gold["sonar_count"]
        st = await c.wait_sip(5.0)
        assert st.raw is not None
        sonar = [r.range for r in st.raw.sonar]
        diffs = [a - b for a, b in zip(sonar, gold["sonar_boxmap_mm"], strict=True)]
        assert max(map(abs, diffs)) <= SONAR_MM, diffs
        if "laser_boxmap_mm" in gold:
            await c.laser_on()
            scans = [await c.wait_scan(5.0) for _ in range(5)]
            mm = [round(statistics.median(s.ranges[k] for s in scans) * 1000) for k in range(len(scans[0].ranges))]
            laser = [a - b for a, b in zip(mm, gold["laser_boxmap_mm"], strict=True)]
            assert max(map(abs, laser)) <= LASER_MM, [(k, d) for k, d in enumerate(laser) if abs(d) > LASER_MM]
        else:
            assert ROBOT_PARAMS[model].sim_laser is None


@pytest.mark.parametrize("model", MODELS)
async def test_simstat_odometry_error_matches_amrisim(model: str) -> None:
    world = World([RobotSpec("r1", ROBOT_PARAMS[model])], np.random.default_rng(1))
    async with running(world, speed=4.0, odom_error_mode=OdomErrorMode.CONSTANT) as srv, \
            connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=srv.clock) as c:
        s = (await c.request_sim_truth(5.0)).raw
        got = {"flags": s.flags, "odom_error_x": s.odom_error_x, "odom_error_y": s.odom_error_y,
               "odom_error_th": s.odom_error_th}
        assert got == GOLDEN[model]["simstat_constant"]


@pytest.mark.parametrize("model", [m for m in MODELS if "probe" in GOLDEN[m]])
async def test_probe_drive_ends_where_amrisim_ends(model: str) -> None:
    """The probe's drive through the project's client: enable, VEL 200 and RVEL 10 every cycle for 3 s, stop,
    wait 1 s (as ``ariaprobe`` does through ARIA), against ARIA's pose on AMRISim with odometry error off."""
    gold = GOLDEN[model]["probe"]
    world = World([RobotSpec("r1", ROBOT_PARAMS[model])], np.random.default_rng(1))
    async with running(world, speed=4.0) as srv, connect_tcp("127.0.0.1", srv.endpoints[0].port,
                                                             clock=srv.clock) as c:
        await c.enable_motors()
        t_end = srv.clock.now() + 3.0
        while srv.clock.now() < t_end:
            await c.drive(0.2, math.radians(10.0))
            await c.wait_sip(5.0)
        await c.stop()
        await srv.clock.sleep(1.0)
        st = c.state
    dist = math.hypot(st.x * 1000.0 - gold["x"], st.y * 1000.0 - gold["y"])
    assert dist <= PROBE_MM, (st.x * 1000.0, st.y * 1000.0, gold)
    assert abs(math.degrees(st.th) - gold["th"]) <= PROBE_DEG
