"""Every robot model against AMRISim's recorded answers (tests/golden/amrisim-models.json).

The golden file is AMRISim's side, recorded per model with ``python bench/mobilesim_models.py record`` (see
docs/emulator.md): the SYNC2 and CONFIG replies, the first SIP, the sonar ranges and a laser sweep in
``tests/golden/box.map`` at the origin facing +x, SIMSTAT with MobileSim's default odometry error, and the
final pose of ARIA's probe (200 mm/s and 10 deg/s for 3 s, then stop) with odometry error off. Here the
emulator serves each model and must give: the same SYNC2 class and subtype and every CONFIG field (the name
aside: this emulator names itself), the same first-SIP fields (the motors bit aside, see below), sonar
within 1 mm, every laser reading within 1 cm (but at most one that grazes an edge, where Stage's cell
traversal takes the other side), and the same SIMSTAT odometry-error fields. The probe's pose needs ARIA
itself: tests/test_mobilesim.py runs it against the emulator (marked ``mobilesim``).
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
# first-SIP fields that depend on the moment (positions are compared through the probe instead)
SIP_FIELDS_SKIPPED = ("x", "y", "th", "sonar", "extra")
MOTORS_BIT = 0x01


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
        want = {k: v for k, v in gold["first_sip"].items() if k in sip}
        # FLAGS bit 0: AMRISim's motors are on in its very first session (off after any disconnect); this
        # emulator starts every session with them off, as a real robot after OPEN
        sip["flags"] &= ~MOTORS_BIT
        want["flags"] &= ~MOTORS_BIT
        assert sip == want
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
            off = [k for k, (a, b) in enumerate(zip(mm, gold["laser_boxmap_mm"], strict=True)) if abs(a - b) > LASER_MM]
            assert all(grazes_an_edge(world, model, k, gold["laser_boxmap_mm"][k]) for k in off), off
            assert len(off) <= 1, off
        else:
            assert ROBOT_PARAMS[model].sim_laser is None


def grazes_an_edge(world: World, model: str, k: int, amrisim_mm: int) -> bool:
    """Does reading ``k`` of the default sweep pass an obstacle's edge, so that a ray turned by twice the laser's
    angle noise (0.0014 rad, a few mm at 2 m) reads AMRISim's range within 1 cm? Stage's cell traversal and an
    exact ray may then take different sides of the edge."""
    spec = ROBOT_PARAMS[model].sim_laser
    assert spec is not None
    a = spec.th + math.radians(-90.0 + k * 180.0 / 181)  # SIM_LRF_SET_FOV -90..90: left to right on every model
    angles = np.array([a - 0.0014, a + 0.0014])
    got = world.cast_rays(np.full(2, spec.x), np.full(2, spec.y), angles, 0) * 1000.0
    return bool(np.any(np.abs(got - amrisim_mm) <= LASER_MM))


@pytest.mark.parametrize("model", MODELS)
async def test_simstat_odometry_error_matches_amrisim(model: str) -> None:
    world = World([RobotSpec("r1", ROBOT_PARAMS[model])], np.random.default_rng(1))
    async with running(world, speed=4.0, odom_error_mode=OdomErrorMode.CONSTANT) as srv, \
            connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=srv.clock) as c:
        s = (await c.request_sim_truth(5.0)).raw
        got = {"flags": s.flags, "odom_error_x": s.odom_error_x, "odom_error_y": s.odom_error_y,
               "odom_error_th": s.odom_error_th}
        assert got == GOLDEN[model]["simstat_constant"]
